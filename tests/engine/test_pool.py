"""run_tasks' per-simulation timeout, on the real engine: copies of the two-basin network whose
length (simulated days at a fixed 5 s routing step) sets how long a run takes, so a slow run is
slow by construction. Every limit is a multiple of a duration measured in the same test."""

import datetime
import math
import multiprocessing
import pickle
import re
import time
from concurrent.futures import Executor, ProcessPoolExecutor
from pathlib import Path

import pytest

from stormbo.engine.errors import SimulationError, SimulationTimeout
from stormbo.engine.pool import INLINE, Workers, run_tasks
from stormbo.engine.run import Task, run
from tests.engine.test_policy import OBJECTIVE, Feedback
from tests.oracles.hand_loop import TWO_BASINS


def _network(directory: Path, days: float) -> str:
    """The two-basin network run for ``days`` at a fixed 5 s routing step (~0.1 s a day)."""
    end = datetime.datetime(2020, 1, 1) + datetime.timedelta(days=days)
    text = Path(TWO_BASINS).read_text()
    text = re.sub(r"END_DATE\s+\S+", f"END_DATE             {end:%m/%d/%Y}", text)
    text = re.sub(r"END_TIME\s+\S+", f"END_TIME             {end:%H:%M:%S}", text)
    text = re.sub(r"ROUTING_STEP\s+\S+", "ROUTING_STEP         0:00:05", text)
    text = re.sub(r"VARIABLE_STEP\s+\S+", "VARIABLE_STEP        0", text)
    path = directory / f"two_basins_{days:g}d.inp"
    path.write_text(text)
    return str(path)


@pytest.fixture(scope="module")
def nets(tmp_path_factory):
    directory = tmp_path_factory.mktemp("nets")
    return {name: _network(directory, days) for name, days in [("fast", 0.5), ("short", 2), ("slow", 12)]}


@pytest.fixture(scope="module")
def workers():
    workers = Workers(2)
    yield workers
    workers.close()


def _task(inp, orifice, weir=0.25):
    return Task(inp, {"OR1": orifice, "W1": weir}, OBJECTIVE)


def _timed(tasks, workers, timeout, callback=None):
    """run_tasks on the env's own workers: (its results or its error, seconds it took)."""
    t0 = time.perf_counter()
    try:
        out = run_tasks(tasks, workers.executor(), callback, workers, timeout=timeout)
    except SimulationError as exc:
        out = exc
    return out, time.perf_counter() - t0


def test_a_slow_run_is_stopped_at_its_timeout(nets, workers):
    slow = _task(nets["slow"], 0.5)
    run_tasks([_task(nets["fast"], 0.1)] * 2, workers.executor(), workers=workers)  # both workers up
    (result,), untimed = _timed([slow], workers, None)
    timeout = untimed / 10
    error, timed = _timed([slow], workers, timeout)
    assert isinstance(error, SimulationTimeout)
    assert timed < untimed / 2  # stopped at its limit, long before the run would have finished
    assert error.seconds == timeout and error.settings == slow.settings and error.row == 0
    assert error.completed == {}
    message = str(error)
    assert str(slow.settings) in message and f"timeout of {timeout:g} s" in message
    assert "timeout=" in message and "--timeout" in message
    assert result.value is not None and result.seconds < untimed  # timeout=None ran it to its end


def test_a_batch_keeps_the_runs_that_finished_and_the_workers_are_replaced(nets, workers):
    fast = [_task(nets["fast"], x) for x in (0.1, 0.4, 0.7)]
    slow = Task(nets["slow"], {}, OBJECTIVE, policy=Feedback(), params=(0.2, 0.5, 0.3), control_step=600.0)
    tasks = [fast[0], slow, fast[1], fast[2]]
    reference, _ = _timed(fast, workers, None)
    timeout = 6 * max(r.seconds for r in reference)  # a fast run takes 1/6 of it, the slow one ~3x it
    old = list(workers.pool._processes.values())
    seen = []
    error, _ = _timed(tasks, workers, timeout, callback=lambda i, result: seen.append(i))
    assert isinstance(error, SimulationTimeout) and error.row == 1
    assert "simulating policy parameters [0.2, 0.5, 0.3] ran longer than the timeout" in str(error)
    assert error.completed == {0: reference[0].value, 2: reference[1].value, 3: reference[2].value}
    assert sorted(seen) == [0, 2, 3]
    assert workers.pool is None and not any(p.is_alive() for p in old)  # killed, the pool discarded
    again, _ = _timed(fast, workers, timeout)  # the same Workers, on a new pool
    assert [r.value for r in again] == [r.value for r in reference]
    assert not set(workers.pool._processes) & {p.pid for p in old}


def test_runs_lost_with_the_killed_pool_run_again(nets, workers):
    """Two short runs one after the other in one worker while the slow one runs in the other:
    the limit (1.5 short runs) is reached during the second short run, which the killed pool
    takes with it; it runs again on the new pool, so only the slow decision is lost."""
    short = [_task(nets["short"], 0.2), _task(nets["short"], 0.8)]
    reference, _ = _timed(short, workers, None)
    timeout = 1.5 * max(r.seconds for r in reference)
    error, _ = _timed([_task(nets["slow"], 0.5), *short], workers, timeout)
    assert isinstance(error, SimulationTimeout) and error.row == 0
    assert error.completed == {1: reference[0].value, 2: reference[1].value}


def test_waiting_for_a_worker_does_not_count(nets, workers):
    """A batch three times the pool: each run is timed from its start in its worker, so the
    last runs, submitted with the first but started after two others, are not timed out."""
    tasks = [_task(nets["short"], x / 5) for x in range(6)]
    reference, untimed = _timed(tasks, workers, None)
    timeout = untimed / 1.3  # the batch takes longer than the limit, each run ~2.3x less
    results, _ = _timed(tasks, workers, timeout)
    assert not isinstance(results, SimulationError), results
    assert [r.value for r in results] == [r.value for r in reference]


def test_no_timeout_is_todays_path(nets, workers):
    tasks = [_task(nets["fast"], x) for x in (0.0, 0.3, 1.0)]
    submitted = []

    class Recording(Executor):
        def submit(self, fn, /, *args, **kwargs):
            submitted.append(fn)
            return INLINE.submit(fn, *args, **kwargs)

    inline = run_tasks(tasks, Recording())
    assert submitted == [run] * 3  # the simulation itself, nothing around it
    pooled = run_tasks(tasks, workers.executor(), workers=workers)
    timed = run_tasks(tasks, workers.executor(), workers=workers, timeout=60.0)
    assert [r.value for r in inline] == [r.value for r in pooled] == [r.value for r in timed] \
        == [run(t).value for t in tasks]


def test_a_foreign_executor_abandons_a_late_run(nets):
    """Best effort, from the batch's submission: the run is not stopped, the fast one queued
    behind it in a one-worker pool of the caller's times out too."""
    tasks = [_task(nets["short"], 0.5), _task(nets["fast"], 0.5)]
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        pool.submit(int).result()  # the worker up
        (reference,) = run_tasks(tasks[:1], pool)
        t0 = time.perf_counter()
        with pytest.raises(SimulationTimeout, match="abandoned") as info:
            run_tasks(tasks, pool, timeout=reference.seconds / 4)
        assert time.perf_counter() - t0 < reference.seconds / 1.5
        assert info.value.row == 0 and info.value.completed == {}


@pytest.mark.parametrize("bad", [0, -1.0, math.nan, math.inf, "5", True])
def test_a_bad_timeout_is_refused(nets, bad):
    ran = []
    with pytest.raises(ValueError, match="timeout must be a positive finite number"):
        run_tasks([_task(nets["fast"], 0.5)], INLINE, lambda i, r: ran.append(i), timeout=bad)
    assert ran == []


def test_a_timeout_needs_worker_processes(nets):
    inline = Workers(0)
    with pytest.raises(ValueError, match=r"timeout=1\.0 needs worker processes.*max_workers=0"):
        run_tasks([_task(nets["fast"], 0.5)], inline.executor(), workers=inline, timeout=1.0)
    assert inline.pool is None


def test_the_timeout_error_pickles():
    error = SimulationTimeout(2.5, {"OR1": 0.5}, 3)
    copy = pickle.loads(pickle.dumps(error))
    assert isinstance(copy, SimulationTimeout) and isinstance(copy, SimulationError)
    assert (copy.seconds, copy.settings, copy.row, str(copy)) == (2.5, {"OR1": 0.5}, 3, str(error))
    assert "{'OR1': 0.5}" in str(error) and "2.5 s" in str(error) and "--timeout" in str(error)


class _Client:
    """What a Dask client offers here: ``get_executor()``."""

    def __init__(self, executor):
        self.executor = executor

    def get_executor(self):
        return self.executor


def test_an_executor_or_a_client_is_where_the_env_simulates():
    from concurrent.futures import ThreadPoolExecutor

    from stormbo.engine.pool import as_executor

    with ThreadPoolExecutor(1) as pool:
        assert as_executor(None) is None and as_executor(pool) is pool
        assert as_executor(_Client(pool)) is pool
        workers = Workers(2, pool)
        assert workers.foreign is pool and workers.pool is None  # no process pool of its own started
        copy = pickle.loads(pickle.dumps(workers))  # to another process: without the caller's executor
        assert copy.foreign is None and copy.max_workers == 2
    with pytest.raises(TypeError, match="executor must be a concurrent.futures.Executor or a Dask client, got int"):
        as_executor(4)


def test_a_cancelled_task_is_a_simulation_error_that_says_so():
    class Cancelling(Executor):
        def submit(self, fn, /, *args, **kwargs):
            from concurrent.futures import Future

            future = Future()
            future.cancel()  # what a Dask scheduler that went away does to every task
            future.set_running_or_notify_cancel()  # and tells its waiters, as an executor does
            return future

    with pytest.raises(SimulationError, match="cancelled by the executor .*scheduler that went away") as info:
        run_tasks([Task(TWO_BASINS)], Cancelling())
    assert info.value.completed == {}
