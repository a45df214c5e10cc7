r"""Bayesian optimization: Algorithm 1 of the paper, on BoTorch.

1. Evaluate a scrambled Sobol design of ``n_init`` decisions.
2. Fit the surrogate (``HomoscedasticGP`` or ``MostLikelyHeteroscedasticGP``) to the
   transformed performance.
3. Maximize the acquisition (LogEI by default; qLogEI for batches of ``q``; qLogNEI for
   noisy objectives) with ``optimize_acqf``; evaluate the ``q`` candidates (in parallel).
   A candidate that repeats an evaluated decision is replaced by a fresh Sobol point (the
   simulator is deterministic: a repeat would teach nothing; ``deduplicate=False`` for
   noisy objectives).
4. Refit and repeat until ``budget`` evaluations. Recommend the best evaluated decision;
   on a noisy objective (``deduplicate=False``) the evaluated decision of lowest model
   mean, the paper's ``argmin F_N(x)``, which discounts a lucky draw.

Outcome transform. The stormwater objectives mix a continuous exceedance (1e2 - 1e5) with
penalties of 1e4 - 1e9 per step (flooding, water left in basins), so raw values span up to
ten orders of magnitude (gamma: 1.3e3 - 7.5e8 over uniform decisions, epsilon: 3.5e3 -
9.7e13) and a GP on them, even standardized, cannot rank the decisions that matter.
``transform="rank"`` (the default) fits the GP to the normal scores of the ranks of ``y``
(a Gaussian copula, recomputed at every iteration), which keeps the order of decisions and
nothing of the penalties' scale. Measured, not guessed (``benchmarks/outcome_transform.py``,
GP on 25 uniform decisions, median over 20 held-out splits; Spearman correlation of the
predicted and true order, and how much worse than the best held-out decision the model's
pick is):

=========  =========  ========  ==========
scenario   transform  Spearman  pick ratio
=========  =========  ========  ==========
gamma      none       0.24      17.8
gamma      log        0.58      13.3
gamma      rank       0.73      3.5
epsilon    none       -0.23     2.2
epsilon    log        -0.16     2.3
epsilon    rank       -0.05     2.3
=========  =========  ========  ==========

On epsilon (d = 11) no transform lets 25 uniform decisions rank the rest; BoTorch's own
default GP (with its dimension-scaled lengthscale prior) does no better there (0.08).
``"log"`` (BoTorch's ``Bilog``: ``sign(y) log(|y| + 1)``) and ``"none"`` remain available, e.g. for smooth
objectives whose scale matters (the storm-ensemble experiment). Everything here maximizes
``-transform(y)``.

Composite (grey-box) BO, the default wherever it applies: for an objective that is a known
sum of terms (an ``SWMMEnv``: ``term_names``; the evaluation path records each simulation's
terms), one GP per term on ``Bilog`` of the term and the acquisition of their sum through an
MC objective (:mod:`stormbo.models.composite`; Astudillo & Frazier 2019). ``transform`` then
plays no part: the sum is improved on ``-Bilog(y)``. An objective without terms (a plain
function, a storm ensemble) gets one GP of ``-transform(y)``, as does ``composite=False``.

The loop (initial design, batches, replay on resume, recommendation) and its determinism are
:mod:`stormbo.optim.bo_base`'s, shared with risk-aware BO.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from botorch.models.transforms.outcome import Bilog
from torch.quasirandom import SobolEngine

from stormbo.acquisition import (
    ACQUISITIONS,
    default_acquisition,
    make_acquisition,
    optimize_acquisition,
    thompson_sampling,
)
from stormbo.acquisition.composite import COMPOSITE_ACQUISITIONS, composite_acquisition
from stormbo.acquisition.trust_region import trust_region
from stormbo.models import MODELS, gp_options
from stormbo.models.composite import fit_terms
from stormbo.models.utils import jitter_context, torch_threads
from stormbo.optim.base import BlackBox, from_unit
from stormbo.optim.bo_base import BOBase
from stormbo.optim.evaluations import Evaluations, reported_terms
from stormbo.validation import choice, integer


def _rank(y: np.ndarray) -> np.ndarray:
    """Normal scores of the ranks (a Gaussian copula): ties share their mean rank."""
    from scipy.stats import norm, rankdata

    return norm.ppf((rankdata(y) - 0.5) / len(y))


def _bilog(y: np.ndarray) -> np.ndarray:
    """BoTorch's ``Bilog`` outcome transform, ``sign(y) log(|y| + 1)``."""
    Y = torch.as_tensor(np.asarray(y, dtype=np.float64)).reshape(-1, 1)
    return Bilog()(Y)[0].reshape(-1).numpy()


#: Outcome transforms by name: ``n`` array of performances -> ``n`` array the GP is fitted to
#: (negated: the GP maximizes).
TRANSFORMS = {
    "none": lambda y: y,
    "log": _bilog,
    "rank": _rank,
}


def default_n_init(budget: int) -> int:
    """The initial design's default size: 5, or ``budget - 1`` for a budget under 6 (so at
    least one decision is acquired), or the whole budget when it is 1 or 2."""
    return min(5, budget - 1) if budget > 2 else budget


class BayesianOptimization(BOBase):
    r"""Algorithm 1: Sobol design, then fit / acquire / evaluate until the budget.

    Example:
        >>> from stormbo.scenarios import Gamma
        >>> result = BayesianOptimization(Gamma(), budget=30, seed=0).run()
        >>> result.best_y, result.recommended_x

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``); lower is better.
        budget: Number of evaluations, the initial design included.
        seed: Seed of the whole run.
        n_init: Size of the initial Sobol design, in ``[2, budget]`` (default None:
            :func:`default_n_init`, 5 for any budget from 6 on).
        model: ``"gp"`` (homoscedastic) or ``"mlhgp"`` (most likely heteroscedastic).
        acquisition: A name from :data:`stormbo.acquisition.ACQUISITIONS` (default:
            ``logei`` for ``q = 1``, ``qlogei`` for batches), or ``"ts"``: Thompson
            sampling (:func:`stormbo.acquisition.thompson_sampling`), for noisy objectives.
        q: Decisions proposed (and simulated in parallel) per iteration.
        transform: Outcome transform: ``"rank"`` (default), ``"log"`` or ``"none"``.
        num_restarts: L-BFGS-B restarts of the acquisition optimization.
        raw_samples: Raw samples seeding the restarts.
        mc_samples: Quasi-MC samples of the MC acquisitions (default None: 128 for composite
            BO, 256 for the scalar GP's MC forms). 128 for composite was chosen by the A/B of
            ``docs/decisions.md`` against 256: level on gamma (30 seeds: 17 wins, 13 losses,
            p = 0.72) and epsilon (10 seeds: 5 / 5), better on the cheap suite (26 / 14,
            p = 0.036) and 10% faster an iteration at d = 11.
        model_options: Extra keyword arguments of the model (e.g. ``{"ard": False}``). For
            ``model="gp"`` the defaults are ``stormbo.models.GP_DEFAULTS["bo"]``, MAP with
            BoTorch's dimension-scaled priors (why, and how it differs from the model's and
            risk-aware BO's defaults: :mod:`stormbo.models`); ``{"priors": None}`` is the
            prior-free maximum likelihood.
        composite: Grey-box BO (:mod:`stormbo.models.composite`): model each term of the
            objective (``objective.term_names``; an ``SWMMEnv`` reports them with every
            simulation) with its own GP and acquire on their known sum (qLogEI of
            ``-Bilog(sum)``; ``acquisition`` ``logei``, ``qlogei`` or ``qlognei``,
            ``model="gp"``). None (default): composite wherever it applies, i.e. the
            evaluations report terms, ``model="gp"``, one of those acquisitions and a
            deterministic objective (``deduplicate``); else one GP of the transformed
            performance. Chosen by the A/B of ``docs/decisions.md`` against the scalar MAP GP
            (gamma, 30 seeds: median best 136.7 against 354, 29 of 30 seeds within 2x of the
            best known value, 25 wins of 30, p = 2.1e-5; epsilon, 10 seeds: median 677
            against 4094, 7 wins; the suite 19 / 8). False: always the scalar GP; True: composite or an error
            (an objective without terms, another model or acquisition).
        composite_fit_steps: L-BFGS-B steps of composite BO's joint fit of the terms' GPs
            (default 150; None: to convergence). Chosen by the A/B of ``docs/decisions.md``: it
            keeps every term's MLL within 0.005 and, on one thread, takes 1.58 s an
            iteration on epsilon (d = 11) against 2.63 s; its runs are level with the
            uncapped fit's (gamma, 30 seeds: 28 ties, 2 losses, p = 0.18; epsilon, 10 seeds:
            3 wins, 5 losses, 2 ties, p = 0.46, medians 677 and 678).
        trust_region: Optimize the acquisition over TuRBO-1's trust region around the
            best evaluation instead of the whole box (default False; the rule is in
            ``stormbo.acquisition.trust_region``).
        acquisition_maxiter: L-BFGS-B iterations of the acquisition's restarts at most
            (default None: BoTorch's 200).
        deduplicate: The objective is deterministic (default): replace a candidate that
            repeats an evaluated decision by a fresh Sobol point, and recommend the best
            evaluated decision. False for a noisy objective (a storm ensemble), where a
            repeat is a new draw and the recommendation is the evaluated decision of lowest
            model mean.
        **kwargs: ``out``, ``resume``, ``progress``, ``initial_X`` as for
            :class:`Optimizer`. The ``k`` decisions of ``initial_X`` open the initial
            design, which ``n_init - k`` Sobol points complete (none if ``k >= n_init``).
    """

    name = "bo"
    accepts_initial_X = True

    def __init__(
        self,
        objective: BlackBox,
        budget: int = 30,
        seed: int = 0,
        n_init: int | None = None,
        model: str = "gp",
        acquisition: str | None = None,
        q: int = 1,
        transform: str = "rank",
        num_restarts: int = 10,
        raw_samples: int = 512,
        mc_samples: int | None = None,
        model_options: dict | None = None,
        deduplicate: bool = True,
        composite: bool | None = None,
        composite_fit_steps: int | None = 150,
        trust_region: bool = False,
        acquisition_maxiter: int | None = None,
        **kwargs: Any,
    ):
        super().__init__(objective, budget, seed, n_init=n_init, q=q, num_restarts=num_restarts,
                         raw_samples=raw_samples, **kwargs)
        self.model = choice(model, "model", MODELS)
        self.transform = choice(transform, "transform", TRANSFORMS)
        q = self.q
        acquisition = (acquisition or default_acquisition(q)).lower()
        choice(acquisition, "acquisition", (*ACQUISITIONS, "ts"))
        if q > 1 and acquisition != "ts" and ACQUISITIONS[acquisition][1] == "analytic":
            raise ValueError(f"{acquisition} is analytic (q = 1 only); use q{acquisition} for q = {q}")
        self.acquisition = acquisition
        self.model_options = gp_options("bo", model_options) if model == "gp" else dict(model_options or {})
        self.deduplicate = bool(deduplicate)
        if composite is None:  # wherever it applies
            composite = (bool(reported_terms(objective)) and model == "gp" and acquisition in COMPOSITE_ACQUISITIONS
                         and self.deduplicate)
        self.composite = bool(composite)
        self.composite_fit_steps = integer(composite_fit_steps, "composite_fit_steps", none=True)
        self.trust_region = bool(trust_region)
        self.acquisition_maxiter = integer(acquisition_maxiter, "acquisition_maxiter", none=True)
        mc_samples = integer(mc_samples, "mc_samples", none=True)
        self.mc_samples = (128 if self.composite else 256) if mc_samples is None else mc_samples
        if self.composite:
            names = tuple(getattr(objective, "term_names", None) or ())
            if not names or not callable(getattr(objective, "terms", None)):
                name = getattr(objective, "name", objective)
                raise ValueError(f"composite BO models the terms of the objective, but {name!r} has none "
                                 "(no term_names / terms(X), as an SWMMEnv has)")
            if model != "gp":
                raise ValueError(f"composite BO fits one GP per term (model='gp'), got model={model!r}")
            if acquisition not in COMPOSITE_ACQUISITIONS:
                raise ValueError(f"composite BO takes the acquisitions {', '.join(COMPOSITE_ACQUISITIONS)}, "
                                 f"got {acquisition!r}")

    def config(self) -> dict:
        return {**super().config(), "n_init": self.n_init, "model": self.model, "acquisition": self.acquisition,
                "q": self.q, "transform": self.transform, "num_restarts": self.num_restarts,
                "raw_samples": self.raw_samples, "mc_samples": self.mc_samples, "model_options": self.model_options,
                "deduplicate": self.deduplicate, **({"composite": True} if self.composite else {}),
                **({"composite_fit_steps": self.composite_fit_steps} if self.composite and self.composite_fit_steps
                   else {}), **({"trust_region": True} if self.trust_region else {}),
                **({"acquisition_maxiter": self.acquisition_maxiter} if self.acquisition_maxiter else {})}

    def default_n_init(self) -> int:
        """:func:`default_n_init` of the budget."""
        return default_n_init(self.budget)

    def fit(self, X: np.ndarray, y: np.ndarray, seed: int) -> tuple[Any, torch.Tensor, torch.Tensor]:
        r"""The surrogate of ``-transform(y)`` on ``X`` (``n x d``, ``n``), fitted."""
        train_X = torch.as_tensor(X, dtype=torch.double)
        train_Y = torch.as_tensor(-TRANSFORMS[self.transform](y), dtype=torch.double).unsqueeze(-1)
        bounds = torch.as_tensor(self.bounds, dtype=torch.double)
        model = MODELS[self.model](train_X, train_Y, bounds=bounds, seed=seed, **self.model_options).fit()
        return model, train_X, train_Y

    def propose(self, X: np.ndarray, y: np.ndarray, q: int, iteration: int, *,
                terms: np.ndarray | None = None) -> np.ndarray:
        r"""The next ``q x d`` decisions given the evaluations so far.

        Args:
            X: ``n x d`` evaluated decisions.
            y: ``n`` their performances.
            q: Decisions to propose.
            iteration: The iteration (0-based), which seeds the step.
            terms: ``n x n_terms`` their term values (composite BO only).

        Returns:
            ``q x d`` decisions inside the bounds.
        """
        X, y = np.array(X, dtype=np.float64), np.array(y, dtype=np.float64)  # copies: pandas' may be read-only
        terms = None if terms is None else np.array(terms, dtype=np.float64)
        seed = self._seed(iteration)
        bounds = torch.as_tensor(self._region(X, y), dtype=torch.double)
        if self.composite:
            if terms is None:
                raise ValueError("composite BO proposes from the terms of the evaluations: pass terms (n x n_terms)")
            candidates = self._propose_composite(X, y, terms, q, seed, bounds)
            return self._no_repeats(candidates, X, seed) if self.deduplicate else candidates
        model, train_X, train_Y = self.fit(X, y, seed)
        if self.acquisition == "ts":
            candidates = thompson_sampling(model, bounds, q=q, seed=seed)
        else:
            acq = make_acquisition(self.acquisition, model, train_X, train_Y, q=q, mc_samples=self.mc_samples,
                                   seed=seed)
            candidates, _ = optimize_acquisition(acq, bounds, q=q, num_restarts=self.num_restarts,
                                                 raw_samples=self.raw_samples, seed=seed,
                                                 maxiter=self.acquisition_maxiter)
        candidates = candidates.numpy()
        return self._no_repeats(candidates, X, seed) if self.deduplicate else candidates

    def _propose_composite(self, X: np.ndarray, y: np.ndarray, terms: np.ndarray, q: int, seed: int,
                           bounds: torch.Tensor) -> np.ndarray:
        """``q x d`` candidates of composite BO (a fresh Sobol batch if no term of the sum
        varies yet), on one torch thread (:func:`stormbo.models.utils.torch_threads`: 3-4x
        faster here)."""
        with torch_threads(1):
            fitted = fit_terms(X, terms, self.bounds, seed, self.composite_fit_steps)
            if fitted.model is None or not len(fitted.kept):
                unit = SobolEngine(self.dim, scramble=True, seed=seed).draw(q, dtype=torch.double).numpy()
                return from_unit(unit, self.bounds)
            acq = composite_acquisition(fitted, self.acquisition, X, y, mc_samples=self.mc_samples, seed=seed)
            with jitter_context(fitted.jitter):
                candidates, _ = optimize_acquisition(acq, bounds, q=q, num_restarts=self.num_restarts,
                                                     raw_samples=self.raw_samples, seed=seed,
                                                     maxiter=self.acquisition_maxiter)
        return candidates.numpy()

    def _region(self, X: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``2 x d``: where the acquisition is optimized, the bounds or, with
        ``trust_region``, the trust region around the best evaluation
        (:mod:`stormbo.acquisition.trust_region`)."""
        if not self.trust_region:
            return self.bounds
        lower, upper = self.bounds
        tr_lower, tr_upper = trust_region((X - lower) / (upper - lower), y, min(self.n_init, len(y)))
        return np.stack([lower + (upper - lower) * tr_lower, lower + (upper - lower) * tr_upper])

    def _no_repeats(self, candidates: np.ndarray, X: np.ndarray, seed: int) -> np.ndarray:
        r"""Replace candidates that repeat an evaluated decision (or each other) by fresh
        Sobol points: the simulator is deterministic, so a repeat would waste a simulation.
        This happens when the acquisition saturates at the bounds or on a plateau."""
        lower, upper = self.bounds
        scale = upper - lower
        fresh = SobolEngine(self.dim, scramble=True, seed=seed).draw(len(candidates), dtype=torch.double).numpy()
        out, seen = candidates.copy(), [(x - lower) / scale for x in X]
        for i in range(len(out)):
            unit = (out[i] - lower) / scale
            if any(np.max(np.abs(unit - s)) < 1e-6 for s in seen):
                out[i] = from_unit(fresh[i], self.bounds)
                unit = fresh[i]
            seen.append(unit)
        return out

    def recommend(self, X: np.ndarray, y: np.ndarray) -> tuple[int, str]:
        r"""The evaluation to recommend among ``X`` (``n x d``) and ``y`` (``n``).

        Deterministic objective (``deduplicate=True``): the best evaluated decision, never
        worse than any other. Noisy objective: ``argmin F_N(x)`` over the evaluated
        decisions, the one of lowest model mean, which discounts a lucky draw. The argmin
        is taken where the model has seen data: over the whole domain the mean extrapolates
        into unexplored corners (on gamma, seed 0, 30 evaluations, its global minimizer
        simulated at 9460 against 2565 for the best evaluated decision).

        Returns:
            The 0-based index of the recommended evaluation and the rule that chose it
            (``"best evaluated"`` or ``"lowest model mean among evaluated"``).
        """
        if self.deduplicate:
            return int(np.argmin(y)), "best evaluated"
        model, train_X, _ = self.fit(X, y, self._seed(10**6))
        with torch.no_grad():
            mean = model.posterior(train_X).mean.squeeze(-1)
        return int(torch.argmax(mean)), "lowest model mean among evaluated"

    def next_decisions(self, evaluations: Evaluations, q: int, iteration: int) -> np.ndarray:
        terms = evaluations.terms if self.composite else None
        return self.propose(evaluations.X, evaluations.y, q, iteration, terms=terms)

    def recommendation(self, evaluations: Evaluations) -> dict:
        k, rule = self.recommend(evaluations.X, evaluations.y)
        return {"recommended_x": evaluations.X[k].copy(),
                "recommendation": {"rule": rule, "evaluation": k + 1, "y": float(evaluations.y[k])}}

    def _optimize(self, evaluations: Evaluations) -> dict:
        if self.composite and not evaluations.term_names:
            raise ValueError(f"composite BO needs the terms of each evaluation, which {self.objective!r} does not "
                             "report (an SWMMEnv reports them through values(..., result_callback=...))")
        return super()._optimize(evaluations)
