"""Random search: uniform decisions inside the bounds, the baseline every optimizer must beat."""

from __future__ import annotations

from typing import Any

import numpy as np

from stormbo.optim.base import BlackBox, Optimizer, from_unit
from stormbo.optim.evaluations import Evaluations
from stormbo.validation import integer


class RandomSearch(Optimizer):
    r"""``budget`` decisions drawn uniformly inside the bounds (``numpy`` PCG64, seeded).

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``).
        budget: Number of evaluations.
        seed: Seed of the draws.
        batch_size: Decisions evaluated per batch (default: all at once, as parallel as
            the objective allows).
        **kwargs: ``out``, ``resume``, ``progress`` as for :class:`Optimizer`.
    """

    name = "random"

    def __init__(self, objective: BlackBox, budget: int = 30, seed: int = 0, batch_size: int | None = None,
                 **kwargs: Any):
        super().__init__(objective, budget, seed, **kwargs)
        self.batch_size = integer(batch_size, "batch_size", none=True) or self.budget

    accepts_initial_X = True  # the warm start first, then the stream's first rows

    def _optimize(self, evaluations: Evaluations) -> None:
        # row after row from one stream: the first k rows are those of a run of budget k
        X = from_unit(np.random.default_rng(self.seed).random((self.budget, self.dim)), self.bounds)
        X = X[: evaluations.remaining]  # after initial_X, if any
        for start in range(0, len(X), self.batch_size):
            evaluations.evaluate(X[start : start + self.batch_size])
