r"""The evaluation path of risk-aware BO: (decision, storm) pairs.

In :class:`~stormbo.optim.risk_bo.RiskAwareBO` one unit of budget is one simulation of a
(decision, storm) pair, a row ``(x_0 .. x_{d-1}, storm)``
(:class:`StormPairs`); its history names the last column ``storm`` (:class:`PairEvaluations`), and
its result carries the predicted risk (:class:`RiskResult`). ``evaluations.csv`` records the storm
as the last ``x_`` column, so a resumed run replays the storms exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from stormbo.optim.evaluations import Evaluations, OptimizationResult

__all__ = ["PairEvaluations", "RiskResult", "StormPairs"]


class StormPairs:
    r"""The objective the evaluation path sees: a row is ``(x_0 .. x_{d-1}, storm)``, evaluated
    by ``env.storm_values`` (a decision under one storm of the env's ensemble).

    Args:
        env: An env with a storm ensemble (``env.storms``, ``env.storm_values``, ``env.bounds``).

    Attributes:
        d: Number of decision variables.
        bounds: ``2 x (d + 1)`` bounds: the decisions', then ``[0, n_storms - 1]``.
    """

    def __init__(self, env: Any):
        self.env, self.d = env, int(env.bounds.shape[1])
        bounds = env.bounds
        bounds = np.asarray(bounds.detach().cpu() if hasattr(bounds, "detach") else bounds, dtype=np.float64)
        self.bounds = np.column_stack([bounds, [0.0, float(env.storms.n_storms - 1)]])
        self.name = getattr(env, "name", type(env).__name__)
        names = getattr(env, "decision_names", None)
        #: The row's names: the env's decision, then ``storm``.
        self.decision_names = (*names, "storm") if names else None

    def values(self, X: np.ndarray, callback: Any = None) -> np.ndarray:
        r"""``n`` performances of the ``n x (d + 1)`` rows ``X`` (``callback`` as for
        :class:`~stormbo.optim.objective.BatchObjective`)."""
        X = np.asarray(X, dtype=np.float64)
        return self.env.storm_values(X[:, :self.d], X[:, self.d].astype(np.int64), callback=callback)

    def __call__(self, X: Any) -> np.ndarray:
        return self.values(np.asarray(X, dtype=np.float64))[:, None]


class PairEvaluations(Evaluations):
    r"""Evaluations whose last column is the storm: the history names it ``storm``."""

    def history(self) -> pd.DataFrame:
        frame = super().history()
        d = self.X.shape[1] - 1
        storm = frame.pop(self.decision_names[-1])  # ``storm``, or ``x_d`` for an env that names nothing
        frame.insert(3 + d, "storm", storm.astype(np.int64))
        return frame

    def result(self, seed: int, recommended: np.ndarray | None = None, info: dict | None = None) -> OptimizationResult:
        base = super().result(seed, recommended, info)
        d = self.X.shape[1] - 1
        return RiskResult(base.best_x[:d], base.best_y, base.recommended_x, base.history, base.optimizer, seed,
                          base.info, base.decision_names[:d])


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
