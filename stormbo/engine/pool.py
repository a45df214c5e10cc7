r"""Where simulations run: an env's own worker processes (:class:`Workers`, spawned on first use,
discarded when one dies), inline in this process, or any ``concurrent.futures.Executor``;
:func:`run_tasks` runs a batch of :class:`~stormbo.engine.run.Task` on one of them, optionally
with a time limit per simulation (``timeout``: a run that exceeds it raises
:class:`~stormbo.engine.errors.SimulationTimeout` and its worker process is killed and replaced)."""

from __future__ import annotations

import itertools
import math
import multiprocessing
import numbers
import os
import struct
import threading
import time
from concurrent.futures import (
    FIRST_COMPLETED,
    CancelledError,
    Executor,
    Future,
    ProcessPoolExecutor,
    as_completed,
    wait,
)
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Sequence

from stormbo.engine.errors import SimulationError, SimulationTimeout
from stormbo.engine.run import Result, Task, run

__all__ = ["INLINE", "InlineExecutor", "Workers", "as_executor", "check_timeout", "run_tasks"]

#: Seconds between two looks, during a timed batch on :class:`Workers`, for tasks that started
#: in a worker (a start seen late still counts from the moment the worker reported it).
POLL = 0.05

#: A worker's report that a timed task starts: (token, worker pid, ``time.time()``).
_START = struct.Struct("=qqd")
_TOKENS = itertools.count(1)  # one per timed task submitted by this process
_STARTS = None  # in a worker of Workers: the pipe end on which it reports the starts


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


def _init_worker(parent: int, starts) -> None:
    """A :class:`Workers` process's initializer: exit with the parent; keep the pipe end on
    which :func:`_run_reporting_start` reports the starts of timed tasks."""
    global _STARTS
    _STARTS = starts
    exit_with_parent(parent)


def _run_reporting_start(task: Task, token: int) -> Result:
    """In a worker of :class:`Workers`: report that the timed task ``token`` starts now, in this
    process (so the parent times it from here and knows which process to kill), then run it.
    One report is one write of a few bytes on a pipe, atomic, so the workers share the pipe."""
    if _STARTS is not None:
        _STARTS.send_bytes(_START.pack(token, os.getpid(), time.time()))
    return run(task)


class Workers:
    r"""An env's own worker processes: ``max_workers`` spawned processes (spawn: they never
    inherit the parent's torch threads or SWMM state) started on first use, that exit with
    their parent; ``max_workers = 0`` runs the tasks inline, in this process.

    Attributes:
        pool: The ``ProcessPoolExecutor``, or None before the first use (and after
            :meth:`close`, or after a worker died or was killed for a timeout: the next use
            starts a new one).
        foreign: An executor of the caller's (e.g. a Dask client's) on which the env runs
            its simulations instead of the pool, or None. It stays in this process: a copy of
            the workers sent to another process has none.
    """

    def __init__(self, max_workers: int, foreign: Executor | None = None):
        self.max_workers = max_workers
        self.foreign = foreign
        self.pool: ProcessPoolExecutor | None = None
        self._starts = None  # (reader, writer): the pipe on which the pool's workers report timed starts
        self._started: dict[int, tuple[int, float]] = {}  # token -> (pid, time.time()), read, not yet taken
        self._lock = threading.Lock()  # one reader of the pipe at a time

    def executor(self) -> Executor:
        """The executor to submit to: the pool (started if needed), or :data:`INLINE` (the
        foreign one, if any, is the caller's to use)."""
        if self.max_workers == 0:
            return INLINE
        if self.pool is None or getattr(self.pool, "_broken", False):
            self.discard()
            context = multiprocessing.get_context("spawn")
            reader, writer = context.Pipe(duplex=False)
            self.pool = ProcessPoolExecutor(max_workers=self.max_workers, mp_context=context,
                                            initializer=_init_worker, initargs=(os.getpid(), writer))
            self._starts = (reader, writer)
        return self.pool

    def discard(self) -> None:
        """Drop the pool without waiting for it (a worker died, or was killed)."""
        if self.pool is not None:
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = None
        self._close_starts()

    def close(self) -> None:
        """Stop the worker processes (a later use starts new ones)."""
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None
        self._close_starts()

    def _close_starts(self) -> None:
        with self._lock:
            if self._starts is not None:
                for end in self._starts:
                    end.close()
                self._starts = None

    def _take_starts(self, tokens) -> dict[int, tuple[int, float]]:
        """``{token: (pid, time.time() at its start)}`` for the ``tokens`` whose start the
        pool's workers reported (each is returned once)."""
        with self._lock:
            if self._starts is not None:
                reader = self._starts[0]
                try:
                    while reader.poll():
                        token, pid, start = _START.unpack(reader.recv_bytes())
                        self._started[token] = (pid, start)
                except (EOFError, OSError):  # every writer gone: the pool died
                    pass
            return {t: self._started.pop(t) for t in tokens if t in self._started}

    def __getstate__(self) -> dict:  # travels to other processes without its processes
        return {"max_workers": self.max_workers}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["max_workers"])


def run_tasks(tasks: Sequence[Task], executor: Executor, callback: Callable[[int, Result], None] | None = None,
              workers: Workers | None = None, timeout: float | None = None) -> list[Result]:
    r"""Run every task on ``executor`` and return their results in order.

    Args:
        tasks: The runs.
        executor: Where to run them (e.g. ``workers.executor()``, or a Dask client's executor).
        callback: Called as ``callback(i, result)`` as soon as task ``i`` finishes (in
            completion order).
        workers: The env's own workers behind ``executor``, if it is theirs: a pool whose
            worker died is discarded, so the next call starts a new one.
        timeout: The most seconds (wall clock, a positive finite number) one simulation may
            run, or None (the default) for no limit, and none of the timing below. It needs
            worker processes: with the inline executor (``max_workers=0``) a run cannot be
            stopped, and ``timeout`` is a ValueError.

            *On the env's own workers* (``executor`` is ``workers.pool``) a run is timed from
            the moment it starts in its worker (the worker reports it), so a task waiting for
            a free worker, in a batch bigger than the pool, never times out for the wait. A
            run that exceeds the limit is stopped: its worker process is killed, which breaks
            the pool (a ``ProcessPoolExecutor`` worker cannot be cancelled); the pool is
            discarded and the tasks it left unfinished, other than the timed-out ones, run
            again on a new pool (timed afresh from their new start), so only the decisions
            that exceeded the limit are lost. The next call uses the new pool.

            *On any other executor* (a Dask client's ``get_executor()``, a pool of your own)
            the limit is best effort, as ``Future.result(timeout=...)``: it counts from the
            submission of the batch (waiting in the executor's queue included, so give a batch
            bigger than the cluster the time to queue), and a task unfinished by then is
            abandoned, not stopped: its future is cancelled, which stops it only if it has not
            started (Dask releases it), and its worker may go on running it.

    Raises:
        SimulationError: SWMM failed or a worker died, for the lowest failed row, once every
            task is collected; ``row`` and ``settings`` name it, ``completed`` maps the rows
            that finished to their values.
        SimulationTimeout: The same, when the lowest failed row exceeded ``timeout``
            (``seconds`` is the limit).
        ValueError: ``timeout`` is not a positive finite number or None, or is given with the
            inline executor.
    """
    batch = _Batch(tasks, callback)
    if timeout is not None:
        timeout = _checked_timeout(timeout, executor)
        if workers is not None and executor is workers.pool:
            batch.run_on_workers(workers, timeout)
        else:
            batch.run_on_executor(executor, timeout)
        return batch.finish(workers)
    futures = {executor.submit(run, task): i for i, task in enumerate(tasks)}
    for future in as_completed(futures):
        batch.collect(future, futures[future])
    return batch.finish(workers)


def check_timeout(timeout: Any, max_workers: int, foreign: Executor | None = None) -> float | None:
    """``timeout`` as seconds (None: no limit) for an env of ``max_workers`` processes (or one
    that runs on ``foreign``), checked before any simulation: a ValueError as :func:`run_tasks` gives."""
    inline = foreign is None and max_workers == 0
    return None if timeout is None else _checked_timeout(timeout, INLINE if inline else None)


def as_executor(executor: Any) -> Executor | None:
    """``executor`` as a ``concurrent.futures.Executor``: itself, a Dask client's
    ``get_executor()``, or None for None; anything else is a TypeError."""
    if executor is None or isinstance(executor, Executor):
        return executor
    if callable(getattr(executor, "get_executor", None)):  # a dask.distributed.Client
        return executor.get_executor()
    raise TypeError(f"executor must be a concurrent.futures.Executor or a Dask client, got {type(executor).__name__}")


def _checked_timeout(timeout: Any, executor: Executor | None) -> float:
    if isinstance(timeout, bool) or not isinstance(timeout, numbers.Real) or not (0 < timeout < math.inf):
        raise ValueError(f"timeout must be a positive finite number of seconds, or None for no limit; got {timeout!r}")
    if isinstance(executor, InlineExecutor):
        raise ValueError(f"timeout={timeout!r} needs worker processes: a simulation running inline, in this process "
                         "(max_workers=0), cannot be stopped; use max_workers >= 1, or timeout=None")
    return float(timeout)


def _decision(task: Task) -> str:
    """The decision of a task, for a message: its settings, or its policy's parameters."""
    if task.policy is None or not task.params:
        return str(task.settings)
    params = f"policy parameters {[float(p) for p in task.params]}"
    return f"{params} with settings {task.settings}" if task.settings else params


class _Batch:
    """The results of a batch as its tasks finish, and the failures, raised once all are in."""

    def __init__(self, tasks: Sequence[Task], callback):
        self.tasks, self.callback = tasks, callback
        self.results: list[Result | None] = [None] * len(tasks)
        self.completed: dict[int, float | None] = {}
        self.failures: list[tuple[int, SimulationError]] = []
        self.broken = False  # a worker of the env's own pool died

    def collect(self, future: Future, i: int) -> None:
        """Task ``i``'s finished future: its result, or its failure."""
        try:
            self.results[i] = future.result()
        except BrokenProcessPool:
            self.broken = True
            self.failures.append((i, SimulationError(
                f"a worker process died while simulating {self.tasks[i].settings}; "
                "the pool was discarded and the next call starts a new one")))
        except SimulationError as exc:
            self.failures.append((i, exc))
        except CancelledError:
            self.failures.append((i, SimulationError(
                f"simulating {self.tasks[i].settings} was cancelled by the executor (a Dask scheduler that went "
                "away, or a client closed, cancels every task it holds)")))
        except Exception as exc:  # e.g. a Dask worker lost for good
            self.failures.append((i, SimulationError(
                f"simulating {self.tasks[i].settings} failed: {type(exc).__name__}: {exc}")))
        else:
            self.completed[i] = self.results[i].value
            if self.callback is not None:
                self.callback(i, self.results[i])

    def timed_out(self, i: int, timeout: float, stopped: bool = True) -> None:
        """Task ``i`` exceeded the limit: stopped (the env's own workers) or abandoned (any other executor)."""
        task = self.tasks[i]
        what = (f"ran longer than the timeout of {timeout:g} s and was stopped (its worker process was killed "
                "and replaced)" if stopped else
                f"did not finish within the timeout of {timeout:g} s of the batch's submission and was abandoned "
                "(an executor not the env's own cannot stop it: its worker may still be running it)")
        message = (f"simulating {_decision(task)} {what}; allow more time with the timeout= option "
                   "(on the command line --timeout), or timeout=None for no limit")
        self.failures.append((i, SimulationTimeout(timeout, task.settings, i, message)))

    def finish(self, workers: Workers | None) -> list[Result]:
        """The results in order, or the lowest failed row's error (with ``completed``)."""
        if self.failures:
            if self.broken and workers is not None:
                workers.discard()
            i, exc = min(self.failures, key=lambda f: f[0])
            exc.settings = self.tasks[i].settings
            exc.row = i
            exc.completed = self.completed
            raise exc
        return self.results

    def run_on_workers(self, workers: Workers, timeout: float) -> None:
        """Run the batch on the env's own pool, each run timed from its start in its worker;
        kill an overrunning run's worker and run the rest of the broken pool's tasks again."""
        todo = list(range(len(self.tasks)))
        while todo:
            pool = workers.executor()
            futures, unseen = {}, {}  # future -> row; token -> future whose start is not yet seen
            for i in todo:
                token = next(_TOKENS)
                future = pool.submit(_run_reporting_start, self.tasks[i], token)
                futures[future], unseen[token] = i, future
            submitted = time.monotonic()
            todo, pending, starts, expired = [], set(futures), {}, []
            while pending:
                now, wall = time.monotonic(), time.time()
                for token, (pid, start) in workers._take_starts(list(unseen)).items():
                    # the worker's clock of the start, as this process's monotonic clock
                    starts[unseen.pop(token)] = (pid, max(submitted, now - max(0.0, wall - start)))
                expired = [f for f in pending if f in starts and now >= starts[f][1] + timeout]
                if expired:
                    break
                wake = min((starts[f][1] + timeout for f in pending if f in starts), default=math.inf) - now
                if any(f not in starts for f in pending):
                    wake = min(wake, POLL)
                done, pending = wait(pending, timeout=None if wake == math.inf else max(0.0, wake),
                                     return_when=FIRST_COMPLETED)
                for future in sorted(done, key=futures.get):
                    self.collect(future, futures[future])
            workers._take_starts(list(unseen))  # drop the reports of runs that finished unseen
            if not expired:
                return
            processes = dict(getattr(pool, "_processes", None) or {})
            for future in expired:
                process = processes.get(starts[future][0])
                if process is not None:  # else it exited: the pool is broken already
                    process.kill()
            wait(pending)  # the pool breaks: every unfinished task fails with BrokenProcessPool
            for future in sorted(pending, key=futures.get):
                i = futures[future]
                if future.cancelled() or isinstance(future.exception(), BrokenProcessPool):
                    if future in expired:
                        self.timed_out(i, timeout)
                    else:
                        todo.append(i)  # lost with the pool: again, on the next one
                else:
                    self.collect(future, i)  # it finished, or failed, before the pool broke
            pool.shutdown(wait=True)  # returns once the pool has ended its other processes
            if workers.pool is pool:
                workers.discard()

    def run_on_executor(self, executor: Executor, timeout: float) -> None:
        """Run the batch on a foreign executor; abandon the tasks unfinished ``timeout``
        seconds after the batch's submission (best effort: they cannot be stopped)."""
        futures = {executor.submit(run, task): i for i, task in enumerate(self.tasks)}
        left = set(futures)
        try:
            for future in as_completed(futures, timeout=timeout):
                left.discard(future)
                self.collect(future, futures[future])
        except TimeoutError:
            for future in sorted(left, key=futures.get):
                if future.done():
                    self.collect(future, futures[future])
                else:
                    future.cancel()
                    self.timed_out(futures[future], timeout, stopped=False)
