r"""The uncertainty-quantification experiment of the paper (Section 4.2, Fig. 6).

One basin (theta's P1, :class:`~stormbo.envs.UncertainTheta`) experiences one storm of an
ensemble, drawn uniformly at each evaluation; the performance of a valve opening is then
a random variable whose spread depends on the opening. The experiment asks whether a GP
surrogate learns that spread from 200 noisy evaluations:

1. **Empirical truth**: every valve position of a grid (101 by default) under every storm
   (in parallel, cached in ``DIR/empirical_outcomes.csv``): the mean and std of the
   performance per position (``std`` over the storms, i.e. of the uniform draw).
2. **Samples**: BO with the MLH-GP (``budget`` evaluations, one random storm each,
   Thompson sampling, no outcome transform) and ``n_uniform``
   uniform valve positions (one random storm each).
3. **Models**: ``HomoscedasticGP`` ("gp") and ``MostLikelyHeteroscedasticGP``
   ("mlhgp", Algorithm 2 run to convergence), both with a learned input warp
   (``input_warping``), fitted to each sample set. For every (model, sampling):

   - ``std_error = mean_v |sigma_model(v) - s(v)| / mean_v s(v)``, with
     ``sigma_model = sqrt(noise_variance)`` the predicted noise std and ``s`` the
     empirical std, over the grid;
   - ``coverage95``: share of all grid-by-storm outcomes inside the model's 95%
     predictive interval, ``mean +- 1.96 sqrt(latent variance + noise variance)``.

4. **Risk-aware recommendation** (:func:`risk_aware`): the opening that minimizes an
   upper quantile of the performance under the storm uncertainty, the openings that
   meet the objective under every storm, and the worst deviation from the expected
   performance there, in words.

:func:`run_uq` runs it all and writes ``empirical.csv``, ``metrics.csv``, ``fig6.png``
and the rest (see its docstring); ``stormbo uq --out DIR`` calls it.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

MODELS = ("gp", "mlhgp")
SAMPLINGS = ("uniform", "bo")
Z95 = 1.959963984540054  # 97.5% quantile of N(0, 1)


# --- empirical truth ------------------------------------------------------------------------

def valve_grid(n_valves: int = 101) -> np.ndarray:
    r"""``n_valves`` equally spaced openings from 0 to 1 (0.01 apart for 101).

    Args:
        n_valves: Number of openings, at least 2.

    Returns:
        ``n_valves`` array, rounded to 12 decimals (so 0.07 is 0.07).
    """
    if isinstance(n_valves, bool) or not isinstance(n_valves, (int, np.integer)) or n_valves < 2:
        raise ValueError(f"n_valves must be an integer >= 2, got {n_valves!r}")
    return np.round(np.linspace(0.0, 1.0, int(n_valves)), 12)


def empirical_outcomes(env, valves: np.ndarray, cache: str | Path | None = None,
                       log: Callable[[str], None] | None = None) -> np.ndarray:
    r"""Performance of every valve position under every storm, from ``cache`` if it holds
    the same grid, ensemble and scenario, else simulated (in parallel) and cached.

    Args:
        env: An :class:`~stormbo.envs.UncertainTheta`.
        valves: ``n_valves`` openings in [0, 1].
        cache: CSV path (``valve``, then one column per storm); a JSON file beside it
            (same stem) records what the table was computed for.
        log: Called with progress messages.

    Returns:
        ``n_valves x n_storms`` array.
    """
    valves = np.asarray(valves, dtype=np.float64).reshape(-1)
    key = _empirical_key(env, valves)
    if cache is not None:
        cache = Path(cache)
        meta = cache.with_suffix(".json")
        if cache.exists() and meta.exists() and json.loads(meta.read_text()) == key:
            header, table = read_table(cache)
            if header == ["valve", *env.storms.names] and np.array_equal(table[:, 0], valves):
                if log:
                    log(f"empirical grid: {len(valves)} x {env.n_storms} outcomes read from {cache}")
                return table[:, 1:]
    t0 = time.perf_counter()
    outcomes = env.evaluate_storms(valves[:, None])
    if log:
        log(f"empirical grid: {outcomes.size} simulations in {time.perf_counter() - t0:.1f} s")
    if cache is not None:
        _write_table(cache, ["valve", *env.storms.names], np.column_stack([valves, outcomes]))
        cache.with_suffix(".json").write_text(json.dumps(key, indent=2))
    return outcomes


def empirical_summary(valves: np.ndarray, outcomes: np.ndarray) -> pd.DataFrame:
    r"""``valve``, ``mean``, ``std`` of the performance over the storms per valve position.

    ``std`` is the population std (``ddof=0``): the storms are the whole ensemble the
    env draws from uniformly, so it is exactly the std of the noise of ``env(x)``.
    """
    outcomes = np.asarray(outcomes, dtype=np.float64)
    return pd.DataFrame({"valve": np.asarray(valves, dtype=np.float64), "mean": outcomes.mean(axis=1),
                         "std": outcomes.std(axis=1, ddof=0)})


def noise_dependence(valves: np.ndarray, outcomes: np.ndarray) -> dict:
    r"""Evidence that the noise depends on the valve.

    Returns:
        Plain data: the smallest and largest empirical std and where, their quartiles
        over the grid, and the Brown-Forsythe test (Levene's with medians) of equal
        spread across valve positions (``levene_p``; the storms are shared between
        positions, so read it as a descriptive statistic).
    """
    from scipy.stats import levene

    valves = np.asarray(valves, dtype=np.float64)
    std = np.asarray(outcomes).std(axis=1, ddof=0)
    lo, hi = int(np.argmin(std)), int(np.argmax(std))
    q25, q50, q75 = np.percentile(std, [25, 50, 75])
    varying = [row for row in np.asarray(outcomes) if np.ptp(row) > 0]
    p = float(levene(*varying, center="median").pvalue) if len(varying) >= 2 else float("nan")
    return {"std_min": float(std[lo]), "valve_of_std_min": float(valves[lo]),
            "std_max": float(std[hi]), "valve_of_std_max": float(valves[hi]),
            "std_q25": float(q25), "std_median": float(q50), "std_q75": float(q75),
            "std_max_over_median": float(std[hi] / q50) if q50 > 0 else float("inf"),
            "levene_p": p}


# --- samples ----------------------------------------------------------------------------------

def bo_samples(env, budget: int = 200, seed: int = 0, n_init: int = 5, q: int = 1,
               model_options: dict | None = None, progress=None):
    r"""BO with the MLH-GP on the noisy objective: one random storm per evaluation.

    ``BayesianOptimization(env, budget, seed, model="mlhgp", acquisition="ts",
    transform="none", deduplicate=False)``: Thompson sampling, since the EI forms fail
    on this noisy objective (see :mod:`stormbo.acquisition.thompson`) and qLogNEI took
    5-9 s per iteration at n = 200 here (over 20 minutes for the run). No transform: the
    performance lies in [1, e^2] and its scale is what is modelled. Repeats are allowed
    (a repeat is a new storm). The env's storm draws are reset to ``seed`` first.

    Returns:
        ``(X, y, storms, result)``: ``budget x 1`` valves, ``budget`` performances, the
        ``budget`` storm indices drawn, and the ``OptimizationResult``.
    """
    from stormbo.optim.bo import BayesianOptimization

    env.reset(seed)
    optimizer = BayesianOptimization(env, budget=budget, seed=seed, n_init=n_init, model="mlhgp",
                                     acquisition="ts", q=q, transform="none",
                                     model_options=model_options, deduplicate=False, progress=progress)
    result = optimizer.run()
    storms = np.asarray(env.drawn, dtype=np.int64)
    history = result.history
    X = history[[c for c in history.columns if c.startswith("x_")]].to_numpy(dtype=np.float64)
    y = history["y"].to_numpy(dtype=np.float64)
    if len(storms) != len(y):  # pragma: no cover - every evaluation is simulated here
        raise RuntimeError(f"{len(storms)} storm draws for {len(y)} evaluations")
    return X, y, storms, result


def uniform_samples(env, n: int = 200, seed: int = 0):
    r"""``n`` valve positions uniform in [0, 1], one random storm each (``env(X)``).

    The positions come from ``SeedSequence([seed, 1])``; the env's draws are reset to a
    seed derived from ``SeedSequence([seed, 2])``.

    Returns:
        ``(X, y, storms)``: ``n x 1``, ``n``, ``n``.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"n_uniform must be an integer >= 2, got {n!r}")
    X = np.random.default_rng(np.random.SeedSequence([seed, 1])).random((int(n), 1))
    env.reset(_derived(seed, 2))
    y = env.values(X)
    return X, y, env.last_storms.astype(np.int64)


# --- models and metrics -----------------------------------------------------------------------

def fit_model(name: str, train_X, train_Y, seed: int = 0, **options):
    r"""``HomoscedasticGP`` ("gp") or ``MostLikelyHeteroscedasticGP`` ("mlhgp") fitted to
    ``train_X`` (``n x 1`` valves in [0, 1]) and ``train_Y`` (``n`` or ``n x 1``
    performances, original orientation and units); ``options`` go to the model (e.g.
    ``input_warping=True``, ``max_iter``)."""
    import torch

    from stormbo.models import HomoscedasticGP, MostLikelyHeteroscedasticGP

    classes = {"gp": HomoscedasticGP, "mlhgp": MostLikelyHeteroscedasticGP}
    if name not in classes:
        raise ValueError(f"model must be one of {list(classes)}, got {name!r}")
    X = torch.tensor(np.array(train_X, dtype=np.float64).reshape(len(train_Y), -1), dtype=torch.double)
    Y = torch.tensor(np.array(train_Y, dtype=np.float64).reshape(-1, 1), dtype=torch.double)
    bounds = torch.tensor([[0.0] * X.shape[1], [1.0] * X.shape[1]], dtype=torch.double)
    return classes[name](X, Y, bounds=bounds, seed=seed, **options).fit()


def predict(model, valves: np.ndarray) -> pd.DataFrame:
    r"""A fitted model's predictions on the grid.

    Returns:
        DataFrame with ``valve``, ``mean``, ``std`` (predictive: latent plus noise) and
        ``noise_std`` (the predicted noise std, ``sqrt(noise_variance)``).
    """
    import torch

    grid = torch.tensor(np.array(valves, dtype=np.float64).reshape(-1, 1), dtype=torch.double)
    with torch.no_grad():
        posterior = model.posterior(grid, observation_noise=True)
        mean = posterior.mean.reshape(-1).numpy()
        var = posterior.variance.reshape(-1).numpy()
        noise = model.noise_variance(grid).reshape(-1).numpy()
    return pd.DataFrame({"valve": grid.reshape(-1).numpy(), "mean": mean, "std": np.sqrt(np.maximum(var, 0.0)),
                         "noise_std": np.sqrt(np.maximum(noise, 0.0))})


def uq_metrics(prediction: pd.DataFrame, outcomes: np.ndarray, where: np.ndarray | None = None) -> dict:
    r"""``std_error`` and ``coverage95`` of one model's grid predictions.

    Args:
        prediction: :func:`predict` on the grid of ``outcomes``.
        outcomes: ``n_valves x n_storms`` empirical outcomes.
        where: Optional ``n_valves`` boolean mask: the metrics over those openings only
            (e.g. :func:`sampled_valves`).

    Returns:
        ``{"std_error": ..., "coverage95": ...}``; ``std_error`` is NaN when the empirical
        std is 0 at every opening considered.
    """
    outcomes = np.asarray(outcomes, dtype=np.float64)
    if len(prediction) != outcomes.shape[0]:
        raise ValueError(f"{len(prediction)} predictions for {outcomes.shape[0]} valve positions")
    rows = np.ones(len(outcomes), dtype=bool) if where is None else np.asarray(where, dtype=bool)
    if rows.shape != (len(outcomes),) or not rows.any():
        raise ValueError(f"where must be a non-empty mask of {len(outcomes)} openings")
    s = outcomes[rows].std(axis=1, ddof=0)
    sigma = prediction["noise_std"].to_numpy()[rows]
    # Undefined (NaN) where no opening has any spread: nothing to be relative to.
    std_error = float(np.mean(np.abs(sigma - s)) / np.mean(s)) if np.mean(s) > 0 else float("nan")
    mean, sd = prediction["mean"].to_numpy()[rows, None], prediction["std"].to_numpy()[rows, None]
    inside = np.abs(outcomes[rows] - mean) <= Z95 * sd
    return {"std_error": std_error, "coverage95": float(inside.mean())}


def sampled_valves(valves: np.ndarray, X: np.ndarray, radius: float = 0.02, min_samples: int = 3) -> np.ndarray:
    r"""The openings of the grid a sample set covers: at least ``min_samples`` samples
    within ``radius``.

    BO spends its evaluations where the performance is good; a model cannot know the
    noise where it has no samples. The metrics over these openings separate what a model
    learned from its samples from what it extrapolated.

    Args:
        valves: ``n_valves`` grid.
        X: ``n`` (or ``n x 1``) sampled openings.
        radius: Half-width of the neighbourhood (0.02: two grid steps of 0.01).
        min_samples: Samples needed in it.

    Returns:
        ``n_valves`` boolean mask.
    """
    valves = np.asarray(valves, dtype=np.float64)
    X = np.asarray(X, dtype=np.float64).reshape(-1)
    counts = (np.abs(valves[:, None] - X[None, :]) <= radius + 1e-12).sum(axis=1)
    return counts >= min_samples


# --- risk-aware recommendation -----------------------------------------------------------------

@dataclass
class RiskAwareRecommendation:
    r"""The opening of least risk and the openings that meet the objective under every storm.

    Attributes:
        valve: The opening that minimizes the ``quantile`` of the performance over the storms.
        quantile: The upper quantile used (e.g. 0.95).
        value: That quantile at ``valve``.
        meets: Openings (grid values) whose performance is at most ``exp(tolerance)``
            under every storm, i.e. flooding plus exceedance at most ``tolerance`` of
            the inflow (0: no flooding and the outflow never above the threshold).
        ranges: ``meets`` as contiguous ``[low, high]`` runs of the grid.
        worst_deviation: Over ``meets`` (or at ``valve`` when ``meets`` is empty), the
            largest ``|performance under a storm - mean over the storms|``.
        n_storms: Storms in the ensemble.
        storms_met_at_valve: How many storms ``valve`` meets the objective under.
        text: The finding in words.
        extra: ``near_range`` (openings meeting the objective under at least ``quantile`` of
            the storms, around ``valve``) and its ``near_worst_deviation``; the model's
            recommendation once :func:`run_uq` adds it.
    """

    valve: float
    quantile: float
    value: float
    meets: list
    ranges: list
    worst_deviation: float
    n_storms: int
    storms_met_at_valve: int
    tolerance: float = 0.0
    text: str = ""
    extra: dict = field(default_factory=dict)


def risk_aware(valves: np.ndarray, outcomes: np.ndarray, quantile: float = 0.95,
               tolerance: float = 0.0, threshold: float = 1.0) -> RiskAwareRecommendation:
    r"""The risk-aware recommendation from the outcomes of a grid under every storm.

    Args:
        valves: ``n_valves`` openings.
        outcomes: ``n_valves x n_storms`` performances (``exp(F/I + E/I)``, lower is better).
        quantile: Upper quantile minimized (numpy's linear interpolation over the storms).
        tolerance: Share of the inflow that may flood or exceed the threshold, >= 0.
        threshold: The outflow threshold (m3/s), for the text.

    Returns:
        A :class:`RiskAwareRecommendation`.
    """
    valves = np.asarray(valves, dtype=np.float64)
    outcomes = np.asarray(outcomes, dtype=np.float64)
    if outcomes.ndim != 2 or outcomes.shape[0] != len(valves):
        raise ValueError(f"outcomes must be n_valves x n_storms ({len(valves)} rows), got {outcomes.shape}")
    if not 0.5 <= quantile < 1.0:
        raise ValueError(f"quantile must be in [0.5, 1), got {quantile!r}")
    if not (math.isfinite(tolerance) and tolerance >= 0.0):
        raise ValueError(f"tolerance must be finite and >= 0, got {tolerance!r}")
    n_storms = outcomes.shape[1]
    upper = np.quantile(outcomes, quantile, axis=1)
    best = int(np.argmin(upper))
    limit = math.exp(tolerance)
    met = outcomes <= limit
    ok = met.all(axis=1)
    idx = np.flatnonzero(ok)
    ranges = _runs(idx, valves)
    deviation_rows = idx if len(idx) else np.array([best])
    dev = np.abs(outcomes[deviation_rows] - outcomes[deviation_rows].mean(axis=1, keepdims=True))
    worst = float(dev.max())
    what = (f"keep the outflow below {threshold:g} m3/s without flooding" if tolerance == 0.0 else
            f"keep flooding plus exceedance of {threshold:g} m3/s below {100 * tolerance:g}% of the inflow")
    pct = f"{100 * quantile:g}%"
    if len(idx):
        spans = " and ".join(f"{lo:.2f}" if lo == hi else f"{lo:.2f} to {hi:.2f}" for lo, hi in ranges)
        single = len(idx) == 1
        verb = what.replace("keep ", "keeps ", 1) if single else what
        subject = f"Only the valve opening {spans}" if single else f"Valve openings {spans}"
        text = (f"{subject} {verb} under every one of the {n_storms} storms; there the performance "
                f"deviates from its expected value by at most {worst:.3f}, whichever storm occurs. ")
        failing = (~met).sum(axis=1)
        below, above = valves < ranges[0][0], valves > ranges[-1][1]
        parts = []
        if below.any():
            parts.append(f"every smaller opening fails under at least {int(failing[below].min())}")
        if above.any():
            parts.append(f"every wider one under at least {int(failing[above].min())}")
        if parts:
            sentence = " and ".join(parts)
            text += sentence[0].upper() + sentence[1:] + f" of the {n_storms} storms. "
    else:
        text = (f"No valve opening {what} under all {n_storms} storms; at the least risky one the "
                f"performance deviates from its expected value by up to {worst:.3f}. ")
    share = met.mean(axis=1)
    near = np.flatnonzero(share >= quantile)
    if len(near) and (len(near) != len(idx) or not np.array_equal(near, idx)):
        runs = _runs(near, valves)
        run = next((r for r in runs if r[0] <= valves[best] <= r[1]), runs[0])
        inside = (valves >= run[0]) & (valves <= run[1])
        dev_near = float(np.abs(outcomes[inside] - outcomes[inside].mean(axis=1, keepdims=True)).max())
        text += (f"Openings {run[0]:.2f} to {run[1]:.2f} meet it under at least {pct} of the storms, deviating "
                 f"from their expected performance by at most {dev_near:.3f}. ")
        extra = {"near_range": run, "near_worst_deviation": dev_near}
    else:
        extra = {}
    text += (f"The opening that minimizes the {pct} quantile of the performance over the storms is "
             f"{valves[best]:.2f} ({pct} quantile {upper[best]:.4f}, mean {outcomes[best].mean():.4f}); "
             f"it meets the objective under {int(met[best].sum())} of {n_storms} storms.")
    return RiskAwareRecommendation(float(valves[best]), float(quantile), float(upper[best]),
                                   [float(v) for v in valves[idx]], ranges, worst, n_storms,
                                   int(met[best].sum()), float(tolerance), text.strip(), extra)


def model_recommendation(prediction: pd.DataFrame, valves: np.ndarray, outcomes: np.ndarray,
                         quantile: float = 0.95, tolerance: float = 0.0) -> dict:
    r"""The risk-aware decision a model would make (argmin of its predictive ``quantile``,
    ``mean + z_q std``), checked against the empirical outcomes.

    Returns:
        Plain data: ``valve``, ``predicted_quantile``, ``empirical_quantile``,
        ``storms_met`` and ``n_storms``.
    """
    from scipy.stats import norm

    z = float(norm.ppf(quantile))
    predicted = prediction["mean"].to_numpy() + z * prediction["std"].to_numpy()
    best = int(np.argmin(predicted))
    outcomes = np.asarray(outcomes, dtype=np.float64)
    return {"valve": float(np.asarray(valves)[best]), "predicted_quantile": float(predicted[best]),
            "empirical_quantile": float(np.quantile(outcomes[best], quantile)),
            "storms_met": int((outcomes[best] <= math.exp(tolerance)).sum()), "n_storms": int(outcomes.shape[1])}


# --- the whole experiment -------------------------------------------------------------------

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
        input_warping: Learned input warp of the final GP and MLH-GP (default on: the
            mean falls steeply over the first 16% of the range and is flat after it;
            without the warp both models take that drop for noise, see
            :class:`~stormbo.models.MostLikelyHeteroscedasticGP`).
        quantile: Upper quantile of the risk-aware recommendation.
        tolerance: Share of the inflow allowed to flood or exceed (0: none).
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

    def check(self):
        """Validate the sizes and seeds (``ValueError`` naming the field); returns ``self``."""
        for name in ("budget", "n_uniform", "n_init", "q"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.n_uniform < 2:
            raise ValueError(f"n_uniform must be >= 2, got {self.n_uniform}")
        if not 2 <= self.n_init <= self.budget:
            raise ValueError(f"n_init must be in [2, budget={self.budget}], got {self.n_init}")
        valve_grid(self.n_valves)
        if not isinstance(self.input_warping, bool):
            raise ValueError(f"input_warping must be True or False, got {self.input_warping!r}")
        if not 0.5 <= self.quantile < 1.0:
            raise ValueError(f"quantile must be in [0.5, 1), got {self.quantile!r}")
        return self


@dataclass
class UQResult:
    r"""What :func:`run_uq` returns (everything it also writes).

    Attributes:
        valves: ``n_valves`` grid.
        outcomes: ``n_valves x n_storms`` empirical performances.
        empirical: ``valve``, ``mean``, ``std``.
        samples: ``{"bo" | "uniform": DataFrame valve, storm, y}``.
        predictions: ``{(model, sampling): DataFrame valve, mean, std, noise_std}``.
        metrics: ``model``, ``sampling``, ``std_error``, ``coverage95``.
        noise: :func:`noise_dependence`.
        recommendation: :func:`risk_aware` on the empirical outcomes.
        model_recommendation: :func:`model_recommendation` of the MLH-GP fitted to the BO samples.
        seconds: Wall time of each stage.
        fits: ``{sampling: {"passes": n, "converged": bool}}`` of the final MLH-GPs.
        metrics_sampled: ``model``, ``sampling``, ``n_valves``, ``std_error``,
            ``coverage95`` over the openings the sampling covers (:func:`sampled_valves`).
    """

    valves: np.ndarray
    outcomes: np.ndarray
    empirical: pd.DataFrame
    samples: dict
    predictions: dict
    metrics: pd.DataFrame
    noise: dict
    recommendation: RiskAwareRecommendation
    model_recommendation: dict
    seconds: dict
    fits: dict = field(default_factory=dict)
    metrics_sampled: pd.DataFrame | None = None


def run_uq(env=None, out: str | Path | None = None, config: UQConfig | None = None,
           log: Callable[[str], None] | None = None, progress=None) -> UQResult:
    r"""Run the whole experiment.

    Writes, when ``out`` is given:

    - ``storms.csv`` (the ensemble) and ``storms.png``;
    - ``empirical_outcomes.csv`` (``valve`` x storms; reused by a later run with the same
      grid, ensemble and scenario) and ``empirical.csv`` (``valve``, ``mean``, ``std``);
    - ``samples_bo.csv``, ``samples_uniform.csv`` (``valve``, ``storm``, ``y``);
    - ``predictions.csv`` (``model``, ``sampling``, ``valve``, ``mean``, ``std``, ``noise_std``);
    - ``metrics.csv`` (``model`` in gp, mlhgp; ``sampling`` in bo, uniform; ``std_error``,
      ``coverage95``) and ``metrics_sampled.csv`` (the same over the openings each
      sampling covers, :func:`sampled_valves`, with their number ``n_valves``);
    - ``recommendation.txt``; ``uq.json`` (config, timings, noise evidence, recommendations,
      metrics); ``fig6.png``.

    Args:
        env: An :class:`~stormbo.envs.UncertainTheta` (default: ``UncertainTheta()``,
            closed at the end).
        out: Output directory (None: nothing written, nothing cached).
        config: Sizes and seeds (default :class:`UQConfig`).
        log: Called with progress messages (e.g. ``print``).
        progress: BO's progress bar (None: on a terminal only).

    Returns:
        A :class:`UQResult`.
    """
    from stormbo.envs import UncertainTheta

    config = (config or UQConfig()).check()
    own = env is None
    env = UncertainTheta() if own else env
    out = None if out is None else Path(out)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    seconds = {}
    try:
        t0 = time.perf_counter()
        valves = valve_grid(config.n_valves)
        if out is not None:
            env.storms.to_csv(out / "storms.csv")
        outcomes = empirical_outcomes(env, valves, None if out is None else out / "empirical_outcomes.csv", log)
        seconds["empirical"] = time.perf_counter() - t0
        empirical = empirical_summary(valves, outcomes)
        noise = noise_dependence(valves, outcomes)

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
        samples = {"bo": _samples_frame(X_bo, storms_bo, y_bo), "uniform": _samples_frame(X_u, storms_u, y_u)}

        t0 = time.perf_counter()
        predictions, rows, sampled_rows, fits = {}, [], [], {}
        for sampling in SAMPLINGS:
            frame = samples[sampling]
            X, y = frame[["valve"]].to_numpy(), frame["y"].to_numpy()
            covered = sampled_valves(valves, X)
            for model_name in MODELS:
                model = fit_model(model_name, X, y, seed=config.seed, input_warping=config.input_warping)
                if model_name == "mlhgp":
                    fits[sampling] = {"passes": model.n_iterations_, "converged": model.converged_,
                                      "changes": model.convergence_history_}
                    if log:
                        log(f"MLH-GP on {sampling} samples: Algorithm 2 "
                            f"{'converged' if model.converged_ else 'did not converge'} in {model.n_iterations_} "
                            "passes (largest change of log r: "
                            + ", ".join(f"{c:.2f}" for c in model.convergence_history_) + ")")
                prediction = predict(model, valves)
                predictions[(model_name, sampling)] = prediction
                rows.append({"model": model_name, "sampling": sampling, **uq_metrics(prediction, outcomes)})
                if covered.any():
                    sampled_rows.append({"model": model_name, "sampling": sampling, "n_valves": int(covered.sum()),
                                         **uq_metrics(prediction, outcomes, covered)})
        metrics = pd.DataFrame(rows, columns=["model", "sampling", "std_error", "coverage95"])
        metrics_sampled = pd.DataFrame(sampled_rows,
                                       columns=["model", "sampling", "n_valves", "std_error", "coverage95"])
        seconds["models"] = time.perf_counter() - t0

        recommendation = risk_aware(valves, outcomes, config.quantile, config.tolerance, env.threshold)
        by_model = model_recommendation(predictions[("mlhgp", "bo")], valves, outcomes, config.quantile,
                                        config.tolerance)
        recommendation.extra["mlhgp_bo"] = by_model
        recommendation.text += (
            f" The MLH-GP fitted to the {config.budget} BO evaluations recommends {by_model['valve']:.2f} "
            f"(predicted {100 * config.quantile:g}% quantile {by_model['predicted_quantile']:.4f}; empirically "
            f"{by_model['empirical_quantile']:.4f}, meeting the objective under {by_model['storms_met']} of "
            f"{by_model['n_storms']} storms).")
        result = UQResult(valves, outcomes, empirical, samples, predictions, metrics, noise, recommendation,
                          by_model, seconds, fits, metrics_sampled)
        if out is not None:
            _write_outputs(out, result, config, env)
        return result
    finally:
        if own:
            env.close()


def read_uq(out: str | Path) -> UQResult:
    r"""The :class:`UQResult` of a finished :func:`run_uq` read back from its directory.

    Everything comes from the plain files ``run_uq`` wrote (``empirical_outcomes.csv``,
    ``samples_*.csv``, ``predictions.csv``, ``metrics.csv``, ``metrics_sampled.csv``,
    ``uq.json``); nothing is
    simulated or fitted, so a figure or a table of a 20-minute run is redrawn in a
    second, e.g. by the uncertainty notebook.

    Args:
        out: The ``out`` directory of a finished ``run_uq``.

    Returns:
        The result; ``empirical`` is recomputed from the outcomes (as ``run_uq`` does).

    Raises:
        FileNotFoundError: naming the first missing file.
    """
    out = Path(out)
    names = ["uq.json", "empirical_outcomes.csv", "samples_uniform.csv", "samples_bo.csv", "predictions.csv",
             "metrics.csv", "metrics_sampled.csv"]
    for name in names:
        if not (out / name).exists():
            raise FileNotFoundError(f"{out / name} is missing: is {out} the output of a finished `stormbo uq`?")
    summary = json.loads((out / "uq.json").read_text())
    header, table = read_table(out / "empirical_outcomes.csv")
    valves, outcomes = table[:, 0], table[:, 1:]
    samples = {s: pd.read_csv(out / f"samples_{s}.csv") for s in SAMPLINGS}
    frame = pd.read_csv(out / "predictions.csv")
    predictions = {(m, s): g.drop(columns=["model", "sampling"]).reset_index(drop=True)
                   for (m, s), g in frame.groupby(["model", "sampling"], sort=False)}
    recommendation = RiskAwareRecommendation(**summary["recommendation"])
    return UQResult(valves, outcomes, empirical_summary(valves, outcomes), samples, predictions,
                    pd.read_csv(out / "metrics.csv"), summary["noise"], recommendation,
                    recommendation.extra.get("mlhgp_bo", {}), summary["seconds"], summary.get("mlhgp_fits", {}),
                    pd.read_csv(out / "metrics_sampled.csv"))


# --- the figure -----------------------------------------------------------------------------

def plot_uq(result: UQResult):
    r"""The paper's Fig. 6: rows GP and MLH-GP, columns uniform and BO sampling; each panel
    the empirical band (mean +- 1.96 std over the storms) against the model's 95%
    predictive band and mean, with the samples.

    Returns:
        The matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, sharey=True)
    emp = result.empirical
    metrics = result.metrics.set_index(["model", "sampling"])
    titles = {"gp": "GP", "mlhgp": "MLH-GP"}
    for r, model_name in enumerate(MODELS):
        for c, sampling in enumerate(SAMPLINGS):
            ax = axes[r][c]
            pred = result.predictions[(model_name, sampling)]
            ax.fill_between(emp["valve"], emp["mean"] - Z95 * emp["std"], emp["mean"] + Z95 * emp["std"],
                            color="C1", alpha=0.35, lw=0, label="empirical (mean ± 1.96 std)")
            color = "0.45" if model_name == "gp" else "C0"
            ax.fill_between(pred["valve"], pred["mean"] - Z95 * pred["std"], pred["mean"] + Z95 * pred["std"],
                            color=color, alpha=0.3, lw=0, label=f"{titles[model_name]} 95% predictive")
            ax.plot(pred["valve"], pred["mean"], color=color, lw=1.2, label=f"{titles[model_name]} mean")
            s = result.samples[sampling]
            ax.plot(s["valve"], s["y"], ".", color="C3", ms=3, alpha=0.6, label=f"{len(s)} samples")
            m = metrics.loc[(model_name, sampling)]
            ax.set_title(f"{titles[model_name]}, {sampling} sampling: std error {m['std_error']:.2f}, "
                         f"coverage {m['coverage95']:.2f}", fontsize=9)
            if r == 1:
                ax.set_xlabel("valve opening of P1")
            if c == 0:
                ax.set_ylabel("performance exp(F/I + E/I)")
            ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig


# --- plumbing ---------------------------------------------------------------------------------

def _derived(seed: int, stream: int) -> int:
    return int(np.random.SeedSequence([int(seed), int(stream)]).generate_state(1)[0])


def _samples_frame(X, storms, y) -> pd.DataFrame:
    return pd.DataFrame({"valve": np.asarray(X, dtype=np.float64).reshape(-1),
                         "storm": np.asarray(storms, dtype=np.int64), "y": np.asarray(y, dtype=np.float64)})


def _runs(idx: np.ndarray, valves: np.ndarray) -> list:
    runs = []
    for i in idx:
        if runs and i == runs[-1][2] + 1:
            runs[-1][1], runs[-1][2] = float(valves[i]), int(i)
        else:
            runs.append([float(valves[i]), float(valves[i]), int(i)])
    return [[lo, hi] for lo, hi, _ in runs]


def _empirical_key(env, valves) -> dict:
    storms = env.storms
    digest = hashlib.sha256(storms.intensity.tobytes() + repr((storms.step_minutes, storms.names)).encode())
    return {"scenario": env.name, "objective": repr(env.objective), "fixed": env.fixed,
            "drain_hours": env.drain_hours, "storms_sha256": digest.hexdigest(), "n_valves": len(valves)}


def read_table(path: str | Path) -> tuple[list, np.ndarray]:
    r"""A numeric CSV written by this module: ``(header, rows x columns float64 array)``,
    every float exactly as written."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path} is empty")
    try:
        values = np.array([[float(v) for v in row] for row in rows[1:]], dtype=np.float64)
    except ValueError as exc:
        raise ValueError(f"{path}: not a numeric table: {exc}") from None
    return rows[0], values.reshape(len(rows) - 1, len(rows[0]))


def _write_table(path: Path, header: list, values: np.ndarray):
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for row in np.asarray(values, dtype=np.float64):
            writer.writerow([repr(float(v)) for v in row])


def _write_outputs(out: Path, result: UQResult, config: UQConfig, env):
    import matplotlib.pyplot as plt

    result.empirical.to_csv(out / "empirical.csv", index=False)
    for sampling, frame in result.samples.items():
        frame.to_csv(out / f"samples_{sampling}.csv", index=False)
    frames = [p.assign(model=m, sampling=s) for (m, s), p in result.predictions.items()]
    pd.concat(frames)[["model", "sampling", "valve", "mean", "std", "noise_std"]].to_csv(
        out / "predictions.csv", index=False)
    result.metrics.to_csv(out / "metrics.csv", index=False)
    result.metrics_sampled.to_csv(out / "metrics_sampled.csv", index=False)
    (out / "recommendation.txt").write_text(result.recommendation.text + "\n")
    summary = {"config": asdict(config), "scenario": repr(env), "objective": repr(env.objective),
               "seconds": result.seconds, "noise": result.noise, "mlhgp_fits": result.fits,
               "recommendation": {k: v for k, v in asdict(result.recommendation).items()},
               "metrics": result.metrics.to_dict(orient="records"),
               "metrics_sampled": result.metrics_sampled.to_dict(orient="records")}
    (out / "uq.json").write_text(json.dumps(summary, indent=2))
    fig = plot_uq(result)
    fig.savefig(out / "fig6.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    fig = env.storms.plot()
    fig.savefig(out / "storms.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
