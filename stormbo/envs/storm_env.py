r"""``StormEnsembleEnv``: a SWMM network under one storm of an ensemble per evaluation.

The base of the uncertain scenarios (:class:`~stormbo.scenarios.UncertainTheta`,
:class:`~stormbo.scenarios.uncertain_gamma.UncertainGamma`): each storm of ``env.storms`` runs
from a private copy of the network with the storm as the rain of its gages. ``env(X)``
draws one storm per row uniformly at random (seeded by the env), so the performance of a
decision is a random variable; ``env.storm_values(X, storms)`` simulates chosen
(decision, storm) pairs and ``env.evaluate_storms(X)`` every decision under every storm.

Torch-free at import, like every module of :mod:`stormbo.envs`.
"""

from __future__ import annotations

import copy
import os
import shutil
import tempfile
import weakref
from concurrent.futures import Executor
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from stormbo.engine.inp import resolve_inp
from stormbo.engine.run import Task
from stormbo.envs.swmm import Callback, SWMMEnv
from stormbo.objectives import Objective
from stormbo.storms.ensemble import StormEnsemble
from stormbo.validation import integer

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["StormEnsembleEnv"]


class StormEnsembleEnv(SWMMEnv):
    r"""A network whose every evaluation is under one storm of an ensemble.

    Each storm runs from a private copy of the network (``run_inp``, so ``THREADS`` as the
    env sets it) whose rain gages read the storm (:meth:`StormEnsemble.write_inp`), written
    into a temporary directory the env owns (removed by :meth:`close` or when the env is
    garbage collected; rewritten on the next use).

    Args:
        inp: The network (a path or ``"pystorms:NAME"``).
        controls: The controlled links.
        objective: The objective (lower is better).
        storms: The ensemble, or the path of a CSV written by :meth:`StormEnsemble.to_csv`.
        seed: Seed of the storm draws of ``env(X)``: the same seed gives the same draws
            (in call order; :meth:`reset` restarts them).
        gages: The rain gage(s) the storms fall on (default: every gage of the network).
        drain_hours: Simulated hours after the end of the storm, or None (the network's end).
        **kwargs: ``fixed``, ``name``, ``max_workers``, ``record``, ``threads`` as for
            :class:`SWMMEnv`.

    Attributes:
        storms: The :class:`StormEnsemble`.
        seed: The seed of the draws.
        last_storms: Storm indices drawn by the last ``env(X)`` (one per row).
        drawn: Every storm index drawn since the last :meth:`reset`, in order.
    """

    def __init__(
        self,
        inp: str | os.PathLike,
        controls: Sequence[str],
        objective: Objective,
        storms: StormEnsemble | str | os.PathLike,
        seed: int = 0,
        gages: str | Sequence[str] | None = None,
        drain_hours: float | None = 12.0,
        **kwargs: Any,
    ):
        if isinstance(storms, (str, os.PathLike)):
            storms = StormEnsemble.from_csv(storms)
        if not isinstance(storms, StormEnsemble):
            raise TypeError(f"storms must be a StormEnsemble or a CSV path, got {type(storms).__name__}")
        _check_seed(seed)
        if drain_hours is not None and not (np.isfinite(drain_hours) and drain_hours > 0.0):
            raise ValueError(f"drain_hours must be finite and > 0 (or None), got {drain_hours!r}")
        super().__init__(inp, controls=controls, objective=objective, **kwargs)
        self.storms = storms
        self.seed = int(seed)
        self.gages = gages
        self.drain_hours = None if drain_hours is None else float(drain_hours)
        self._tmp: str | None = None
        self._finalizer = None
        # a bad gage is an error now, not in the first evaluation
        self._check_gages()
        self.reset()

    # --- storms ---------------------------------------------------------------------------

    @property
    def n_storms(self) -> int:
        return self.storms.n_storms

    def reset(self, seed: int | None = None) -> None:
        """Restart the storm draws (from ``seed``, default the env's own)."""
        if seed is not None:
            _check_seed(seed)
            self.seed = int(seed)
        self._rng = np.random.default_rng(self.seed)
        self.drawn: list[int] = []
        self.last_storms = np.zeros(0, dtype=np.int64)

    def draw(self, n: int) -> np.ndarray:
        """Draw ``n`` storm indices uniformly (advancing the env's generator)."""
        idx = self._rng.integers(0, self.n_storms, size=int(n))
        self.drawn.extend(int(i) for i in idx)
        self.last_storms = idx
        return idx

    def storm_inp(self, storm: int) -> str:
        """Path of the private ``.inp`` whose rain is storm ``storm`` (written on demand)."""
        integer(storm, "storm", 0, self.n_storms - 1, bounds=f"[0, {self.n_storms})")
        return self._storm_inps()[int(storm)]

    def _check_gages(self) -> None:
        with tempfile.TemporaryDirectory(prefix="stormbo-gage-check-") as tmp:
            self.storms[:1].write_inp(resolve_inp(self.run_inp), Path(tmp) / "check.inp", 0, gage=self.gages,
                                      drain_hours=self.drain_hours)

    def _storm_inps(self) -> list[str]:
        if self._tmp is None or not os.path.isdir(self._tmp):
            self._tmp = tempfile.mkdtemp(prefix=f"stormbo-{self.name}-")
            self._finalizer = weakref.finalize(self, shutil.rmtree, self._tmp, ignore_errors=True)
            base = resolve_inp(self.run_inp)
            for k in range(self.n_storms):
                self.storms.write_inp(base, Path(self._tmp) / f"storm_{k:03d}.inp", k, gage=self.gages,
                                      drain_hours=self.drain_hours)
        return [str(Path(self._tmp) / f"storm_{k:03d}.inp") for k in range(self.n_storms)]

    # --- evaluations ------------------------------------------------------------------------

    def values(self, X: ArrayLike, executor: Executor | None = None, callback: Callback | None = None) -> np.ndarray:
        r"""Performance of each decision under one storm drawn per row (``n`` numpy array).

        ``env(X)`` and ``env.evaluate(X)`` go through here; the draws are in
        ``last_storms`` (and appended to ``drawn``).
        """
        x = self.check(X)
        storms = self.draw(len(x))
        return self.storm_values(x, storms, executor=executor, callback=callback)

    def terms(self, X: ArrayLike, executor: Executor | None = None) -> np.ndarray:
        """Refused: an evaluation's terms depend on the storm drawn for it (see
        :meth:`storm_values`); the base network's terms would describe no storm of the ensemble."""
        raise TypeError(f"{type(self).__name__}: the terms of an evaluation depend on its storm; "
                        "simulate a storm with simulate(x, storm) or storm_values(X, storms)")

    def storm_values(self, X: ArrayLike, storms: ArrayLike | int, executor: Executor | None = None,
                     callback: Callback | None = None) -> np.ndarray:
        r"""Performance of row ``i`` of ``X`` under storm ``storms[i]`` (no draw).

        Args:
            X: ``n x d`` (or ``d``) decisions.
            storms: ``n`` storm indices, or one index for every row.
            executor, callback: As for :meth:`SWMMEnv.evaluate`.

        Returns:
            ``n`` numpy array.
        """
        x = self.check(X)
        storms = np.asarray(storms)
        if storms.ndim > 1 or (storms.ndim == 1 and len(storms) != len(x)):
            raise ValueError(f"storms must be one index or {len(x)} of them (one per row), got shape {storms.shape}")
        storms = np.broadcast_to(storms, (len(x),))
        if len(x) and not (np.issubdtype(storms.dtype, np.integer) and storms.min() >= 0
                           and storms.max() < self.n_storms):
            raise ValueError(f"storm indices must be integers in [0, {self.n_storms}), got {storms.tolist()!r}")
        inps = self._storm_inps()
        tasks = [self._storm_task(row, inps[int(k)]) for row, k in zip(x, storms)]
        report = None if callback is None else (lambda i, r: callback(i, r.value, r.seconds))
        results = self._run(tasks, executor, report)
        return np.array([r.value for r in results], dtype=np.float64)

    def evaluate_storms(self, X: ArrayLike, executor: Executor | None = None,
                        callback: Callable[[int, int, float, float], None] | None = None) -> np.ndarray:
        r"""Performance of every decision under every storm, in parallel.

        Args:
            X: ``n x d`` (or ``d``) decisions.
            executor: Where to run the ``n * n_storms`` simulations (default: the env's pool).
            callback: Called as ``callback(i, k, value, seconds)`` as each run finishes.

        Returns:
            ``n x n_storms`` numpy array (row ``i``, column ``k``: decision ``i``, storm ``k``).
        """
        x = self.check(X)
        n, m = len(x), self.n_storms
        rows = np.repeat(x, m, axis=0)
        storms = np.tile(np.arange(m), n)
        report = None if callback is None else (lambda j, value, secs: callback(j // m, j % m, value, secs))
        return self.storm_values(rows, storms, executor=executor, callback=report).reshape(n, m)

    def _storm_task(self, row: np.ndarray, inp: str) -> Task:
        settings = dict(self.fixed)
        settings.update(zip(self.controls, row.tolist()))
        return Task(inp, settings, self.objective)

    # --- one decision in detail -----------------------------------------------------------

    def simulate(self, x: ArrayLike | None = None, storm: int = 0) -> pd.DataFrame:
        r"""Time series of one decision under storm ``storm`` (see :meth:`SWMMEnv.simulate`);
        ``df.attrs["storm"]`` names the storm index."""
        frame = SWMMEnv.simulate(self._on_storm(storm), x)
        frame.attrs["storm"] = int(storm)
        return frame

    def uncontrolled(self, storm: int = 0) -> float:
        """Performance with the controls at the ``.inp``'s own settings under storm ``storm``."""
        return SWMMEnv.uncontrolled(self._on_storm(storm))

    def _on_storm(self, storm: int) -> SWMMEnv:
        view = copy.copy(self)
        view.inp = view.run_inp = self.storm_inp(storm)
        return view

    # --- lifetime ---------------------------------------------------------------------------

    def close(self) -> None:
        """Stop the worker processes and remove the storm files (both come back on use)."""
        super().close()
        if self._finalizer is not None:
            self._finalizer()
            self._finalizer = None
        self._tmp = None

    def __getstate__(self):  # other processes write their own storm files
        state = super().__getstate__()
        state["_tmp"] = None
        state["_finalizer"] = None
        return state

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.storms!r}, seed={self.seed})"


def _check_seed(seed: Any) -> None:
    integer(seed, "seed", low=0)
