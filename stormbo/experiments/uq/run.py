r"""The whole experiment: :class:`UQConfig` and :func:`run_uq` (``stormbo uq --out DIR``)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from stormbo.experiments.store import kept
from stormbo.experiments.uq.figure import write_figures
from stormbo.experiments.uq.grid import empirical_outcomes, empirical_summary, noise_dependence, valve_grid
from stormbo.experiments.uq.io import SAMPLINGS, UQResult, write_uq
from stormbo.experiments.uq.metrics import fit_model, predict, sampled_valves, uq_metrics
from stormbo.experiments.uq.recommendation import (
    describe_model,
    describe_risk_bo,
    model_recommendation,
    risk_aware,
    risk_bo_decision,
)
from stormbo.experiments.uq.sampling import bo_samples, samples_frame, uniform_samples
from stormbo.models import MODELS
from stormbo.scenarios import UncertainTheta
from stormbo.validation import integer


@dataclass
class UQConfig:
    r"""Sizes and seeds of :func:`run_uq`.

    Attributes:
        n_valves: Grid of the empirical truth (101: every 0.01).
        budget: BO evaluations (the paper: 200).
        n_uniform: Uniform samples (the paper: 200).
        seed: Seed of BO, the uniform positions, the storm draws and the model fits.
        n_init: BO's initial Sobol design.
        q: BO batch size (``q`` Thompson draws per iteration, simulated in parallel).
        model_options: Options of the MLH-GP inside BO (default ``{"input_warping": True,
            "max_iter": 3}``: three passes of Algorithm 2 per iteration keep the 200
            iterations within minutes; the final models run it to convergence).
        input_warping: Learned input warp of the final models (default on: the mean falls
            steeply over the first 16% of the range and is flat after it; without the warp
            both models take that drop for noise, see
            :class:`~stormbo.models.MostLikelyHeteroscedasticGP`).
        quantile: Upper quantile of the risk-aware recommendation.
        tolerance: Share of the inflow allowed to flood or exceed (0: none).
        risk_budget: Simulations of :class:`~stormbo.optim.RiskAwareBO` (CVaR at
            ``risk_alpha``), whose decision is reported beside the grid's (0: not run).
        risk_alpha: Its risk level, in (0, 1).
    """

    n_valves: int = 101
    budget: int = 200
    n_uniform: int = 200
    seed: int = 0
    n_init: int = 5
    q: int = 1
    model_options: dict = field(default_factory=lambda: {"input_warping": True, "max_iter": 3})
    input_warping: bool = True
    quantile: float = 0.95
    tolerance: float = 0.0
    risk_budget: int = 100
    risk_alpha: float = 0.9

    def check(self) -> UQConfig:
        """Validate the sizes and seeds (``ValueError`` naming the field); returns ``self``."""
        for name in ("budget", "n_uniform", "n_init", "q"):
            value = getattr(self, name)
            integer(value, name)
        integer(self.seed, "seed", low=0)
        if self.n_uniform < 2:
            raise ValueError(f"n_uniform must be >= 2, got {self.n_uniform}")
        if not 2 <= self.n_init <= self.budget:
            raise ValueError(f"n_init must be in [2, budget={self.budget}], got {self.n_init}")
        valve_grid(self.n_valves)
        if not isinstance(self.input_warping, bool):
            raise ValueError(f"input_warping must be True or False, got {self.input_warping!r}")
        if not isinstance(self.quantile, (int, float)) or not 0.5 <= self.quantile < 1.0:
            raise ValueError(f"quantile must be in [0.5, 1), got {self.quantile!r}")
        if not isinstance(self.tolerance, (int, float)) or not (math.isfinite(self.tolerance) and self.tolerance >= 0):
            raise ValueError(f"tolerance must be finite and >= 0, got {self.tolerance!r}")
        if isinstance(self.risk_budget, bool) or not isinstance(self.risk_budget, (int, np.integer)) \
                or self.risk_budget < 0 or self.risk_budget == 1:
            raise ValueError(f"risk_budget must be 0 (not run) or an integer >= 2, got {self.risk_budget!r}")
        if isinstance(self.risk_alpha, bool) or not isinstance(self.risk_alpha, (int, float)) \
                or not 0.0 < self.risk_alpha < 1.0:
            raise ValueError(f"risk_alpha must be in (0, 1), got {self.risk_alpha!r}")
        return self


def run_uq(
    env: UncertainTheta | None = None,
    out: str | Path | None = None,
    config: UQConfig | None = None,
    log: Callable[[str], None] | None = None,
    progress: bool | None = None,
) -> UQResult:
    r"""Run the whole experiment.

    1. **Empirical truth** (:mod:`stormbo.experiments.uq.grid`): every opening of the grid under every
       storm, cached in ``out/empirical_outcomes.csv``.
    2. **Samples** (:mod:`stormbo.experiments.uq.sampling`): ``budget`` BO evaluations with the MLH-GP
       and ``n_uniform`` uniform openings, one random storm each.
    3. **Models and metrics** (:mod:`stormbo.experiments.uq.metrics`): every model of
       :data:`stormbo.models.MODELS` (GP and MLH-GP, Algorithm 2 run to convergence)
       fitted to each sample set, its ``std_error`` and ``coverage95`` over the grid and over
       the openings the samples cover.
    4. **Risk-aware recommendation** (:mod:`stormbo.experiments.uq.recommendation`): from the empirical
       outcomes, and the decision of the MLH-GP fitted to BO's samples.
    5. **Risk-aware BO** (``risk_budget > 0``): :class:`~stormbo.optim.RiskAwareBO`'s CVaR
       decision, simulated under every storm and set beside the grid's best
       (``recommendation.extra["risk_bo"]``; its run kept in ``out``'s table, ``evaluations.csv.gz``, and resumed from it).

    Writes, when ``out`` is given, ``storms.csv``, ``empirical_outcomes.csv`` (and its
    ``.json`` record) and everything of :func:`~stormbo.experiments.uq.write_uq` and
    :func:`~stormbo.experiments.uq.figure.write_figures`.

    Args:
        env: An :class:`~stormbo.scenarios.UncertainTheta` (default: ``UncertainTheta()``,
            closed at the end).
        out: Output directory (None: nothing written, nothing cached).
        config: Sizes and seeds (default :class:`UQConfig`).
        log: Called with a message at the end of each stage (e.g. ``print``).
        progress: Report the grid simulations and BO's evaluations as they go (None: a
            bar on a terminal, a line now and then in a log; False: silent).

    Returns:
        A :class:`~stormbo.experiments.uq.UQResult`.
    """
    config = (config or UQConfig()).check()
    if env is not None and not isinstance(env, UncertainTheta):
        raise TypeError(f"env must be an UncertainTheta, got {type(env).__name__}")
    own = env is None
    env = UncertainTheta() if own else env
    out = None if out is None else Path(out)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    seconds = {}
    try:
        risk_optimizer = None
        if config.risk_budget:  # built first: bad options fail before any simulation
            from stormbo.optim.risk_bo import RiskAwareBO

            risk_optimizer = RiskAwareBO(env, budget=config.risk_budget, seed=config.seed, risk="cvar",
                                         alpha=config.risk_alpha, out=None if out is None else out / "risk-bo",
                                         resume=out is not None, progress=progress)
        t0 = time.perf_counter()
        valves = valve_grid(config.n_valves)
        if out is not None:
            env.storms.to_csv(out / "storms.csv")
        cache = None if out is None else out / "empirical_outcomes.csv"
        outcomes = empirical_outcomes(env, valves, cache, log, progress)
        seconds["empirical"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        X_bo, y_bo, storms_bo, bo_result = bo_samples(env, config.budget, config.seed, config.n_init, config.q,
                                                      config.model_options, progress)
        seconds["bo"] = time.perf_counter() - t0
        if log:
            log(f"BO (MLH-GP, {config.budget} evaluations): {seconds['bo']:.1f} s, "
                f"{bo_result.info.get('seconds_per_iteration', float('nan')):.2f} s per iteration")
        t0 = time.perf_counter()
        X_u, y_u, storms_u = uniform_samples(env, config.n_uniform, config.seed)
        seconds["uniform"] = time.perf_counter() - t0
        samples = {"bo": samples_frame(X_bo, storms_bo, y_bo), "uniform": samples_frame(X_u, storms_u, y_u)}

        t0 = time.perf_counter()
        predictions, rows, sampled_rows, fits = {}, [], [], {}
        for sampling in SAMPLINGS:
            X, y = samples[sampling][["valve"]].to_numpy(), samples[sampling]["y"].to_numpy()
            covered = sampled_valves(valves, X)
            for name in MODELS:
                model = fit_model(name, X, y, seed=config.seed, input_warping=config.input_warping)
                if name == "mlhgp":
                    fits[sampling] = _report_fit(model, sampling, log)
                predictions[(name, sampling)] = prediction = predict(model, valves)
                rows.append({"model": name, "sampling": sampling, **uq_metrics(prediction, outcomes)})
                if covered.any():
                    sampled_rows.append({"model": name, "sampling": sampling, "n_valves": int(covered.sum()),
                                         **uq_metrics(prediction, outcomes, covered)})
        metrics = pd.DataFrame(rows, columns=["model", "sampling", "std_error", "coverage95"])
        metrics_sampled = pd.DataFrame(sampled_rows,
                                       columns=["model", "sampling", "n_valves", "std_error", "coverage95"])
        seconds["models"] = time.perf_counter() - t0

        recommendation = risk_aware(valves, outcomes, config.quantile, config.tolerance, env.threshold)
        by_model = model_recommendation(predictions[("mlhgp", "bo")], valves, outcomes, config.quantile,
                                        config.tolerance)
        recommendation.extra["mlhgp_bo"] = by_model
        recommendation.text += " " + describe_model(by_model, config.budget, config.quantile)
        if risk_optimizer is not None:
            t0 = time.perf_counter()
            if out is None:
                decision = risk_bo_decision(risk_optimizer, valves, outcomes, config.tolerance)
            else:  # its run kept in OUT's table (resumed from it), its directory only while it runs
                with kept(out, out / "risk-bo", {"problem": env.name, "approach": "risk-bo"},
                          list(env.decision_names) + ["storm"]):
                    decision = risk_bo_decision(risk_optimizer, valves, outcomes, config.tolerance)
            recommendation.extra["risk_bo"] = decision
            recommendation.text += " " + describe_risk_bo(decision)
            seconds["risk_bo"] = time.perf_counter() - t0
            if log:
                log(f"risk-aware BO ({config.risk_budget} simulations): {seconds['risk_bo']:.1f} s")
        result = UQResult(valves, outcomes, empirical_summary(valves, outcomes), samples, predictions, metrics,
                          noise_dependence(valves, outcomes), recommendation, by_model, seconds, fits,
                          metrics_sampled)
        if out is not None:
            write_uq(out, result, config, env)
            write_figures(out, result, env)
        return result
    finally:
        if own:
            env.close()


def _report_fit(model, sampling: str, log: Callable[[str], None] | None) -> dict:
    """Algorithm 2's passes of a final MLH-GP, logged and as plain data."""
    if log:
        log(f"MLH-GP on {sampling} samples: Algorithm 2 "
            f"{'converged' if model.converged_ else 'did not converge'} in {model.n_iterations_} "
            "passes (largest change of log r: " + ", ".join(f"{c:.2f}" for c in model.convergence_history_) + ")")
    return {"passes": model.n_iterations_, "converged": model.converged_, "changes": model.convergence_history_}
