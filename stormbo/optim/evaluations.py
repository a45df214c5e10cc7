r"""The one evaluation path of every optimizer (:class:`Evaluations`), and its product
(:class:`OptimizationResult`).

An optimizer (:class:`~stormbo.optim.base.Optimizer`) proposes decisions and hands them to
:class:`Evaluations`, which

- refuses a decision outside the bounds (an error naming the optimizer: decisions are never
  clipped, since clipping would hide an optimizer's bug),
- evaluates them through the objective's parallel path (a batch at a time),
- persists every evaluation as soon as it completes (``DIR/evaluations.csv``, one line per
  evaluation, flushed and synced), and keeps exactly ``budget`` evaluations,
- on ``resume``, replays the run: an optimizer is deterministic given its seed and what it
  has seen, so it proposes the same decisions again, and those already on disk are answered
  from disk instead of simulated. A run killed at any point and resumed ends with the same
  history as an uninterrupted run of the same seed; a finished run resumed with a larger
  budget continues, its first evaluations unchanged. An optimizer whose proposal depends
  only on the evaluations so far and its iteration (BO, risk-aware BO) takes the batches
  on disk as they are (:meth:`Evaluations.replayed`) instead of fitting its model again for
  each, and proposes again only the last batch on disk, where a change of its settings or
  software shows: resuming a run of 300 simulations costs one iteration, not 60.

An objective that is a known sum of terms (:class:`~stormbo.optim.objective.TermObjective`:
``term_names``) also has each term of each evaluation recorded (``Evaluations.terms``,
``n x n_terms``, and one ``term NAME`` column each in ``evaluations.csv``, read back on
resume): an ``SWMMEnv`` hands them over with each simulation's result (no extra
simulation); a plain callable with ``term_names`` is asked ``objective.terms(X)`` after
``objective(X)``. A batch objective without ``values(..., result_callback=...)`` (e.g. a
storm ensemble) records none.
"""

from __future__ import annotations

import inspect
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import pandas as pd

from stormbo.engine.errors import SimulationError
from stormbo.optim.log import EvaluationLog, ResumeError, default_names
from stormbo.progress import Progress

if TYPE_CHECKING:
    from stormbo.optim.objective import BlackBox

__all__ = ["Evaluations", "OptimizationResult", "reported_terms"]


@dataclass
class OptimizationResult:
    r"""What :meth:`Optimizer.run` returns.

    Attributes:
        best_x: ``d`` array, the best evaluated decision.
        best_y: Its performance (the lowest evaluated).
        recommended_x: ``d`` array, the decision the optimizer recommends: ``best_x``, but
            for BO on a noisy objective (``deduplicate=False``) the evaluated decision of
            lowest model mean (see ``info["recommendation"]``).
        history: One row per evaluation: ``evaluation`` (1..budget), ``y``,
            ``best_so_far``, the decision (one column per name of the env's
            ``decision_names``, its link ids or its policy's parameter names; ``x_0 ..
            x_{d-1}`` for an objective that does not name them), ``seconds`` (wall time of that
            evaluation; the only column that differs between runs of the same seed) and,
            for an :class:`~stormbo.envs.SWMMEnv`, ``continuity_error`` (SWMM's
            flow-routing continuity error of the run, percent) and ``flagged`` (it exceeds the env's
            ``continuity_threshold``, default 10%: the run's numbers are doubtful) and
            ``flooding_outside`` (the volume flooded at nodes the objective does not charge,
            model's volume unit; NaN for an evaluation read back from disk by a resumed run).
        optimizer: The optimizer's name (``bo``, ``ga``, ``ga-paper``, ``random``, ``tpe``).
        seed: The seed.
        info: Optimizer-specific plain data (e.g. BO's iterations). ``info["recommendation"]``
            says how ``recommended_x`` was chosen: ``rule`` (``"best evaluated"`` or
            ``"lowest model mean among evaluated"``), ``evaluation`` (its 1-based index in
            the history: it was simulated within the budget, no further simulation is
            needed) and ``y`` (its evaluated performance).
    """

    best_x: np.ndarray
    best_y: float
    recommended_x: np.ndarray
    history: pd.DataFrame
    optimizer: str
    seed: int
    info: dict = field(default_factory=dict)
    decision_names: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """Plain data (for ``result.json``): also the best and recommended decisions by name
        (``{"O1": 0.3, ...}``) when the decision's columns are named."""
        out = {
            "optimizer": self.optimizer,
            "seed": self.seed,
            "budget": len(self.history),
            "best_y": self.best_y,
            "best_x": self.best_x.tolist(),
            "recommended_x": self.recommended_x.tolist(),
            "info": self.info,
        }
        names = self.decision_names[:len(self.best_x)]
        if len(names) == len(self.best_x):
            out["best"] = dict(zip(names, self.best_x.tolist()))
            out["recommended"] = dict(zip(names, self.recommended_x.tolist()))
        return out



def _reports_results(objective: Any) -> bool:
    """Whether ``objective.values`` hands each simulation's result (continuity errors, terms)
    to a ``result_callback``, as an ``SWMMEnv`` does."""
    values = getattr(objective, "values", None)
    return callable(values) and "result_callback" in inspect.signature(values).parameters


#: The history's other columns: a decision name among them is not used.
RESERVED = ("evaluation", "y", "best_so_far", "seconds", "continuity_error", "flagged", "flooding_outside")


def decision_names(objective: Any, d: int, term_names: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The names of the history's ``d`` decision columns: the objective's ``decision_names``
    (an env's link ids, a policy's parameter names), else (or if they are not ``d`` distinct
    names free of the other columns) ``x_0 .. x_{d-1}``."""
    names = tuple(str(n) for n in (getattr(objective, "decision_names", None) or ()))
    taken = set(RESERVED) | {f"term {n}" for n in term_names}
    if len(names) != d or len(set(names)) != d or taken & set(names):
        return default_names(d)
    return names


def reported_terms(objective: Any) -> tuple[str, ...]:
    """The names of the terms each evaluation of ``objective`` reports (``()``: none): an
    ``SWMMEnv``'s from each simulation's result, a plain callable's from its ``terms(X)``. A
    storm ensemble's evaluations report none (whose storm's terms would they be?)."""
    names = tuple(getattr(objective, "term_names", None) or ())
    plain = not callable(getattr(objective, "values", None)) and callable(getattr(objective, "terms", None))
    return names if _reports_results(objective) or plain else ()



class Evaluations:
    r"""The evaluation path: bounds, budget, persistence, replay on resume, progress.

    Attributes:
        X: ``n x d`` array of the decisions evaluated so far (in evaluation order).
        y: ``n`` array of their performance.
        terms: ``n x n_terms`` array of each term's value in each evaluation, for an
            objective made of terms (:class:`~stormbo.optim.objective.TermObjective`), else
            ``n x 0``.
        term_names: The ``n_terms`` names of the columns of ``terms`` (empty without terms).
        n_simulated: How many of them were computed by the objective in this process
            (the others were answered from disk by a resumed run).
        earlier_budgets: Budgets of the earlier runs that this one extends (ascending).
    """

    def __init__(self, objective: BlackBox, bounds: np.ndarray, budget: int, out: str | Path | None = None,
                 resume: bool = False, config: dict | None = None, progress: bool | None = None, name: str = ""):
        self.objective, self.bounds, self.budget = objective, bounds, budget
        d = bounds.shape[1]
        self.X, self.y, self.seconds = np.empty((0, d)), np.empty(0), []
        self.continuity_errors: list[float] = []  # SWMM's flow-routing error (%) per evaluation, NaN if unknown
        self.flooding_outside: list[float] = []  # flooding at nodes the objective does not charge, NaN if unknown
        self.reports_continuity = _reports_results(objective)
        self.term_names: tuple[str, ...] = reported_terms(objective)
        self.decision_names = decision_names(objective, d, self.term_names)
        self.terms = np.empty((0, len(self.term_names)))
        self.out, self.name = out, name
        self.n_simulated = 0
        self.log = None if out is None else EvaluationLog(out, d, budget, config or {}, resume, self.term_names,
                                                             self.decision_names)
        self.stored = {} if self.log is None else self.log.stored
        self.earlier_budgets: list[int] = [] if self.log is None else self.log.earlier_budgets
        self._best = math.inf
        self._bar = Progress(total=budget, desc=name, enabled=progress)

    @property
    def n(self) -> int:
        """Evaluations so far."""
        return len(self.y)

    @property
    def remaining(self) -> int:
        """Evaluations left in the budget."""
        return self.budget - self.n

    def batch(self, q: int) -> int:
        r"""Size of the next batch of an optimizer that proposes ``q`` at a time:
        ``min(q, remaining)``, and no batch crosses the budget of an earlier run that this
        one extends, so an extended run replays the batches that run made."""
        ends = [b for b in self.earlier_budgets if b > self.n] + [self.budget]
        return max(0, min(q, ends[0] - self.n))

    def replayed(self, q: int) -> np.ndarray | None:
        r"""The next ``q`` decisions (``q x d``) of a resumed run, if they are on disk and
        are not its last batch there (more evaluations follow them on disk), else None.

        For an optimizer whose proposal is a function of the evaluations so far and of its
        iteration only: it may take these instead of proposing them again. The last batch
        on disk is always proposed again (and :meth:`evaluate` checks it against the disk),
        so a resumed run whose settings or software changed is still refused.
        """
        rows = range(self.n, self.n + q)
        if q < 1 or not all(i in self.stored for i in rows) or self.n + q not in self.stored:
            return None
        return np.array([self.stored[i][0] for i in rows])

    def evaluate(self, X: np.ndarray) -> np.ndarray:
        r"""Evaluate a batch of decisions (answering from disk what a resumed run has).

        Args:
            X: ``q x d`` array inside the bounds, ``q <= remaining``.

        Returns:
            ``q`` array of performance.

        Raises:
            ValueError: ``X`` has the wrong shape, more rows than remain, or a value outside
                the bounds (or NaN): the optimizer is named, nothing is simulated.
        """
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if X.ndim != 2 or X.shape[1] != self.bounds.shape[1]:
            raise ValueError(f"{self.name} proposed decisions of shape {X.shape}; expected q x {self.bounds.shape[1]}")
        if len(X) > self.remaining:
            raise ValueError(f"{self.name} proposed {len(X)} decisions but only {self.remaining} evaluations remain")
        self._check_bounds(X)
        first = self.n
        y, seconds, errors = np.full(len(X), np.nan), np.zeros(len(X)), np.full(len(X), np.nan)
        outside = np.full(len(X), np.nan)
        terms = np.full((len(X), len(self.term_names)), np.nan)
        todo = []
        for i, x in enumerate(X):
            stored = self.stored.get(first + i)
            if stored is None:
                todo.append(i)
                continue
            if not np.array_equal(stored[0], x):
                changed = {} if self.log is None else self.log.changed_environment
                why = (f"the environment changed since the run was last opened (saved, now): {changed}" if changed
                       else "the run's settings, software or machine changed")
                raise ResumeError(f"evaluation {first + i + 1} on disk was x={stored[0].tolist()} but the resumed "
                                  f"run proposes x={x.tolist()}: {why}")
            y[i], seconds[i], errors[i], terms[i], outside[i] = stored[1], stored[2], stored[3], stored[4], stored[5]
            self._progress(y[i])

        def done(j: int, value: float, secs: float, error: float = math.nan, row: Any = None,
                 flooded: float = math.nan) -> None:
            if not math.isfinite(value):
                raise ValueError(f"the objective returned {value} for x={X[todo[j]].tolist()}")
            self.n_simulated += 1
            i = todo[j]
            y[i], seconds[i], errors[i], outside[i] = value, secs, error, flooded
            if row is not None:
                terms[i] = np.asarray(row, dtype=np.float64).reshape(-1)
            if self.log is not None:
                self.log.append(first + i, X[i], value, secs, error, terms[i], flooded)
            self._progress(value)

        if todo:
            try:
                self._call(X[todo], done)
            except SimulationError as exc:
                saved = self.n + int(np.isfinite(y).sum())
                where = f"; {saved} evaluations are saved in {self.out}, rerun with resume" if self.out else ""
                row = todo[getattr(exc, "row", 0)]
                exc.args = (f"evaluation {first + row + 1} failed (x={X[row].tolist()}): {exc}{where}",)
                raise  # its own class (a SimulationTimeout stays one), the message naming the evaluation
        self.X = np.vstack([self.X, X])
        self.y = np.concatenate([self.y, y])
        self.seconds.extend(seconds.tolist())
        self.continuity_errors.extend(errors.tolist())
        self.flooding_outside.extend(outside.tolist())
        self.terms = np.vstack([self.terms, terms])
        return y

    def _check_bounds(self, X: np.ndarray) -> None:
        lower, upper = self.bounds
        outside = ~((X >= lower) & (X <= upper))  # NaN is outside too
        if outside.any():
            i, j = (int(v) for v in np.argwhere(outside)[0])
            raise ValueError(
                f"{self.name or 'the optimizer'} proposed x_{j} = {float(X[i, j])!r} for evaluation "
                f"{self.n + i + 1}, outside the bounds [{float(lower[j])!r}, {float(upper[j])!r}] (decisions are never "
                f"clipped: this is a bug of the optimizer)"
            )

    def _call(self, X: np.ndarray, done: Callable[..., None]) -> None:
        if callable(getattr(self.objective, "values", None)):  # a BatchObjective reports row by row
            reported = set()

            def report(j: int, value: float, secs: float) -> None:
                reported.add(j)
                done(j, float(value), float(secs))

            def report_result(j: int, result: Any) -> None:  # an SWMMEnv's whole Result: continuity, terms
                reported.add(j)
                row = getattr(result, "terms", None) if self.term_names else None
                where = getattr(self.objective, "flooding_outside", None)
                flooded = sum(where(result).values()) if callable(where) else math.nan
                done(j, float(result.value), float(result.seconds), float(result.flow_routing_error), row, flooded)

            if self.reports_continuity:
                values = self.objective.values(X, result_callback=report_result)
            else:
                values = self.objective.values(X, callback=report)
            values = np.asarray(values, dtype=np.float64).reshape(-1)
            for j in range(len(X)):
                if j not in reported:
                    done(j, float(values[j]), 0.0)
            return
        import torch

        t0 = time.perf_counter()
        values = self.objective(torch.as_tensor(X, dtype=torch.double))
        values = np.asarray(values.detach().cpu() if hasattr(values, "detach") else values, dtype=np.float64)
        if values.shape not in ((len(X), 1), (len(X),)):
            raise ValueError(f"the objective returned shape {values.shape} for {len(X)} decisions; expected n x 1")
        secs = (time.perf_counter() - t0) / len(X)
        rows = [None] * len(X)
        if self.term_names:  # a plain callable that also computes its terms
            rows = np.asarray(self.objective.terms(X), dtype=np.float64)
            if rows.shape != (len(X), len(self.term_names)):
                raise ValueError(f"the objective's terms have shape {rows.shape} for {len(X)} decisions; "
                                 f"expected n x {len(self.term_names)}")
        for j, value in enumerate(values.reshape(-1)):
            done(j, float(value), secs, math.nan, rows[j])

    def _progress(self, value: float) -> None:
        self._best = min(self._best, float(value))
        self._bar.update(1, best=self._best)

    def history(self) -> pd.DataFrame:
        """The history DataFrame (see :class:`OptimizationResult`)."""
        frame = pd.DataFrame({"evaluation": np.arange(1, self.n + 1), "y": self.y,
                              "best_so_far": np.minimum.accumulate(self.y) if self.n else self.y})
        for j, name in enumerate(self.decision_names):
            frame[name] = self.X[:, j]
        frame["seconds"] = self.seconds
        if self.reports_continuity:
            frame["continuity_error"] = self.continuity_errors
            flagged = getattr(self.objective, "flagged", None) or (lambda e: abs(e) > 10.0)
            frame["flagged"] = [bool(flagged(e)) for e in self.continuity_errors]
            if callable(getattr(self.objective, "flooding_outside", None)):
                frame["flooding_outside"] = self.flooding_outside
        return frame

    def result(self, seed: int, recommended: np.ndarray | None = None, info: dict | None = None) -> OptimizationResult:
        r"""The run's :class:`OptimizationResult`: the best evaluated decision (``d``), its
        performance, ``recommended`` (default: that best decision) and the history.

        Args:
            seed: The run's seed (recorded in the result).
            recommended: The optimizer's recommendation (``d``), e.g. BO's evaluated
                decision of lowest model mean on a noisy objective.
            info: Extra facts of the run (``iterations``, timings...). Without
                ``recommended``, ``info["recommendation"]`` is set to the best evaluated.
        """
        best = int(np.argmin(self.y))
        info = dict(info or {})
        if recommended is None:
            recommended = self.X[best].copy()
            info.setdefault("recommendation", {"rule": "best evaluated", "evaluation": best + 1,
                                               "y": float(self.y[best])})
        return OptimizationResult(self.X[best].copy(), float(self.y[best]), np.asarray(recommended, dtype=np.float64),
                                  self.history(), self.name, seed, info, self.decision_names)

    def __enter__(self) -> Evaluations:
        return self

    def __exit__(self, *exc: Any) -> None:
        self._bar.close()
        if self.log is not None:
            self.log.close()
            if self.n:
                self.history().to_csv(self.out / "history.csv", index=False)
