r"""``UncertainTheta``: one basin of theta under one storm of an ensemble (paper Section 4.2).

The network is pystorms' theta; valve 1 (below basin P1) is the decision and valve 2 is
held fully open. Each evaluation draws one storm of ``env.storms`` uniformly at random
(seeded by the env), as the paper's experiment does, so the performance of a decision is
a random variable whose spread depends on the decision. ``env.evaluate_storms(X)`` gives
the whole distribution: the performance of every decision under every storm.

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
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
from numpy.typing import ArrayLike

from stormbo.envs.objectives import Exp, Flooding, FlowExceedance, PerInflow
from stormbo.envs.simulation import Task, resolve_inp
from stormbo.envs.storms import StormEnsemble
from stormbo.envs.swmm import Callback, SWMMEnv

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["UncertainTheta", "default_storms", "DEFAULT_MEAN_DEPTH_MM", "DEFAULT_DEPTH_CV"]

#: Design depth of the default ensemble (mm): 1 in over 24 h.
DEFAULT_MEAN_DEPTH_MM = 25.4
#: Its uncertainty: coefficient of variation of the lognormal depth.
DEFAULT_DEPTH_CV = 0.25


def default_storms(n_storms: int = 20, seed: int = 0) -> StormEnsemble:
    r"""The default ensemble of :class:`UncertainTheta`: ``n_storms`` SCS Type II 24-h
    storms at 5-min steps, depths lognormal with mean 25.4 mm (1 in) and CV 0.25.

    Why not the paper's 3.26 in (82.8 mm, NOAA Atlas 14 Ann Arbor 24-h / 10-yr)? theta's
    basins hold 2,000 m3 each below 100 ha catchments (sized for pystorms' own 16 mm
    storm). Measured on 11 openings of valve 1: at 80 mm every opening loses at least a
    third of the inflow to flooding or exceedance (``F/I + E/I`` from 0.33 at 0.2 to 0.36
    fully open, 0.98 closed), so no decision meets the objective and the performance
    is flat beyond 0.2. Around 25 mm the three regimes the experiment needs coexist:
    closed valves flood by storm size (empirical std of the performance up to 0.22),
    openings near 0.16 hold both constraints under every storm (std 0) and wide openings
    exceed 1 m3/s in proportion to the storm (std 0.023). Pass any other ensemble to
    :class:`UncertainTheta` (e.g. ``StormEnsemble.scs_type_ii(20)``: the paper's depth);
    the 1 in design depth and its CV are this package's choice, not an Atlas 14 value.

    Args:
        n_storms: Ensemble size (the paper: 20).
        seed: Seed of the lognormal depth draws.
    """
    return StormEnsemble.scs_type_ii(n_storms, mean_depth=DEFAULT_MEAN_DEPTH_MM, depth_cv=DEFAULT_DEPTH_CV,
                                     seed=seed, duration_hours=24.0, step_minutes=5)


class UncertainTheta(SWMMEnv):
    r"""theta's basin P1 under one random storm of an ensemble (the paper's Fig. 6 scenario).

    Objective (the paper's Eq. perf-unq, negated so that lower is better)::

        exp( F / I + E / I ),   F = sum_t f_t,  E = sum_t max(q_t - 1.0, 0),  I = sum_t i_t

    with ``f_t`` the flooding of P1, ``q_t`` the flow through valve 1 (m3/s) and ``i_t``
    the total inflow of P1, per routing step. ``F / I`` is the fraction of the inflow
    lost to flooding and ``E / I`` the exceedance of 1.0 m3/s relative to the inflow,
    so the performance lies in ``[1, e^2]`` and equals 1 exactly when the basin neither
    floods nor releases more than 1.0 m3/s: the control objective is met. (The paper
    maximizes ``-exp(...)``; its per-step ratios are read as ratios of the sums, see
    :class:`~stormbo.envs.objectives.PerInflow`.)

    Decision: the setting of valve 1 in [0, 1] (``d = 1``); valve 2 is held at 1.0.

    Each storm runs from a private copy of theta's ``.inp`` with the storm as its rain
    series (gage 1, series T), written into a temporary directory the env owns (removed
    by :meth:`close` or when the env is garbage collected; rewritten on the next use).
    The simulation ends ``drain_hours`` after the storm.

    Example:
        >>> with UncertainTheta(seed=0) as env:
        ...     Y = env(torch.rand(8, 1, dtype=torch.double))   # 8 x 1, one random storm each
        ...     env.last_storms                                  # which storms they were
        ...     Z = env.evaluate_storms([[0.2], [0.5]])           # 2 x 20 numpy array

    Args:
        storms: The ensemble (default: :func:`default_storms` of ``n_storms``), or the
            path of a CSV written by :meth:`StormEnsemble.to_csv`.
        n_storms: Size of the default ensemble (ignored when ``storms`` is given).
        seed: Seed of the storm draws of ``env(X)``: the same seed gives the same draws
            (in call order; :meth:`reset` restarts them).
        threshold: Outflow threshold of valve 1 in m3/s (the paper: 1.0).
        drain_hours: Simulated hours after the end of the storm.
        **kwargs: ``max_workers`` and ``record`` as for :class:`SWMMEnv`.

    Attributes:
        storms: The :class:`StormEnsemble`.
        seed: The seed of the draws.
        last_storms: Storm indices drawn by the last ``env(X)`` (one per row).
        drawn: Every storm index drawn since the last :meth:`reset`, in order.
    """

    def __init__(
        self,
        storms: StormEnsemble | str | os.PathLike | None = None,
        n_storms: int = 20,
        seed: int = 0,
        threshold: float = 1.0,
        drain_hours: float = 12.0,
        **kwargs: Any,
    ):
        if storms is None:
            storms = default_storms(n_storms)
        elif isinstance(storms, (str, os.PathLike)):
            storms = StormEnsemble.from_csv(storms)
        if not isinstance(storms, StormEnsemble):
            raise TypeError(f"storms must be a StormEnsemble or a CSV path, got {type(storms).__name__}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        threshold = float(threshold)
        if not (np.isfinite(threshold) and threshold >= 0.0):
            raise ValueError(f"threshold must be finite and >= 0, got {threshold!r}")
        if not (np.isfinite(drain_hours) and drain_hours > 0.0):
            raise ValueError(f"drain_hours must be finite and > 0, got {drain_hours!r}")
        objective = Exp(PerInflow(Flooding("P1"), "P1") + PerInflow(FlowExceedance("1", threshold), "P1"))
        super().__init__("pystorms:theta", controls=["1"], objective=objective, fixed={"2": 1.0},
                         name="uncertain-theta", **kwargs)
        self.storms = storms
        self.seed = int(seed)
        self.threshold = threshold
        self.drain_hours = float(drain_hours)
        self._tmp: str | None = None
        self._finalizer = None
        self.reset()

    # --- storms ---------------------------------------------------------------------------

    @property
    def n_storms(self) -> int:
        return self.storms.n_storms

    def reset(self, seed: int | None = None) -> None:
        """Restart the storm draws (from ``seed``, default the env's own)."""
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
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
        if isinstance(storm, bool) or not isinstance(storm, (int, np.integer)) or not 0 <= storm < self.n_storms:
            raise ValueError(f"storm must be an integer in [0, {self.n_storms}), got {storm!r}")
        return self._storm_inps()[int(storm)]

    def _storm_inps(self) -> list[str]:
        if self._tmp is None or not os.path.isdir(self._tmp):
            self._tmp = tempfile.mkdtemp(prefix="stormbo-uncertain-theta-")
            self._finalizer = weakref.finalize(self, shutil.rmtree, self._tmp, ignore_errors=True)
            base = resolve_inp(self.inp)
            for k in range(self.n_storms):
                self.storms.write_inp(base, Path(self._tmp) / f"storm_{k:03d}.inp", k, gage="1",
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

    def storm_values(self, X: ArrayLike, storms: ArrayLike | int, executor: Executor | None = None,
                     callback: Callback | None = None) -> np.ndarray:
        r"""Performance of row ``i`` of ``X`` under storm ``storms[i]`` (no draw).

        Args:
            X: ``n x 1`` (or ``1``) settings of valve 1.
            storms: ``n`` storm indices, or one index for every row.
            executor, callback: As for :meth:`SWMMEnv.evaluate`.

        Returns:
            ``n`` numpy array.
        """
        x = self.check(X)
        storms = np.broadcast_to(np.asarray(storms), (len(x),))
        inps = self._storm_inps()
        tasks = []
        for row, k in zip(x, storms):
            if not (np.issubdtype(np.asarray(k).dtype, np.integer) and 0 <= k < self.n_storms):
                raise ValueError(f"storm indices must be integers in [0, {self.n_storms}), got {k!r}")
            tasks.append(self._storm_task(row, inps[int(k)]))
        report = None if callback is None else (lambda i, r: callback(i, r.value, r.seconds))
        results = self._run(tasks, executor, report)
        return np.array([r.value for r in results], dtype=np.float64)

    def evaluate_storms(self, X: ArrayLike, executor: Executor | None = None,
                        callback: Callable[[int, int, float, float], None] | None = None) -> np.ndarray:
        r"""Performance of every decision under every storm, in parallel.

        Args:
            X: ``n x 1`` (or ``1``) settings of valve 1.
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
        """Performance of valve 1 left at the ``.inp``'s own setting under storm ``storm``."""
        return SWMMEnv.uncontrolled(self._on_storm(storm))

    def _on_storm(self, storm: int) -> SWMMEnv:
        view = copy.copy(self)
        view.inp = self.storm_inp(storm)
        view._own_pool = self._own_pool  # share this env's pool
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
        return f"UncertainTheta({self.storms!r}, seed={self.seed})"
