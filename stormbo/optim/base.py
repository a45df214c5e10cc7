r"""One interface for all optimizers and one evaluation path for all evaluations.

Every optimizer (:class:`~stormbo.optim.bo.BayesianOptimization`,
:class:`~stormbo.optim.ga.GeneticAlgorithm`, :class:`~stormbo.optim.random_search.RandomSearch`)
proposes decisions and hands them to :class:`Evaluations`, which

- evaluates them through the objective's parallel path (a batch at a time),
- persists every evaluation as soon as it completes (``DIR/evaluations.csv``, one line per
  evaluation, flushed and synced), and keeps exactly ``budget`` evaluations,
- on ``resume``, replays the run: an optimizer is deterministic given its seed and what it
  has seen, so it proposes the same decisions again, and those already on disk are answered
  from disk instead of simulated. A run killed at any point and resumed ends with the same
  history as an uninterrupted run of the same seed.

The objective is any callable taking an ``n x d`` double tensor and returning ``n x 1``,
with a ``bounds`` attribute (``2 x d``): every :class:`~stormbo.envs.SWMMEnv` qualifies (its
evaluations are then persisted one by one as workers finish them), and so does a plain
function with ``f.bounds = ...``.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from stormbo.envs.simulation import SimulationError
from stormbo.envs.swmm import SWMMEnv


class ResumeError(RuntimeError):
    """The output directory holds a run that does not match the one asked for."""


@dataclass
class OptimizationResult:
    r"""What :meth:`Optimizer.run` returns.

    Attributes:
        best_x: ``d`` array, the best evaluated decision.
        best_y: Its performance (the lowest evaluated).
        recommended_x: ``d`` array, the decision the optimizer recommends: for BO the
            minimizer of the model's mean (the paper's ``argmin F_N(x)``), else ``best_x``.
        history: One row per evaluation: ``evaluation`` (1..budget), ``y``,
            ``best_so_far``, ``x_0 .. x_{d-1}``, ``seconds`` (wall time of that
            evaluation; the only column that differs between runs of the same seed).
        optimizer: The optimizer's name (``bo``, ``ga``, ``ga-paper``, ``random``).
        seed: The seed.
        info: Optimizer-specific plain data (e.g. BO's model and acquisition).
    """

    best_x: np.ndarray
    best_y: float
    recommended_x: np.ndarray
    history: pd.DataFrame
    optimizer: str
    seed: int
    info: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Plain data (for ``result.json``)."""
        return {
            "optimizer": self.optimizer,
            "seed": self.seed,
            "budget": len(self.history),
            "best_y": self.best_y,
            "best_x": self.best_x.tolist(),
            "recommended_x": self.recommended_x.tolist(),
            "info": self.info,
        }


class Optimizer:
    r"""Base of all optimizers: ``Optimizer(objective, budget, seed, ...).run()``.

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``); lower is better.
        budget: Number of evaluations, all counted (initial designs included).
        seed: Seed of everything random in the run.
        out: Directory where the run is persisted as it goes (None: in memory only).
        resume: Continue the run found in ``out`` instead of refusing to overwrite it.
        progress: Show a progress bar (default None: only on a terminal).
    """

    name = "optimizer"

    def __init__(self, objective, budget: int = 30, seed: int = 0, out=None, resume: bool = False, progress=None):
        if not callable(objective):
            raise TypeError(f"objective must be callable (n x d -> n x 1), got {type(objective).__name__}")
        if not isinstance(budget, (int, np.integer)) or isinstance(budget, bool) or budget < 1:
            raise ValueError(f"budget must be a positive integer, got {budget!r}")
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        self.objective = objective
        self.bounds = _bounds_of(objective)
        self.budget, self.seed = int(budget), int(seed)
        self.out = None if out is None else Path(out)
        self.resume, self.progress = bool(resume), progress

    @property
    def dim(self) -> int:
        return self.bounds.shape[1]

    def config(self) -> dict:
        """Plain data identifying the run; a resumed run must match it."""
        return {"optimizer": self.name, "seed": self.seed, "budget": self.budget,
                "dim": self.dim, "objective": getattr(self.objective, "name", repr(self.objective))}

    def run(self) -> OptimizationResult:
        """Run to exactly ``budget`` evaluations and return the result."""
        evaluations = Evaluations(self.objective, self.bounds, self.budget, self.out, self.resume,
                                  self.config(), self.progress, self.name)
        self.last_evaluations = evaluations
        with evaluations:
            info = self._optimize(evaluations) or {}
            if evaluations.n != self.budget:  # pragma: no cover - a bug in an optimizer
                raise RuntimeError(f"{self.name} stopped after {evaluations.n} of {self.budget} evaluations")
            recommended = info.pop("recommended_x", None)
        result = evaluations.result(self.seed, recommended, info)
        if self.out is not None:
            (self.out / "result.json").write_text(json.dumps(result.to_dict(), indent=2))
        return result

    def _optimize(self, evaluations: Evaluations) -> dict | None:  # pragma: no cover
        raise NotImplementedError


class Evaluations:
    r"""The evaluation path: budget, persistence, replay on resume, progress.

    Attributes:
        X: ``n x d`` array of the decisions evaluated so far (in evaluation order).
        y: ``n`` array of their performance.
        n_simulated: How many of them were computed by the objective in this process
            (the others were answered from disk by a resumed run).
    """

    FILE = "evaluations.csv"

    def __init__(self, objective, bounds, budget, out=None, resume=False, config=None, progress=None, name=""):
        self.objective, self.bounds, self.budget = objective, bounds, budget
        d = bounds.shape[1]
        self.X, self.y, self.seconds = np.empty((0, d)), np.empty(0), []
        self.out, self.stored, self.name = out, {}, name
        self.n_simulated = 0
        self._file = None
        if out is not None:
            self._open(Path(out), resume, config or {})
        from tqdm import tqdm

        self._bar = tqdm(total=budget, desc=name, unit="eval", disable=None if progress is None else not progress,
                         leave=False, dynamic_ncols=True)

    @property
    def n(self) -> int:
        return len(self.y)

    @property
    def remaining(self) -> int:
        return self.budget - self.n

    def evaluate(self, X) -> np.ndarray:
        r"""Evaluate a batch of decisions (answering from disk what a resumed run has).

        Args:
            X: ``q x d`` array inside the bounds, ``q <= remaining``.

        Returns:
            ``q`` array of performance.
        """
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if len(X) > self.remaining:
            raise ValueError(f"{len(X)} decisions asked for but only {self.remaining} evaluations remain")
        X = np.clip(X, self.bounds[0], self.bounds[1])  # optimizers may overshoot by rounding
        first = self.n
        y, seconds = np.full(len(X), np.nan), np.zeros(len(X))
        todo = []
        for i, x in enumerate(X):
            stored = self.stored.get(first + i)
            if stored is None:
                todo.append(i)
                continue
            if not np.array_equal(stored[0], x):
                raise ResumeError(
                    f"evaluation {first + i + 1} on disk was x={stored[0].tolist()} but the resumed run "
                    f"proposes x={x.tolist()}: the run's settings or software changed"
                )
            y[i], seconds[i] = stored[1], stored[2]
            self._bar.update(1)

        def done(j, value, secs):
            self.n_simulated += 1
            i = todo[j]
            y[i], seconds[i] = value, secs
            self._persist(first + i, X[i], value, secs)

        if todo:
            try:
                self._call(X[todo], done)
            except SimulationError as exc:
                saved = self.n + int(np.isfinite(y).sum())
                where = f"; {saved} evaluations are saved in {self.out}, rerun with resume" if self.out else ""
                raise SimulationError(
                    f"evaluation {first + todo[getattr(exc, 'row', 0)] + 1} failed "
                    f"(x={X[todo[getattr(exc, 'row', 0)]].tolist()}): {exc}{where}",
                    code=exc.code, messages=exc.messages, settings=exc.settings,
                ) from exc
        self.X = np.vstack([self.X, X])
        self.y = np.concatenate([self.y, y])
        self.seconds.extend(seconds.tolist())
        self._bar.set_postfix(best=f"{self.y.min():.6g}")
        return y

    def _call(self, X, done):
        if isinstance(self.objective, SWMMEnv):
            self.objective.values(X, callback=done)
            return
        import torch

        t0 = time.perf_counter()
        values = self.objective(torch.as_tensor(X, dtype=torch.double))
        values = np.asarray(values.detach().cpu() if hasattr(values, "detach") else values, dtype=np.float64)
        if values.shape not in ((len(X), 1), (len(X),)):
            raise ValueError(f"the objective returned shape {values.shape} for {len(X)} decisions; expected n x 1")
        values = values.reshape(-1)
        secs = (time.perf_counter() - t0) / len(X)
        for j, value in enumerate(values):
            if not math.isfinite(value):
                raise ValueError(f"the objective returned {value} for x={X[j].tolist()}")
            done(j, float(value), secs)

    def history(self) -> pd.DataFrame:
        """The history DataFrame (see :class:`OptimizationResult`)."""
        frame = pd.DataFrame({"evaluation": np.arange(1, self.n + 1), "y": self.y,
                              "best_so_far": np.minimum.accumulate(self.y) if self.n else self.y})
        for j in range(self.X.shape[1]):
            frame[f"x_{j}"] = self.X[:, j]
        frame["seconds"] = self.seconds
        return frame

    def result(self, seed, recommended=None, info=None) -> OptimizationResult:
        r"""The run's :class:`OptimizationResult`: the best evaluated decision (``d``), its
        performance, ``recommended`` (default: that best decision) and the history.

        Args:
            seed: The run's seed (recorded in the result).
            recommended: The optimizer's recommendation (``d``), e.g. BO's argmin of the
                model mean.
            info: Extra facts of the run (``iterations``, timings...).
        """
        best = int(np.argmin(self.y))
        recommended = self.X[best].copy() if recommended is None else np.asarray(recommended, dtype=np.float64)
        return OptimizationResult(self.X[best].copy(), float(self.y[best]), recommended, self.history(),
                                  self.name, seed, info or {})

    # --- persistence ------------------------------------------------------------------------

    def _open(self, out: Path, resume: bool, config: dict):
        out.mkdir(parents=True, exist_ok=True)
        log, run = out / self.FILE, out / "run.json"
        if log.exists() or run.exists():
            if not resume:
                raise ResumeError(f"{out} already holds a run: resume it, or choose another directory")
            saved = json.loads(run.read_text()) if run.exists() else {}
            if saved and saved != config:
                diff = {k: (saved.get(k), config.get(k)) for k in set(saved) | set(config) if saved.get(k) != config.get(k)}
                raise ResumeError(f"{out} holds a different run; differences (saved, asked): {diff}")
            self.stored = _read_log(log, self.bounds.shape[1]) if log.exists() else {}
        run.write_text(json.dumps(config, indent=2))
        new = not log.exists() or log.stat().st_size == 0
        if not new:
            _truncate_partial_line(log)
        self._file = open(log, "a", newline="")
        self._writer = csv.writer(self._file)
        if new:
            self._writer.writerow(["evaluation", "y", "seconds"] + [f"x_{j}" for j in range(self.bounds.shape[1])])
            self._sync()

    def _persist(self, index, x, value, seconds):
        self._bar.update(1)
        if self._file is None:
            return
        self._writer.writerow([index + 1, repr(float(value)), repr(float(seconds))] + [repr(float(v)) for v in x])
        self._sync()

    def _sync(self):
        self._file.flush()
        os.fsync(self._file.fileno())

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._bar.close()
        if self._file is not None:
            self._file.close()
            if self.n:
                self.history().to_csv(self.out / "history.csv", index=False)


def _read_log(path: Path, d: int) -> dict:
    """``{evaluation index (0-based): (x, y, seconds)}`` from an evaluations log."""
    stored = {}
    with open(path, newline="") as f:
        reader = csv.reader(f)
        next(reader, None)
        for row in reader:
            if len(row) != 3 + d:
                continue  # a line cut by a kill
            try:
                index, value, secs = int(row[0]) - 1, float(row[1]), float(row[2])
                x = np.array([float(v) for v in row[3:]])
            except ValueError:
                continue
            stored[index] = (x, value, secs)
    return stored


def _truncate_partial_line(path: Path):
    """Drop a last line left unfinished by a kill, so appends start on a fresh line."""
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        path.write_bytes(data[: data.rfind(b"\n") + 1])


def _bounds_of(objective) -> np.ndarray:
    bounds = getattr(objective, "bounds", None)
    if bounds is None:
        raise ValueError("the objective needs a `bounds` attribute (2 x d: lower and upper bounds)")
    bounds = np.asarray(bounds.detach().cpu() if hasattr(bounds, "detach") else bounds, dtype=np.float64)
    if bounds.ndim != 2 or bounds.shape[0] != 2 or bounds.shape[1] < 1:
        raise ValueError(f"bounds must be 2 x d, got shape {bounds.shape}")
    if not np.all(np.isfinite(bounds)) or np.any(bounds[0] >= bounds[1]):
        raise ValueError(f"bounds must be finite with lower < upper, got {bounds.tolist()}")
    return bounds
