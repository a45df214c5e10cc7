r"""``SWMMEnv``: a SWMM network as a black-box function ``f(X) -> performance``.

A decision is one setting in [0, 1] per controlled link (orifice, weir, pump or outlet),
applied once after ``swmm_start``, before the first routing step, and held for the whole
run: the paper's control strategy, set before the storm. Lower performance is better.

Simulations run in worker processes (one simulation at a time per process: SWMM has
global state), by default on a pool the env owns; any ``concurrent.futures.Executor``
(e.g. ``dask.distributed.Client.get_executor()``) can be passed instead.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from stormbo.envs.inp import private_copy, read_network, set_option
from stormbo.envs.objectives import Objective, Reading
from stormbo.envs.simulation import QUANTITIES, Result, SimulationError, Task, check_inp, resolve_inp, run

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    import torch

_SETTABLE = ("orifice", "weir", "pump", "outlet")

#: ``callback(row, value, seconds)``, called as each simulation of a batch finishes.
Callback = Callable[[int, float, float], None]


class SWMMEnv:
    r"""Any SWMM ``.inp`` with controlled links and an objective, as ``f(X)``.

    Example:
        >>> from stormbo.envs import SWMMEnv
        >>> from stormbo.envs.objectives import FlowExceedance, Flooding
        >>> env = SWMMEnv("my.inp", controls=["OR1", "OR2"],
        ...               objective=FlowExceedance("C5", 2.0) + Flooding("J3", 1e3))
        >>> Y = env(torch.rand(8, 2, dtype=torch.double))  # 8 x 1, lower is better

    Args:
        inp: Path of the ``.inp`` file (read, never written), or ``"pystorms:NAME"`` for a
            network shipped with pystorms.
        controls: Ids of the controlled links (orifices, weirs, pumps, outlets); the
            decision has one setting in [0, 1] for each, in this order.
        objective: A sum of terms from :mod:`stormbo.envs.objectives`; lower is better.
        fixed: ``{link id: setting}`` held for other links (e.g. valves left fully open).
        record: Extra readings that :meth:`simulate` returns (default: the depth of the
            node upstream of each controlled link, i.e. the basins).
        name: A short name for tables and plots.
        max_workers: Size of the env's own process pool (default: the number of cores);
            0 runs the simulations in this process, one after another (e.g. inside a Dask
            worker, which is itself one process per simulation).
        threads: SWMM's ``THREADS`` for the runs (default 1: the env runs one simulation per
            process, several in parallel, where more threads only compete for the cores:
            beta's file asks for 4, and 2 evaluations on 2 workers took 106 s against 10.3 s
            with 1, the same values); ``None`` keeps the file's own. When it
            differs from the file's, the runs use a private copy with ``THREADS`` set
            (``self.inp`` stays the file you gave, ``self.run_inp`` is the copy).
    """

    def __init__(
        self,
        inp: str | os.PathLike,
        controls: Sequence[str],
        objective: Objective,
        fixed: dict[str, float] | None = None,
        record: Sequence[Reading] | None = None,
        name: str | None = None,
        max_workers: int | None = None,
        threads: int | None = 1,
    ):
        self.inp = str(inp)
        path = Path(resolve_inp(self.inp))
        if not path.is_file():
            raise FileNotFoundError(f"SWMM input file not found: {path}")
        network = read_network(path)
        self.network = network
        if threads is not None and (not isinstance(threads, int) or threads < 1):
            raise ValueError(f"threads must be a positive integer or None, got {threads!r}")
        self.run_inp = self.inp  #: what the runs read: the file, or a private copy with THREADS set
        if threads is not None and network.threads != threads:
            self.run_inp = private_copy(self.inp, lambda lines: set_option(lines, "THREADS", str(threads)), self)
        if isinstance(controls, str):  # one link id, not its characters
            controls = [controls]
        self.controls: tuple[str, ...] = tuple(str(c) for c in controls)
        if not self.controls:
            raise ValueError("controls is empty: name at least one link to control")
        if len(set(self.controls)) != len(self.controls):
            raise ValueError(f"controls has repeated links: {list(self.controls)}")
        self.fixed = {str(k): float(v) for k, v in (fixed or {}).items()}
        if not isinstance(objective, Objective):
            raise TypeError(f"objective must be built from stormbo.envs.objectives terms, got {type(objective).__name__}")
        self.objective = objective
        if record is None:
            basins = [network.link_nodes[c][0] for c in self.controls if c in network.link_nodes]
            record = [Reading("node", b, "depth") for b in dict.fromkeys(basins)]
        self.record = tuple(dict.fromkeys(list(objective.readings) + list(record)))
        try:
            for link in self.controls + tuple(self.fixed):
                _check_settable(network, link, path.name)
            for reading in self.record + objective.final_readings:
                _check_reading(network, reading, path.name)
        except ValueError:
            check_inp(path)  # an unknown id in an invalid file: say the file is invalid (SWMM's words)
            raise
        for link, setting in self.fixed.items():
            if link in self.controls:
                raise ValueError(f"link {link!r} is both controlled and fixed")
            _check_fixed(network, link, setting)
        self.name = name or path.stem
        if max_workers is not None and (not isinstance(max_workers, int) or max_workers < 0):
            raise ValueError(f"max_workers must be a non-negative integer, got {max_workers!r}")
        self.max_workers = (os.cpu_count() or 1) if max_workers is None else max_workers
        self._pool: ProcessPoolExecutor | None = None

    # --- the call contract ---------------------------------------------------------------

    @property
    def dim(self) -> int:
        """Number of controlled links ``d``."""
        return len(self.controls)

    @property
    def bounds(self) -> torch.Tensor:
        """``2 x d`` double tensor: settings lie in [0, 1]."""
        import torch

        return torch.stack([torch.zeros(self.dim), torch.ones(self.dim)]).to(torch.double)

    def __call__(self, X: ArrayLike | torch.Tensor) -> torch.Tensor:
        r"""Performance of each decision (lower is better).

        Args:
            X: ``n x d`` (or ``d``) array or tensor of settings inside ``bounds``.

        Returns:
            ``n x 1`` double tensor.
        """
        return self.evaluate(X)

    def evaluate(self, X: ArrayLike | torch.Tensor, executor: Executor | None = None,
                 callback: Callback | None = None) -> torch.Tensor:
        r"""Like ``env(X)``, on any ``concurrent.futures.Executor``.

        Args:
            X: ``n x d`` (or ``d``) array or tensor of settings inside ``bounds``.
            executor: Where to run the simulations (default: the env's process pool).
            callback: Called as ``callback(i, value, seconds)`` as soon as row ``i``
                finishes (in completion order), e.g. to persist it.

        Returns:
            ``n x 1`` double tensor of performance.

        Raises:
            ValueError: ``X`` has NaN/inf, values outside the bounds, or the wrong shape
                (before any simulation starts).
            SimulationError: SWMM failed or a worker died; ``row`` and ``settings`` name
                the failed decision, ``completed`` maps the rows that finished to their
                values (the other rows are collected before the error is raised).
        """
        import torch

        values = self.values(X, executor=executor, callback=callback)
        return torch.tensor(values, dtype=torch.double).reshape(-1, 1)

    def values(self, X: ArrayLike | torch.Tensor, executor: Executor | None = None,
               callback: Callback | None = None) -> np.ndarray:
        """Like :meth:`evaluate`, as an ``n`` numpy array (no torch needed)."""
        x = self.check(X)
        report = None if callback is None else (lambda i, r: callback(i, r.value, r.seconds))
        results = self._run([self._task(row) for row in x], executor, report)
        return np.array([r.value for r in results], dtype=np.float64)

    def check(self, X: ArrayLike | torch.Tensor) -> np.ndarray:
        r"""Validate decisions and return them as an ``n x d`` float64 array.

        Raises:
            ValueError: naming the problem: rank, width, NaN/inf, or a value outside [0, 1].
        """
        x = _as_array(X)
        if x.ndim == 1:
            x = x[None, :]
        if x.ndim != 2:
            raise ValueError(f"X must be n x d or d, got an array of shape {tuple(x.shape)}")
        if x.shape[1] != self.dim:
            raise ValueError(
                f"X has {x.shape[1]} columns but {self.name} has {self.dim} controls {list(self.controls)}"
            )
        bad = ~np.isfinite(x)
        if bad.any():
            rows = sorted(set(np.nonzero(bad)[0].tolist()))
            raise ValueError(f"X has NaN or inf values in rows {rows}")
        outside = (x < 0.0) | (x > 1.0)
        if outside.any():
            i, j = (int(v) for v in np.argwhere(outside)[0])
            raise ValueError(
                f"X[{i}, {j}] = {float(x[i, j])!r} is outside the bounds [0, 1] of control {self.controls[j]!r}"
            )
        return x

    # --- one decision in detail -------------------------------------------------------------

    def simulate(self, x: ArrayLike | None = None) -> pd.DataFrame:
        r"""The time series of one decision, for plots.

        Args:
            x: ``d`` settings (default None: the uncontrolled network, controls left at
                the ``.inp``'s own settings).

        Returns:
            A DataFrame indexed by simulation time (one row per routing step), one column
            per reading (``"flow O1"``, ``"depth 1"``, ...); ``df.attrs`` holds
            ``performance``, ``steps`` and ``settings``.
        """
        import pandas as pd

        settings = dict(self.fixed)
        if x is not None:
            settings.update(zip(self.controls, self.check(x)[0].tolist()))
        (result,) = self._run([Task(self.run_inp, settings, self.objective, self.record)], None)
        elapsed = result.series.pop("elapsed")
        # The last swmm_step routes nothing (it returns 0): its readings repeat the state
        # of the step before, so the objective counts them but the time series does not.
        keep = slice(0, max(len(elapsed) - 1, 1))
        start = pd.Timestamp(*result.start)
        index = start + pd.to_timedelta(np.round(elapsed[keep] * 86_400_000.0), unit="ms")
        frame = pd.DataFrame({r.label: v[keep] for r, v in result.series.items()}, index=index)
        frame.index.name = "time"
        frame.attrs.update(performance=result.value, steps=result.steps, settings=settings)
        return frame

    def summary(self, x: ArrayLike | None = None) -> pd.Series:
        r"""Peaks, volumes above the thresholds and flooded volumes of one decision.

        Args:
            x: ``d`` settings (default None: the uncontrolled network).

        Returns:
            A float ``pandas.Series``, ``summarize(self, self.simulate(x))`` (see
            :func:`stormbo.envs.summary.summarize` for its rows).
        """
        from stormbo.envs.summary import summarize

        return summarize(self, self.simulate(x))

    def uncontrolled(self) -> float:
        """Performance with the controls left at the ``.inp``'s own settings (the baseline)."""
        (result,) = self._run([Task(self.run_inp, dict(self.fixed), self.objective)], None)
        return result.value

    # --- plumbing ---------------------------------------------------------------------------

    def _task(self, row: np.ndarray) -> Task:
        settings = dict(self.fixed)
        settings.update(zip(self.controls, row.tolist()))
        return Task(self.run_inp, settings, self.objective)

    def _run(self, tasks: list[Task], executor: Executor | None, callback=None) -> list[Result]:
        if not tasks:
            return []
        own = executor is None
        pool = self._own_pool() if own else executor
        futures = {pool.submit(run, task): i for i, task in enumerate(tasks)}
        results, completed, failures, broken = [None] * len(tasks), {}, [], False
        for future in as_completed(futures):
            i = futures[future]
            try:
                results[i] = future.result()
            except BrokenProcessPool:
                broken = True
                failures.append((i, SimulationError(
                    f"a worker process died while simulating {tasks[i].settings}; "
                    "the pool was discarded and the next call starts a new one")))
            except SimulationError as exc:
                failures.append((i, exc))
            except Exception as exc:  # e.g. a Dask worker lost for good
                failures.append((i, SimulationError(
                    f"simulating {tasks[i].settings} failed: {type(exc).__name__}: {exc}")))
            else:
                completed[i] = results[i].value
                if callback is not None:
                    callback(i, results[i])
        if failures:
            if own and broken:
                self._discard_pool()
            i, exc = min(failures, key=lambda f: f[0])
            exc.settings = tasks[i].settings
            exc.row = i
            exc.completed = completed
            raise exc
        return results

    def _own_pool(self) -> Executor:
        if self.max_workers == 0:
            return _INLINE
        if self._pool is None or _broken(self._pool):
            self._discard_pool()
            # spawn: workers never inherit the parent's torch threads or SWMM state.
            self._pool = ProcessPoolExecutor(
                max_workers=self.max_workers, mp_context=multiprocessing.get_context("spawn")
            )
        return self._pool

    def _discard_pool(self):
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        """Stop the env's worker processes (a later call starts new ones)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> SWMMEnv:
        return self

    def __exit__(self, *exc):
        self.close()

    def __getstate__(self):  # an env travels to other processes without its pool
        state = dict(self.__dict__)
        state["_pool"] = None
        return state

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, controls={list(self.controls)})"


class InlineExecutor(Executor):
    """Runs each task at once in this process (``SWMMEnv(max_workers=0)``)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # the caller sees it through the future, as with a pool
            future.set_exception(exc)
        return future


_INLINE = InlineExecutor()


def _broken(pool) -> bool:
    return pool is not None and getattr(pool, "_broken", False)


def _as_array(X) -> np.ndarray:
    torch = sys.modules.get("torch")
    if torch is not None and isinstance(X, torch.Tensor):
        X = X.detach().cpu().to(torch.double).numpy()
    try:
        return np.asarray(X, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"X must be numeric, n x d or d: {exc}") from None


def _check_fixed(network, link: str, setting: float) -> None:
    """A held setting SWMM takes as it is: an orifice's or weir's opening in [0, 1], a
    pump's or outlet's setting (a speed or rating-curve factor) finite and >= 0."""
    kind = network.links[link]
    if kind in ("orifice", "weir"):
        if not 0.0 <= setting <= 1.0:  # also refuses NaN
            raise ValueError(f"fixed setting of {kind} {link!r} must be an opening in [0, 1], got {setting}")
    elif not (np.isfinite(setting) and setting >= 0.0):
        raise ValueError(f"fixed setting of {kind} {link!r} must be finite and >= 0, got {setting}")


def _check_settable(network, link: str, where: str):
    kind = network.links.get(link)
    if kind is None:
        raise ValueError(f"unknown link {link!r}: not in {where}")
    if kind not in _SETTABLE:
        raise ValueError(f"link {link!r} is a {kind}: only orifices, weirs, pumps and outlets take a setting")


def _check_reading(network, reading: Reading, where: str):
    if reading.kind == "system" and reading.id == "" and reading.quantity in QUANTITIES["system"]:
        return  # the simulation clock (objectives.CLOCK)
    objects = network.links if reading.kind == "link" else network.nodes
    if reading.kind not in QUANTITIES:
        raise ValueError(f"unknown kind {reading.kind!r} in {reading}: use 'link' or 'node'")
    if reading.id not in objects:
        raise ValueError(f"unknown {reading.kind} {reading.id!r}: not in {where}")
    if reading.quantity not in QUANTITIES[reading.kind]:
        raise ValueError(
            f"unknown {reading.kind} quantity {reading.quantity!r}; one of {QUANTITIES[reading.kind]}"
        )
    if reading.quantity == "pollutant" and reading.pollutant not in network.pollutants:
        raise ValueError(f"unknown pollutant {reading.pollutant!r}: {where} has {network.pollutants}")
