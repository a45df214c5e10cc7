r"""One interface for all optimizers: ``Optimizer(objective, budget, seed, ...).run()``.

Every optimizer (:class:`~stormbo.optim.bo.BayesianOptimization`,
:class:`~stormbo.optim.ga.GeneticAlgorithm`, :class:`~stormbo.optim.random_search.RandomSearch`,
:class:`~stormbo.optim.peers.optuna.TPE`, the peers) subclasses :class:`Optimizer`: it
proposes decisions in ``_optimize`` and hands them to the one evaluation path,
:class:`~stormbo.optim.evaluations.Evaluations` (bounds, budget, persistence, replay on resume).
What the objective must offer is :mod:`stormbo.optim.objective`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from stormbo.optim.evaluations import Evaluations, OptimizationResult
from stormbo.optim.log import environment
from stormbo.optim.objective import BlackBox
from stormbo.validation import integer, is_integer


def _policy_of(objective: Any) -> dict:
    """A closed-loop env's policy and control step, as plain data (nothing for a static one,
    so static runs keep their run.json): two policies of one width are told apart."""
    from stormbo.engine.policy import Static

    policy = getattr(objective, "policy", None)
    if policy is None or isinstance(policy, Static):
        return {}
    return {"policy": repr(policy), "control_step": float(objective.control_step)}



class Optimizer:
    r"""Base of all optimizers: ``Optimizer(objective, budget, seed, ...).run()``.

    Args:
        objective: A :class:`BlackBox`: callable ``n x d -> n x 1`` with ``bounds``
            (``2 x d``); lower is better.
        budget: Number of evaluations, all counted (initial designs included).
        seed: Seed of everything random in the run.
        out: Directory where the run is persisted as it goes (None: in memory only).
        resume: Continue the run found in ``out`` (killed, or finished with a smaller
            budget) instead of refusing to overwrite it.
        progress: Report progress (a bar on a terminal, a plain line now and then in a
            log; see :class:`stormbo.progress.Progress`). None (default): report;
            False: silent.
        initial_X: Optional ``k x d`` decisions to evaluate first, in this order, counted
            in the budget (``1 <= k <= budget``): a warm start, e.g. the settings the
            ``.inp`` already holds or a decision known to be good. Only optimizers whose
            ``accepts_initial_X`` is True take it (they learn from these evaluations).
    """

    name = "optimizer"
    #: Whether the optimizer takes ``initial_X`` (and learns from it).
    accepts_initial_X = False
    #: The evaluation path's class (a subclass may name its columns, e.g. the storm).
    evaluations_class: type[Evaluations] = Evaluations
    #: Entries of ``_optimize``'s info that become attributes of the result (e.g. ``risk``).
    result_fields: tuple[str, ...] = ()

    def __init__(self, objective: BlackBox, budget: int = 30, seed: int = 0, out: str | Path | None = None,
                 resume: bool = False, progress: bool | None = None, initial_X: Any = None):
        if not callable(objective):
            raise TypeError(f"objective must be callable (n x d -> n x 1), got {type(objective).__name__}")
        budget, seed = integer(budget, "budget"), integer(seed, "seed", low=0)
        self.objective = objective
        self.bounds = _bounds_of(objective)
        self.budget, self.seed = int(budget), int(seed)
        self.out = None if out is None else Path(out)
        self.resume, self.progress = bool(resume), progress
        self.initial_X = self._check_initial_X(initial_X)

    @property
    def dim(self) -> int:
        """Number of decision variables ``d``."""
        return self.bounds.shape[1]

    def config(self) -> dict:
        """Plain data identifying the run; a resumed run must match it (but for a larger budget)."""
        return {"optimizer": self.name, "seed": self.seed, "budget": self.budget,
                "dim": self.dim, "objective": getattr(self.objective, "name", repr(self.objective)),
                **_policy_of(self.objective),
                **({} if self.initial_X is None else {"initial_X": self.initial_X.tolist()})}

    def _check_initial_X(self, initial_X: Any) -> np.ndarray | None:
        """``initial_X`` as a ``k x d`` array, or a clear error before any simulation."""
        if initial_X is None:
            return None
        if not self.accepts_initial_X:
            raise ValueError(f"{self.name} does not take initial_X (a warm start); optimizers that do: "
                             f"those whose accepts_initial_X is True (all but cmaes and smac)")
        X = np.asarray(initial_X.detach().cpu() if hasattr(initial_X, "detach") else initial_X, dtype=np.float64)
        X = np.atleast_2d(X)
        if X.ndim != 2 or X.shape[1] != self.dim or len(X) < 1:
            raise ValueError(f"initial_X must be k x d = k x {self.dim}, got shape {X.shape}")
        if len(X) > self.budget:
            raise ValueError(f"initial_X has {len(X)} decisions, more than the budget {self.budget}")
        lower, upper = self.bounds
        outside = ~((X >= lower) & (X <= upper))
        if outside.any():
            i, j = (int(v) for v in np.argwhere(outside)[0])
            raise ValueError(f"initial_X[{i}, {j}] = {float(X[i, j])!r} is outside the bounds "
                             f"[{float(lower[j])!r}, {float(upper[j])!r}] (or not a number)")
        return X

    def run(self) -> OptimizationResult:
        """Run to exactly ``budget`` evaluations and return the result."""
        if self.resume and self.out is not None and (self.out / "run.json").exists():
            self._adopt(json.loads((self.out / "run.json").read_text()))
        evaluations = self.evaluations_class(self.objective, self.bounds, self.budget, self.out, self.resume,
                                             self.config(), self.progress, self.name)
        self.last_evaluations = evaluations
        with evaluations:
            if self.initial_X is not None:
                evaluations.evaluate(self.initial_X)
            info = self._optimize(evaluations) or {}
            if evaluations.n != self.budget:  # pragma: no cover - a bug in an optimizer
                raise RuntimeError(f"{self.name} stopped after {evaluations.n} of {self.budget} evaluations")
            recommended = info.pop("recommended_x", None)
            fields = {name: info.pop(name) for name in self.result_fields}
        result = evaluations.result(self.seed, recommended, info)
        for name, value in fields.items():
            setattr(result, name, value)
        if self.out is not None:
            saved = {**result.to_dict(), "environment": environment()}
            (self.out / "result.json").write_text(json.dumps(saved, indent=2))
        return result

    def default_n_init(self) -> int:  # pragma: no cover - optimizers with an initial design define it
        """The size of the initial design when ``n_init`` is not given (a function of the budget)."""
        raise NotImplementedError

    def _n_init(self, n_init: int | None, low: int, name: str = "n_init") -> int:
        r"""The initial design's size: ``n_init`` checked to be in ``[low, budget]``, or
        :meth:`default_n_init` when None. The one check of every optimizer with an initial
        design (BO, risk-aware BO, SMAC); a default one is taken over by a run extended to a
        larger budget from the run it extends (:meth:`_adopt`)."""
        self._n_init_low, self._n_init_default = low, n_init is None
        if n_init is None:
            return self.default_n_init()
        return integer(n_init, name, low, self.budget, bounds=f"[{low}, budget={self.budget}]")

    def _adopt(self, saved: dict) -> None:
        """Take over from the run being resumed (its ``run.json``) the defaults that depend on
        the budget, so that a run extended to a larger budget continues the one it extends:
        the default ``n_init`` (:meth:`_n_init`)."""
        n_init = saved.get("n_init")
        if getattr(self, "_n_init_default", False) and is_integer(n_init) and self._n_init_low <= n_init <= self.budget:
            self.n_init = int(n_init)

    def _seed(self, *keys: int) -> int:
        r"""The seed of one random step of the run (a model fit, a sampler, a draw): a 32-bit
        integer from ``(seed, *keys)`` by numpy's ``SeedSequence``, e.g. ``keys = (iteration,)``.
        The same seed and keys give the same step, so a resumed run replays itself."""
        return int(np.random.SeedSequence([self.seed, *keys]).generate_state(1)[0])

    def _rng(self, *keys: int) -> np.random.Generator:
        """A numpy generator of one random step of the run, from ``(seed, *keys)`` as :meth:`_seed`."""
        return np.random.default_rng(np.random.SeedSequence([self.seed, *keys]))

    def _optimize(self, evaluations: Evaluations) -> dict | None:  # pragma: no cover
        raise NotImplementedError


def from_unit(U: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    r"""Map points of the unit cube (``n x d`` in ``[0, 1]``) into ``bounds`` (``2 x d``).

    ``lower + (upper - lower) * U``, which is ``U`` itself for unit bounds; for other bounds
    the product can round past ``upper`` by an ulp, and only that rounding is held inside.
    """
    lower, upper = bounds
    return np.minimum(np.maximum(lower + (upper - lower) * U, lower), upper)


def _bounds_of(objective: Any) -> np.ndarray:
    bounds = getattr(objective, "bounds", None)
    if bounds is None:
        raise ValueError("the objective needs a `bounds` attribute (2 x d: lower and upper bounds)")
    bounds = np.asarray(bounds.detach().cpu() if hasattr(bounds, "detach") else bounds, dtype=np.float64)
    if bounds.ndim != 2 or bounds.shape[0] != 2 or bounds.shape[1] < 1:
        raise ValueError(f"bounds must be 2 x d, got shape {bounds.shape}")
    if not np.all(np.isfinite(bounds)) or np.any(bounds[0] >= bounds[1]):
        raise ValueError(f"bounds must be finite with lower < upper, got {bounds.tolist()}")
    return bounds
