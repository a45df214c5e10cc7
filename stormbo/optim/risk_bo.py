r"""Risk-aware BO over a storm ensemble (Cakmak et al. 2020, "Bayesian optimization of risk
measures"), on BoTorch.

The performance ``f(x, w)`` of a decision ``x`` under storm ``w`` of an ensemble of ``n_w``
storms is modelled jointly, the storm described by its features (depth, peak intensity,
timing: :meth:`~stormbo.storms.ensemble.StormEnsemble.features`, scaled to [0, 1]; constant
and collinear ones dropped), so one simulation teaches the model about every storm like it.
What is optimized is a risk measure of ``f(x, .)`` over the ensemble, each storm of
probability ``1 / n_w``: ``"cvar"`` (the mean of the worst ``1 - alpha`` of the storms'
mass, Rockafellar-Uryasev), ``"var"`` (the ``alpha`` quantile), ``"mean"`` or ``"worst"``.

One unit of budget is one simulation of one (decision, storm) pair. Each iteration:

1. fit a GP (:class:`~stormbo.models.HomoscedasticGP`) to ``-transform(y)`` on the
   ``n x (d + p)`` inputs (decision, storm features);
2. choose the decision by qLogEI of the risk measure: the model's posterior at ``x`` is
   taken at every storm (BoTorch's ``AppendFeatures``), the MC samples are mapped back to
   the original units and reduced by :class:`RiskMeasure`, the incumbent is the best
   predicted risk among the decisions evaluated so far;
3. choose the storm to simulate it under (``storm_rule``): ``"tail-variance"`` (default),
   the storm of largest ``p_k * sd_k`` at ``x``, with ``p_k`` the weight the risk measure
   gives storm ``k`` (averaged over posterior samples: for CVaR the chance it is among the
   worst, for the mean ``1 / n_w``) and ``sd_k`` the posterior sd of ``f(x, w_k)``: to
   first order the risk at ``x`` is ``sum_k p_k f(x, w_k)``, and simulating storm ``k``
   removes the largest share ``p_k^2 sd_k^2`` of its variance. Storms that cannot be in
   the tail are never simulated for a decision, storms already known at ``x`` neither.
   ``"variance"`` (largest ``sd_k``) and ``"random"`` (uniform) are the rules to compare
   with (``stormbo/experiments/risk.py``).

The last ``n_verify`` simulations (default a tenth of the budget) verify instead of search:
each iteration takes the incumbent, the evaluated decision of lowest predicted risk, and
simulates it under the ``q`` storms the storm rule ranks first among those not yet
simulated at it, so the storms that decide its risk are simulated, not predicted. A
decision the search simulated once, under one storm, can have a confidently wrong
prediction under another: on UncertainGamma one recommendation, predicted at a CVaR of
4.0e4, flooded under the storm the rule ranked first (1.4e7; CVaR 7.1e6). When every storm
that can be in the tail is known at the incumbent, the next decision in predicted risk is
verified.

The recommendation is the decision of lowest predicted risk (posterior mean of the risk
measure over ``mc_samples`` samples, with the final model) among the verified decisions
(those simulated under at least two storms; among all evaluated decisions without a
verification phase): ``result.recommended_x`` and ``result.risk``.

The risk measures are :mod:`stormbo.acquisition.risk`'s (exact for ``n_w`` equiprobable
storms; why not BoTorch's ``CVaR`` / ``VaR`` is said there). Why qLogEI and not qLogNEI:
qLogNEI with a one-to-many input transform splits its baseline samples by ``q`` instead of
``q * n_w`` when ``cache_root`` is off (botorch 0.18.1, ``logei.py``), which a wrapped model
needs; hence qLogEI with the best predicted risk among the evaluated decisions as incumbent.

The history has one row per simulation with its ``storm`` (``evaluations.csv`` records it
as the last ``x_`` column, so a resumed run replays the storms exactly).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import pandas as pd
import torch
from botorch.acquisition.logei import qLogExpectedImprovement
from botorch.sampling import SobolQMCNormalSampler
from torch.quasirandom import SobolEngine

from stormbo.acquisition import optimize_acquisition
from stormbo.acquisition.risk import RISKS, RiskMeasure, quiet_jitter, risk_weights, transform
from stormbo.models import HomoscedasticGP
from stormbo.models.over_storms import OverStorms
from stormbo.optim.base import Optimizer, from_unit
from stormbo.optim.evaluations import Evaluations, OptimizationResult
from stormbo.validation import integer

__all__ = ["RiskAwareBO", "RiskResult", "STORM_RULES", "storm_features", "RISKS", "RiskMeasure", "risk_weights"]

#: How the storm of each simulation is chosen.
STORM_RULES = ("tail-variance", "variance", "random")
_TRANSFORMS = ("log", "none")


# --- storm features ---------------------------------------------------------------------

def storm_features(storms: Any, features: Sequence[str] | np.ndarray | None = None) -> tuple[np.ndarray, list[str]]:
    r"""The storms as model inputs: ``n_w x p`` features scaled to [0, 1], and their names.

    Args:
        storms: A :class:`~stormbo.storms.ensemble.StormEnsemble`.
        features: None (default): every feature of ``storms.features()``, leaving out the
            constant ones and those affine in one kept before them (an SCS Type II ensemble
            keeps ``depth`` alone: its peaks are proportional to it); names of those features;
            or your own ``n_w x p`` array.

    Returns:
        ``(F, names)``: ``n_w x p`` array in [0, 1] (min-max over the ensemble) and the
        ``p`` names (``feature_0..`` for an array).
    """
    if features is not None and not isinstance(features, (list, tuple)):
        F = np.asarray(features, dtype=np.float64)
        if F.ndim == 1:
            F = F[:, None]
        if F.ndim != 2 or F.shape[0] != storms.n_storms or not np.all(np.isfinite(F)):
            raise ValueError(f"features must be a finite n_storms x p array ({storms.n_storms} rows), got "
                             f"shape {F.shape}")
        names = [f"feature_{j}" for j in range(F.shape[1])]
        columns = dict(zip(names, F.T))
        keep = names
    else:
        columns = storms.features()
        if features is not None:
            unknown = [f for f in features if f not in columns]
            if unknown or not features:
                raise ValueError(f"unknown storm features {unknown}; choose among {', '.join(columns)}")
            keep = list(dict.fromkeys(features))
        else:
            keep = []
            for name, v in columns.items():
                if np.ptp(v) <= 1e-9 * max(1.0, float(np.max(np.abs(v)))):
                    continue
                if any(abs(np.corrcoef(v, columns[k])[0, 1]) > 1 - 1e-9 for k in keep):
                    continue
                keep.append(name)
            keep = keep or ["depth"]
    F = np.column_stack([columns[k] for k in keep])
    span = np.ptp(F, axis=0)
    F = (F - F.min(axis=0)) / np.where(span > 0, span, 1.0)
    return F, list(keep)


# --- the evaluation path of (decision, storm) pairs ---------------------------------------

class _StormPairs:
    r"""The objective the evaluation path sees: a row is ``(x_0 .. x_{d-1}, storm)``."""

    def __init__(self, env: Any):
        self.env, self.d = env, int(env.bounds.shape[1])
        bounds = env.bounds
        bounds = np.asarray(bounds.detach().cpu() if hasattr(bounds, "detach") else bounds, dtype=np.float64)
        self.bounds = np.column_stack([bounds, [0.0, float(env.storms.n_storms - 1)]])
        self.name = getattr(env, "name", type(env).__name__)

    def values(self, X: np.ndarray, callback: Any = None) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        return self.env.storm_values(X[:, :self.d], X[:, self.d].astype(np.int64), callback=callback)

    def __call__(self, X: Any) -> np.ndarray:
        return self.values(np.asarray(X, dtype=np.float64))[:, None]


class _PairEvaluations(Evaluations):
    r"""Evaluations whose last column is the storm: the history names it ``storm``."""

    def history(self) -> pd.DataFrame:
        frame = super().history()
        d = self.X.shape[1] - 1
        storm = frame.pop(f"x_{d}")
        frame.insert(3 + d, "storm", storm.astype(np.int64))
        return frame

    def result(self, seed: int, recommended: np.ndarray | None = None, info: dict | None = None) -> OptimizationResult:
        base = super().result(seed, recommended, info)
        d = self.X.shape[1] - 1
        return RiskResult(base.best_x[:d], base.best_y, base.recommended_x, base.history, base.optimizer, seed,
                          base.info)


@dataclass
class RiskResult(OptimizationResult):
    r"""An :class:`~stormbo.optim.OptimizationResult` with the predicted risk.

    Attributes:
        risk: The predicted risk measure of ``recommended_x`` (original units).
        best_x, best_y: The decision and performance of the best single simulation (one
            storm; not a risk).
    """

    risk: float = math.nan

    def to_dict(self) -> dict:
        return {**super().to_dict(), "risk": self.risk}


# --- the optimizer ----------------------------------------------------------------------

class RiskAwareBO(Optimizer):
    r"""BO of a risk measure of the performance over a storm ensemble (see the module).

    Example:
        >>> from stormbo.scenarios import UncertainTheta
        >>> result = RiskAwareBO(UncertainTheta(), risk="cvar", alpha=0.9, budget=100, seed=0).run()
        >>> result.recommended_x, result.risk, result.history["storm"]

    Args:
        env: An env with a storm ensemble: ``env.storms`` (a ``StormEnsemble`` of at least
            two storms), ``env.storm_values(X, storms)`` and ``env.bounds`` (e.g.
            :class:`~stormbo.scenarios.UncertainTheta`, ``UncertainGamma``).
        budget: Simulations, each one (decision, storm) pair, the initial design included.
        seed: Seed of the whole run.
        risk: ``"cvar"``, ``"var"``, ``"mean"`` or ``"worst"`` (keyword-only, as what follows;
            ``env, budget, seed`` are positional as for every optimizer of the registry).
        alpha: Risk level in (0, 1) (CVaR and VaR).
        n_init: Initial Sobol design over (decision, storm), in ``[2, budget]`` (default
            ``min(budget - 1, max(5, 2 (d + 1)))``).
        storm_rule: One of :data:`STORM_RULES` (default ``"tail-variance"``).
        transform: ``"log"`` (Bilog, default; the risk is computed after mapping back) or ``"none"``.
        features: Storm features (see :func:`storm_features`; default: chosen automatically).
        q: Decisions proposed (jointly, by qLogEI of the risk) and simulated in parallel per
            iteration, each under its own storm (by ``storm_rule``, from the model at that
            decision): fewer, larger iterations for large budgets.
        num_restarts, raw_samples: Of the acquisition's optimization.
        mc_samples: Quasi-MC samples of the acquisition and of the predicted risk.
        n_verify: The last simulations that verify the incumbent (see the module), in
            ``[0, budget - n_init]`` (default ``budget // 10``, at most ``budget - n_init``;
            an extended run verifies at the end of each budget it was run to).
        model_options: Options of :class:`~stormbo.models.HomoscedasticGP` (default
            ``{"input_warping": True}``: theta's performance falls steeply over the first
            16% of the opening and is flat after it, see :mod:`stormbo.experiments.uq`).
        **kwargs: ``out``, ``resume``, ``progress`` as for :class:`Optimizer`.
    """

    name = "risk-bo"
    evaluations_class = _PairEvaluations
    result_fields = ("risk",)

    def __init__(
        self,
        env: Any,
        budget: int = 100,
        seed: int = 0,
        *,
        risk: str = "cvar",
        alpha: float = 0.9,
        n_init: int | None = None,
        storm_rule: str = "tail-variance",
        transform: str = "log",
        features: Sequence[str] | np.ndarray | None = None,
        q: int = 1,
        num_restarts: int = 5,
        raw_samples: int = 128,
        mc_samples: int = 64,
        n_verify: int | None = None,
        model_options: dict | None = None,
        **kwargs: Any,
    ):
        storms = getattr(env, "storms", None)
        if not (callable(getattr(env, "storm_values", None)) and hasattr(storms, "features")
                and hasattr(storms, "n_storms")):
            raise ValueError(f"risk-bo needs an env with a storm ensemble (env.storms, env.storm_values), such as "
                            f"UncertainTheta or UncertainGamma; got {type(env).__name__}")
        if storms.n_storms < 2:
            raise ValueError(f"risk-bo needs at least 2 storms in the ensemble, got {storms.n_storms}")
        if risk not in RISKS:
            raise ValueError(f"risk must be one of {', '.join(RISKS)}, got {risk!r}")
        if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not 0.0 < alpha < 1.0:
            raise ValueError(f"alpha must be a number in (0, 1), got {alpha!r}")
        if storm_rule not in STORM_RULES:
            raise ValueError(f"storm_rule must be one of {', '.join(STORM_RULES)}, got {storm_rule!r}")
        if transform not in _TRANSFORMS:
            raise ValueError(f"transform must be one of {', '.join(_TRANSFORMS)}, got {transform!r}")
        for key, value in (("q", q), ("num_restarts", num_restarts), ("raw_samples", raw_samples),
                           ("mc_samples", mc_samples)):
            integer(value, key)
        super().__init__(_StormPairs(env), budget, seed, **kwargs)
        self.env, self.d = env, self.objective.d
        self.decision_bounds = self.bounds[:, :self.d]
        self.risk, self.alpha, self.storm_rule, self.transform = risk, float(alpha), storm_rule, transform
        self.features, self.feature_names = storm_features(storms, features)
        self._custom_features = features is not None and not isinstance(features, (list, tuple))
        self._n_init_default = n_init is None
        if n_init is None:
            n_init = min(self.budget - 1, max(5, 2 * (self.d + 1))) if self.budget > 2 else self.budget
        self.n_init = integer(n_init, "n_init", 2, self.budget, bounds=f"[2, budget={self.budget}]")
        self.num_restarts, self.raw_samples, self.mc_samples = int(num_restarts), int(raw_samples), int(mc_samples)
        self.q = int(q)
        self.n_verify_option = integer(n_verify, "n_verify", 0, self.budget - self.n_init, none=True,
                                       bounds=f"[0, budget - n_init = {self.budget - self.n_init}]")
        self.model_options = {"input_warping": True, **(model_options or {})}

    @property
    def n_storms(self) -> int:
        return self.env.storms.n_storms

    def config(self) -> dict:
        features = self.features.tolist() if self._custom_features else self.feature_names
        return {**super().config(), "risk": self.risk, "alpha": self.alpha, "n_init": self.n_init,
                "storm_rule": self.storm_rule, "transform": self.transform, "features": features,
                "storms": list(self.env.storms.names), "num_restarts": self.num_restarts,
                "raw_samples": self.raw_samples, "mc_samples": self.mc_samples, "model_options": self.model_options,
                "n_verify": "budget // 10" if self.n_verify_option is None else self.n_verify_option,
                **({"q": self.q} if self.q > 1 else {})}

    def n_verify(self, budget: int) -> int:
        """The simulations that verify the incumbent at the end of a run to ``budget``."""
        if self.n_verify_option is not None:
            return min(self.n_verify_option, max(0, budget - self.n_init))
        return min(budget // 10, max(0, budget - self.n_init))

    def _adopt(self, saved: dict) -> None:
        n_init = saved.get("n_init")
        if self._n_init_default and isinstance(n_init, int) and 2 <= n_init <= self.budget:
            self.n_init = n_init

    # --- the model and its predictions ------------------------------------------------------

    def fit(self, X: np.ndarray, y: np.ndarray, seed: int) -> OverStorms:
        r"""The GP of ``-transform(y)`` on (decision, storm features), ``X`` being ``n x (d + 1)``
        rows of (decision, storm index); returned as the model over every storm."""
        inputs = np.column_stack([X[:, :self.d], self.features[X[:, self.d].astype(np.int64)]])
        train_X = torch.as_tensor(inputs, dtype=torch.double)
        train_Y = torch.as_tensor(-transform(y, self.transform), dtype=torch.double).unsqueeze(-1)
        p = self.features.shape[1]
        bounds = torch.as_tensor(np.column_stack([self.decision_bounds, np.tile([[0.0], [1.0]], p)]),
                                 dtype=torch.double)
        with quiet_jitter():
            model = HomoscedasticGP(train_X, train_Y, bounds=bounds, seed=seed, **self.model_options).fit()
        return OverStorms(model, torch.as_tensor(self.features, dtype=torch.double))

    def objective_function(self) -> RiskMeasure:
        """The MC objective (``-risk``) of the acquisition."""
        return RiskMeasure(self.risk, self.alpha, self.n_storms, self.transform)

    def predicted_risk(self, model: OverStorms, X: np.ndarray, seed: int) -> np.ndarray:
        r"""The posterior mean of the risk measure at each of ``X`` (``n x d``): ``n`` array,
        over ``mc_samples`` quasi-MC samples of the joint posterior at every storm."""
        sampler = SobolQMCNormalSampler(torch.Size([self.mc_samples]), seed=seed)
        objective = self.objective_function()
        with torch.no_grad(), quiet_jitter():
            posterior = model.posterior(torch.tensor(np.asarray(X, dtype=np.float64)).unsqueeze(-2))  # a copy: X may be read-only
            values = objective(sampler(posterior))  # mc x n x 1
        return (-values.mean(dim=0)).reshape(-1).numpy()

    def choose_storm(self, model: OverStorms, x: np.ndarray, seed: int, iteration: int, k: int = 0,
                     taken: Sequence[int] = ()) -> int:
        r"""The storm to simulate decision ``x`` (``d``) under, by ``storm_rule``: ``k`` is its
        place in the iteration's batch, ``taken`` the storms the batch already simulates ``x``
        under (a deterministic simulator: the same pair twice would teach nothing)."""
        free = np.setdiff1d(np.arange(self.n_storms), np.asarray(taken, dtype=np.int64))
        if free.size == 0:
            free = np.arange(self.n_storms)
        if self.storm_rule == "random":
            entropy = [self.seed, iteration, 1] + ([k] if k else [])  # k = 0: the stream of q = 1
            rng = np.random.default_rng(np.random.SeedSequence(entropy))
            return int(rng.integers(self.n_storms)) if free.size == self.n_storms else int(rng.choice(free))
        score = self.storm_scores(model, x, seed)
        return int(free[int(np.argmax(score[free]))])

    def storm_scores(self, model: OverStorms, x: np.ndarray, seed: int) -> np.ndarray:
        r"""``n_storms`` scores of simulating decision ``x`` (``d``) under each storm, by
        ``storm_rule`` (``"tail-variance"``: ``p_k sd_k``; ``"variance"``: ``sd_k``; ``"random"``:
        the tail weight ``p_k``, 0 for a storm that cannot be in the tail)."""
        with torch.no_grad(), quiet_jitter():
            posterior = model.posterior(torch.as_tensor(x, dtype=torch.double).reshape(1, 1, -1))
            score = posterior.variance.reshape(-1).clamp_min(0.0).sqrt()
            if self.storm_rule != "variance":
                samples = SobolQMCNormalSampler(torch.Size([self.mc_samples]), seed=seed)(posterior)
                losses = self.objective_function().losses(samples).reshape(self.mc_samples, self.n_storms)
                weights = risk_weights(losses, self.risk, self.alpha).mean(dim=0)
                score = weights if self.storm_rule == "random" else weights * score
        return score.numpy()

    def propose(self, X: np.ndarray, y: np.ndarray, iteration: int, q: int = 1) -> tuple[np.ndarray, np.ndarray]:
        r"""The next ``q`` (decision, storm) pairs given the simulations so far (``n x (d + 1)``,
        ``n``): ``q x d`` decisions and ``q`` storms."""
        seed = self._seed(iteration)
        model = self.fit(X, y, seed)
        evaluated = np.unique(X[:, :self.d], axis=0)
        best = float(np.min(self.predicted_risk(model, evaluated, seed)))
        acq = qLogExpectedImprovement(model, best_f=-best, objective=self.objective_function(),
                                      sampler=SobolQMCNormalSampler(torch.Size([self.mc_samples]), seed=seed))
        bounds = torch.as_tensor(self.decision_bounds, dtype=torch.double)
        with quiet_jitter():
            candidates, _ = optimize_acquisition(acq, bounds, q=q, num_restarts=self.num_restarts,
                                                 raw_samples=self.raw_samples, seed=seed)
        X_next = candidates.numpy().reshape(q, self.d)
        storms: list[int] = []
        for k, x in enumerate(X_next):
            taken = [storms[j] for j in range(k) if np.array_equal(X_next[j], x)]
            storms.append(self.choose_storm(model, x, seed, iteration, k, taken))
        return X_next, np.array(storms, dtype=np.int64)

    def verify(self, X: np.ndarray, y: np.ndarray, iteration: int, q: int = 1) -> tuple[np.ndarray, np.ndarray]:
        r"""The next ``q`` (decision, storm) pairs of the verification phase: the incumbent
        (the evaluated decision of lowest predicted risk whose tail storms are not all
        simulated) under the storms ``storm_scores`` ranks first among those not simulated at
        it; the next decision in predicted risk when those run out. ``q x d`` and ``q``."""
        seed = self._seed(iteration)
        model = self.fit(X, y, seed)
        evaluated = np.unique(X[:, :self.d], axis=0)
        order = np.argsort(self.predicted_risk(model, evaluated, seed), kind="stable")
        decisions: list[np.ndarray] = []
        storms: list[int] = []
        for k in order:
            x = evaluated[k]
            known = set(X[np.all(X[:, :self.d] == x, axis=1), self.d].astype(np.int64).tolist())
            score = self.storm_scores(model, x, seed)
            ranked = [int(j) for j in np.argsort(-score, kind="stable") if int(j) not in known and score[j] > 0.0]
            for j in ranked[:q - len(storms)]:
                decisions.append(x)
                storms.append(j)
            if len(storms) == q:
                break
        if len(storms) < q:  # every tail storm known at every decision: the search takes the rest
            X_more, more = self.propose(X, y, iteration, q=q - len(storms))
            decisions.extend(X_more)
            storms.extend(more.tolist())
        return np.array(decisions).reshape(q, self.d), np.array(storms, dtype=np.int64)

    def recommend(self, X: np.ndarray, y: np.ndarray, verified: bool = False) -> tuple[np.ndarray, float, dict]:
        r"""The decision of lowest predicted risk, its predicted risk and plain data: among
        the decisions simulated under at least two storms if ``verified`` (and there are
        any), else among all evaluated decisions."""
        seed = self._seed(10**6)
        model = self.fit(X, y, seed)
        evaluated, counts = np.unique(X[:, :self.d], axis=0, return_counts=True)
        among = "the evaluated decisions"
        if verified and np.any(counts >= 2):
            evaluated, counts = evaluated[counts >= 2], counts[counts >= 2]
            among = "the verified decisions (simulated under at least two storms)"
        risks = self.predicted_risk(model, evaluated, seed)
        k = int(np.argmin(risks))
        return evaluated[k].copy(), float(risks[k]), {
            "rule": f"lowest predicted {self.risk} among {among}", "risk": self.risk, "alpha": self.alpha,
            "predicted": float(risks[k]), "n_decisions": len(evaluated), "storms_simulated": int(counts[k])}

    def initial_design(self) -> np.ndarray:
        r"""``n_init x (d + 1)``: scrambled Sobol decisions, each with a storm (its last
        Sobol coordinate, so the storms are spread over the ensemble)."""
        unit = SobolEngine(self.d + 1, scramble=True, seed=self.seed).draw(self.n_init, dtype=torch.double).numpy()
        storms = np.minimum(np.floor(unit[:, self.d] * self.n_storms), self.n_storms - 1)
        return np.column_stack([from_unit(unit[:, :self.d], self.decision_bounds), storms])

    def _seed(self, iteration: int) -> int:
        return int(np.random.SeedSequence([self.seed, iteration]).generate_state(1)[0])

    def _optimize(self, evaluations: Evaluations) -> dict:
        evaluations.evaluate(self.initial_design()[: evaluations.batch(self.n_init)])
        iteration, seconds = 0, []
        while evaluations.remaining > 0:
            t0 = time.perf_counter()
            end = evaluations.n + evaluations.batch(evaluations.remaining)  # the end of this run's budget, or
            start = end - self.n_verify(end)                              # of the earlier run it extends
            verifying = evaluations.n >= start
            q = evaluations.batch(self.q) if verifying else min(evaluations.batch(self.q), start - evaluations.n)
            pairs = evaluations.replayed(q)  # a resumed run's batches on disk
            if pairs is None:
                step = self.verify if verifying else self.propose
                X_next, storms = step(evaluations.X, evaluations.y, iteration, q=q)
                pairs = np.column_stack([X_next, storms.astype(np.float64)])
                seconds.append(time.perf_counter() - t0)
            evaluations.evaluate(pairs)
            iteration += 1
        x, risk, rule = self.recommend(evaluations.X, evaluations.y, verified=self.n_verify(self.budget) > 0)
        return {"recommended_x": x, "risk": risk, "iterations": iteration, "features": self.feature_names,
                "storm_rule": self.storm_rule,
                "seconds_per_iteration": float(np.mean(seconds)) if seconds else 0.0, "recommendation": rule}
