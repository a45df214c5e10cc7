r"""The loop both Bayesian optimizers share: :class:`BOBase`, the base of
:class:`~stormbo.optim.bo.BayesianOptimization` and :class:`~stormbo.optim.risk_bo.RiskAwareBO`.

1. Evaluate the initial design, ``n_init`` scrambled Sobol points (:meth:`BOBase.initial_design`;
   the ``k`` decisions of ``initial_X``, if any, open it and ``n_init - k`` points complete it).
2. Until the budget is spent: the next batch's size (:meth:`BOBase.next_batch`, ``q`` at most);
   its decisions read back from disk when a resumed run has them there
   (:meth:`~stormbo.optim.evaluations.Evaluations.replayed`), else proposed by
   :meth:`BOBase.propose`, ``propose(X, y, q, iteration, **inputs)`` in both optimizers (the
   inputs beyond the evaluations keyword-only: composite BO's ``terms``); then evaluated.
3. Recommend a decision (:meth:`BOBase.recommendation`).

Determinism: every random step (the Sobol design, model fits, MC samplers, raw samples of
``optimize_acqf``) is seeded from ``seed`` and the iteration number
(:meth:`~stormbo.optim.base.Optimizer._seed`), so the same seed gives the same history bit for
bit on the same machine, and a resumed run replays itself. A run extended to a larger budget
replays its batches as they were (the last one cut to the old budget), so with ``q = 1`` it
equals a run of the larger budget from the start; with ``q > 1`` its first evaluations equal the
shorter run's. It keeps the default ``n_init`` it started with
(:meth:`~stormbo.optim.base.Optimizer._adopt`).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch
from torch.quasirandom import SobolEngine

from stormbo.optim.base import BlackBox, Optimizer, from_unit
from stormbo.optim.evaluations import Evaluations
from stormbo.validation import integer


class BOBase(Optimizer):
    r"""Base of the Bayesian optimizers: initial design, then propose / evaluate until the budget.

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``); lower is better.
        budget: Number of evaluations, the initial design included.
        seed: Seed of the whole run.
        n_init: Size of the initial design, in ``[2, budget]`` (None: :meth:`default_n_init`).
        q: Decisions proposed (and evaluated in parallel) per iteration.
        num_restarts: L-BFGS-B restarts of the acquisition's optimization.
        raw_samples: Raw samples seeding the restarts.
        **kwargs: ``out``, ``resume``, ``progress``, ``initial_X`` as for :class:`Optimizer`.
    """

    def __init__(self, objective: BlackBox, budget: int, seed: int, *, n_init: int | None, q: int,
                 num_restarts: int, raw_samples: int, **kwargs: Any):
        super().__init__(objective, budget, seed, **kwargs)
        self.q = integer(q, "q")
        self.num_restarts, self.raw_samples = integer(num_restarts, "num_restarts"), integer(raw_samples, "raw_samples")
        self.n_init = self._n_init(n_init, 2, "n_init (the initial Sobol design)")

    def initial_design(self, n: int | None = None) -> np.ndarray:
        """``n x d`` scrambled Sobol points inside the bounds (default ``n_init``)."""
        n = self.n_init if n is None else n
        unit = SobolEngine(self.dim, scramble=True, seed=self.seed).draw(n, dtype=torch.double).numpy()
        return from_unit(unit, self.bounds)

    def propose(self, X: np.ndarray, y: np.ndarray, q: int, iteration: int, **inputs: Any) -> Any:
        r"""The next ``q`` decisions given the evaluations so far (``n x d``, ``n``) at iteration
        ``iteration`` (0-based; it seeds the step). Implemented by each optimizer."""
        raise NotImplementedError  # pragma: no cover

    def next_batch(self, evaluations: Evaluations) -> int:
        """The size of the next batch: ``q``, cut to the budget (or to that of the earlier run
        a resumed run extends: :meth:`~stormbo.optim.evaluations.Evaluations.batch`)."""
        return evaluations.batch(self.q)

    def next_decisions(self, evaluations: Evaluations, q: int, iteration: int) -> np.ndarray:
        """The ``q`` rows the evaluation path takes next: :meth:`propose` of the evaluations."""
        return self.propose(evaluations.X, evaluations.y, q, iteration)

    def recommendation(self, evaluations: Evaluations) -> dict:  # pragma: no cover
        """``{"recommended_x": ..., "recommendation": plain data}`` (and entries of the
        optimizer's own) from the run's evaluations."""
        raise NotImplementedError

    def _optimize(self, evaluations: Evaluations) -> dict:
        n = min(max(self.n_init - evaluations.n, 0), evaluations.remaining)  # after initial_X, if any
        if n:
            evaluations.evaluate(self.initial_design(n))
        iteration, seconds = 0, []
        while evaluations.remaining > 0:
            t0 = time.perf_counter()
            q = self.next_batch(evaluations)
            X_next = evaluations.replayed(q)  # a resumed run's batches on disk
            if X_next is None:
                X_next = self.next_decisions(evaluations, q, iteration)
                seconds.append(time.perf_counter() - t0)
            evaluations.evaluate(X_next)
            iteration += 1
        return {**self.recommendation(evaluations), "iterations": iteration,
                "seconds_per_iteration": float(np.mean(seconds)) if seconds else 0.0}
