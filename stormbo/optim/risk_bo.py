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

from typing import Any, Sequence

import numpy as np
import torch
from botorch.acquisition.logei import qLogExpectedImprovement
from botorch.sampling import SobolQMCNormalSampler
from torch.quasirandom import SobolEngine

from stormbo.acquisition import optimize_acquisition
from stormbo.acquisition.risk import RISKS, RiskMeasure, quiet_jitter, risk_weights, transform
from stormbo.models import HomoscedasticGP, gp_options
from stormbo.models.over_storms import OverStorms, storm_features
from stormbo.optim.base import from_unit
from stormbo.optim.bo_base import BOBase
from stormbo.optim.evaluations import Evaluations
from stormbo.optim.storm_pairs import PairEvaluations, RiskResult, StormPairs
from stormbo.validation import choice, integer, number

__all__ = ["RiskAwareBO", "RiskResult", "STORM_RULES", "storm_features", "RISKS", "RiskMeasure", "risk_weights"]

#: How the storm of each simulation is chosen.
STORM_RULES = ("tail-variance", "variance", "random")
_TRANSFORMS = ("log", "none")


class RiskAwareBO(BOBase):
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
        risk: The risk measure over the ensemble: ``"cvar"``, ``"var"``, ``"mean"`` or
            ``"worst"``. Keyword-only, as what follows (``env, budget, seed`` are positional
            as for every optimizer of the registry).
        alpha: Risk level in (0, 1) (CVaR and VaR).
        n_init: Initial Sobol design over (decision, storm), in ``[2, budget]`` (default
            ``min(budget - 1, max(5, 2 (d + 1)))``).
        storm_rule: How the storm of a simulation is chosen: ``"tail-variance"`` (default),
            ``"variance"`` or ``"random"`` (:data:`STORM_RULES`, see the module).
        transform: ``"log"`` (Bilog, default; the risk is computed after mapping back) or ``"none"``.
        features: Storm features (see :func:`storm_features`; default: chosen automatically).
        q: Decisions proposed (jointly, by qLogEI of the risk) and simulated in parallel per
            iteration, each under its own storm (by ``storm_rule``, from the model at that
            decision): fewer, larger iterations for large budgets.
        num_restarts: L-BFGS-B restarts of the acquisition's optimization.
        raw_samples: Raw samples seeding the restarts.
        mc_samples: Quasi-MC samples of the acquisition and of the predicted risk.
        n_verify: The last simulations that verify the incumbent (see the module), in
            ``[0, budget - n_init]`` (default ``budget // 10``, at most ``budget - n_init``;
            an extended run verifies at the end of each budget it was run to).
        model_options: Options of :class:`~stormbo.models.HomoscedasticGP` (defaults:
            ``stormbo.models.GP_DEFAULTS["risk-bo"]``, no priors and a learned input warp;
            why, and how they differ from BO's: :mod:`stormbo.models`).
        **kwargs: ``out``, ``resume``, ``progress`` as for :class:`Optimizer`.
    """

    name = "risk-bo"
    evaluations_class = PairEvaluations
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
        self.risk = choice(risk, "risk", RISKS)
        self.alpha = number(alpha, "alpha", 0.0, 1.0, closed=False)
        self.storm_rule = choice(storm_rule, "storm_rule", STORM_RULES)
        self.transform = choice(transform, "transform", _TRANSFORMS)
        self.mc_samples = integer(mc_samples, "mc_samples")
        pairs = StormPairs(env)
        self.env, self.d = env, pairs.d
        super().__init__(pairs, budget, seed, n_init=n_init, q=q, num_restarts=num_restarts, raw_samples=raw_samples,
                         **kwargs)
        self.decision_bounds = self.bounds[:, :self.d]
        self.features, self.feature_names = storm_features(storms, features)
        self._custom_features = features is not None and not isinstance(features, (list, tuple))
        self.n_verify_option = integer(n_verify, "n_verify", 0, self.budget - self.n_init, none=True,
                                       bounds=f"[0, budget - n_init = {self.budget - self.n_init}]")
        self.model_options = gp_options("risk-bo", model_options)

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

    def default_n_init(self) -> int:
        """``min(budget - 1, max(5, 2 (d + 1)))``, the whole budget when it is 1 or 2."""
        return min(self.budget - 1, max(5, 2 * (self.d + 1))) if self.budget > 2 else self.budget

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
            rng = self._rng(iteration, 1, *([k] if k else []))  # k = 0: the stream of q = 1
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

    def propose(self, X: np.ndarray, y: np.ndarray, q: int, iteration: int) -> tuple[np.ndarray, np.ndarray]:
        r"""The next ``q`` (decision, storm) pairs given the simulations so far.

        Args:
            X: ``n x (d + 1)`` simulated (decision, storm index) rows.
            y: ``n`` their performances.
            q: Pairs to propose.
            iteration: The iteration (0-based), which seeds the step.

        Returns:
            ``q x d`` decisions and their ``q`` storms.
        """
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

    def verify(self, X: np.ndarray, y: np.ndarray, q: int, iteration: int) -> tuple[np.ndarray, np.ndarray]:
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
            X_more, more = self.propose(X, y, q - len(storms), iteration)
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

    def initial_design(self, n: int | None = None) -> np.ndarray:
        r"""``n x (d + 1)`` (default ``n = n_init``): scrambled Sobol decisions, each with a storm
        (its last Sobol coordinate, so the storms are spread over the ensemble)."""
        n = self.n_init if n is None else n
        unit = SobolEngine(self.d + 1, scramble=True, seed=self.seed).draw(n, dtype=torch.double).numpy()
        storms = np.minimum(np.floor(unit[:, self.d] * self.n_storms), self.n_storms - 1)
        return np.column_stack([from_unit(unit[:, :self.d], self.decision_bounds), storms])

    # --- the loop's steps (stormbo.optim.bo_base) ---------------------------------------------

    def _verification_start(self, evaluations: Evaluations) -> int:
        """The evaluation from which the run verifies: ``n_verify`` before the end of this
        run's budget, or of the earlier run it extends."""
        end = evaluations.n + evaluations.batch(evaluations.remaining)
        return end - self.n_verify(end)

    def next_batch(self, evaluations: Evaluations) -> int:
        q, start = evaluations.batch(self.q), self._verification_start(evaluations)
        return q if evaluations.n >= start else min(q, start - evaluations.n)  # the search stops where it starts

    def next_decisions(self, evaluations: Evaluations, q: int, iteration: int) -> np.ndarray:
        step = self.verify if evaluations.n >= self._verification_start(evaluations) else self.propose
        X_next, storms = step(evaluations.X, evaluations.y, q, iteration)
        return np.column_stack([X_next, storms.astype(np.float64)])

    def recommendation(self, evaluations: Evaluations) -> dict:
        x, risk, rule = self.recommend(evaluations.X, evaluations.y, verified=self.n_verify(self.budget) > 0)
        return {"recommended_x": x, "risk": risk, "features": self.feature_names, "storm_rule": self.storm_rule,
                "recommendation": rule}
