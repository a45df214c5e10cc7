r"""Where simulations run: an env's own worker processes (:class:`Workers`, spawned on first use,
discarded when one dies), inline in this process, or any ``concurrent.futures.Executor``;
:func:`run_tasks` runs a batch of :class:`~stormbo.engine.run.Task` on one of them."""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Sequence

from stormbo.engine.errors import SimulationError
from stormbo.engine.run import Result, Task, run

__all__ = ["INLINE", "InlineExecutor", "Workers", "run_tasks"]


class InlineExecutor(Executor):
    """Runs each task at once in this process (``SWMMEnv(max_workers=0)``)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        """Call ``fn`` with the arguments now; the future holds its result or its exception."""
        future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # the caller sees it through the future, as with a pool
            future.set_exception(exc)
        return future


INLINE = InlineExecutor()


def exit_with_parent(parent: int, poll: float = 1.0) -> None:
    """In a pool worker: exit when the process that made the pool is gone (killed, so it
    could not shut the pool down), instead of waiting for work forever as an orphan."""
    def watch():
        while os.getppid() == parent:
            time.sleep(poll)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="stormbo-exit-with-parent").start()


class Workers:
    r"""An env's own worker processes: ``max_workers`` spawned processes (spawn: they never
    inherit the parent's torch threads or SWMM state) started on first use, that exit with
    their parent; ``max_workers = 0`` runs the tasks inline, in this process.

    Attributes:
        pool: The ``ProcessPoolExecutor``, or None before the first use (and after
            :meth:`close`, or after a worker died: the next use starts a new one).
    """

    def __init__(self, max_workers: int):
        self.max_workers = max_workers
        self.pool: ProcessPoolExecutor | None = None

    def executor(self) -> Executor:
        """The executor to submit to: the pool (started if needed), or :data:`INLINE`."""
        if self.max_workers == 0:
            return INLINE
        if self.pool is None or getattr(self.pool, "_broken", False):
            self.discard()
            self.pool = ProcessPoolExecutor(max_workers=self.max_workers, mp_context=multiprocessing.get_context("spawn"),
                                            initializer=exit_with_parent, initargs=(os.getpid(),))
        return self.pool

    def discard(self) -> None:
        """Drop the pool without waiting for it (a worker died)."""
        if self.pool is not None:
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = None

    def close(self) -> None:
        """Stop the worker processes (a later use starts new ones)."""
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None

    def __getstate__(self) -> dict:  # travels to other processes without its processes
        return {"max_workers": self.max_workers, "pool": None}


def run_tasks(tasks: Sequence[Task], executor: Executor, callback: Callable[[int, Result], None] | None = None,
              workers: Workers | None = None) -> list[Result]:
    r"""Run every task on ``executor`` and return their results in order.

    Args:
        tasks: The runs.
        executor: Where to run them (e.g. ``workers.executor()``, or a Dask client's executor).
        callback: Called as ``callback(i, result)`` as soon as task ``i`` finishes (in
            completion order).
        workers: The env's own workers behind ``executor``, if it is theirs: a pool whose
            worker died is discarded, so the next call starts a new one.

    Raises:
        SimulationError: SWMM failed or a worker died, for the lowest failed row, once every
            task is collected; ``row`` and ``settings`` name it, ``completed`` maps the rows
            that finished to their values.
    """
    futures = {executor.submit(run, task): i for i, task in enumerate(tasks)}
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
        if broken and workers is not None:
            workers.discard()
        i, exc = min(failures, key=lambda f: f[0])
        exc.settings = tasks[i].settings
        exc.row = i
        exc.completed = completed
        raise exc
    return results


