import functools
import signal
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from stormbo.envs import SWMMEnv
from stormbo.experiments import compare
from stormbo.optim import GeneticAlgorithm, RandomSearch
from stormbo.scenarios import Theta

THETA_TOML = (Path(__file__).resolve().parents[2] / "examples" / "theta.toml").read_text()


def keys_once(evaluations, optimizers, seeds, budget):
    assert len(evaluations) == len(optimizers) * len(seeds) * budget
    assert not evaluations.duplicated(["optimizer", "seed", "evaluation"]).any()
    counts = evaluations.groupby(["optimizer", "seed"])["evaluation"].apply(sorted)
    assert all(c == list(range(1, budget + 1)) for c in counts)


def test_the_tables_are_written_and_finished_runs_skipped(tmp_path, dask_client):
    evaluations, summary = compare("theta", ["bo", "random"], seeds=2, budget=5, client=dask_client, out=tmp_path)
    keys_once(evaluations, ["bo", "random"], [0, 1], 5)
    assert list(evaluations.columns[:5]) == ["optimizer", "seed", "evaluation", "y", "best_so_far"]
    assert {"1", "2", "seconds", "flooding_outside"} <= set(evaluations.columns)  # theta's valves by link id
    assert summary["optimizer"].tolist() == ["bo", "random"]
    for name in ("evaluations.csv.gz", "runs.json", "summary.csv", "summary.md", "convergence.png"):
        assert (tmp_path / name).stat().st_size > 0
    again, _ = compare("theta", ["bo", "random"], seeds=2, budget=5, client=dask_client, out=tmp_path)
    assert again.attrs["runs_submitted"] == 0 and again.attrs["runs_skipped"] == 4
    assert again.drop(columns="seconds").equals(evaluations.drop(columns="seconds"))
    # a saved run of other settings (another default, other options) is never read back as finished
    before = {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").rglob("*")}
    with pytest.raises(ValueError, match="bo-0 holds a run of other settings than asked") as error:
        compare("theta", ["bo"], seeds=2, budget=5, workers=2, out=tmp_path, options={"bo": {"q": 2}})
    assert "'q': (1, 2)" in str(error.value)
    with pytest.raises(ValueError, match="random-0 holds a run of budget 5, more than the 4 asked"):
        compare("theta", ["random"], seeds=2, budget=4, workers=2, out=tmp_path)
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").rglob("*")} == before  # nothing ran


def test_bad_arguments_fail_before_any_cluster():
    with pytest.raises(ValueError, match="unknown optimizers"):
        compare("theta", ["bo", "nope"], seeds=1, budget=3)
    with pytest.raises(ValueError, match="unknown scenario 'nope'"):
        compare("nope", ["bo"], seeds=1, budget=3)
    with pytest.raises(ValueError, match="seeds must be distinct"):
        compare("theta", ["bo"], seeds=[1, 1], budget=3)
    with pytest.raises(TypeError, match="not an env"):
        compare(Theta(), ["random"], seeds=1, budget=3)  # an env, where a factory is asked for
    with pytest.raises(TypeError, match="returned int, not an SWMMEnv"):
        compare(lambda **options: 3, ["random"], seeds=1, budget=3)


def test_the_library_never_imports_the_command_line(dask_client):
    """Not in a Dask worker that ran the runs (here), nor in the caller: no module of the library
    imports stormbo.cli, lazy imports included (tests/test_imports.py walks them)."""
    evaluations, _ = compare("theta", ["random"], 1, 2, client=dask_client, progress=False)
    assert len(evaluations) == 2 and list(dask_client.run(lambda: "stormbo.cli" in sys.modules).values()) == [False]


@pytest.mark.parametrize("how", ["factory", "problem file"])
def test_a_users_own_problem_by_factory_or_file(how, tmp_path, dask_client):
    if how == "factory":
        problem = functools.partial(SWMMEnv, "pystorms:theta", controls=["1", "2"], objective=Theta().objective,
                                    name="theta-file")
    else:
        problem = tmp_path / "theta.toml"
        problem.write_text(THETA_TOML)
    evaluations, summary = compare(problem, ["random"], seeds=[0, 3], budget=3, client=dask_client,
                                   out=tmp_path / "out")
    assert evaluations.attrs["name"] == "theta-file"
    assert (tmp_path / "out" / "summary.md").read_text().startswith("### theta-file: best performance after 3")
    with Theta(max_workers=0) as env:  # the same network and objective, in this process, without Dask
        for seed in (0, 3):
            fresh = RandomSearch(env, budget=3, seed=seed).run().history.drop(columns="seconds")
            got = evaluations[evaluations["seed"] == seed].drop(columns=["optimizer", "seed", "seconds"])
            assert got.reset_index(drop=True).equals(fresh)


def test_an_external_scheduler_and_workers(dask_processes, tmp_path):
    address, _ = dask_processes
    evaluations, summary = compare("theta", ["ga", "random"], seeds=3, budget=6, client=address, out=tmp_path)
    keys_once(evaluations, ["ga", "random"], [0, 1, 2], 6)
    assert set(summary["optimizer"]) == {"ga", "random"}


def test_a_killed_worker_is_retried_and_resumes(dask_processes, tmp_path):
    address, workers = dask_processes
    out = tmp_path / "out"
    results = {}

    def run():
        results["frames"] = compare("theta", ["ga"], seeds=[0, 1, 2, 3], budget=20, client=address, out=out,
                                    progress=False)

    thread = threading.Thread(target=run)
    thread.start()
    deadline = time.time() + 120
    while time.time() < deadline:  # wait until both workers are some way into a run
        logs = list((out / "runs").glob("*/evaluations.csv")) if (out / "runs").exists() else []
        if sum(len(p.read_text().splitlines()) > 6 for p in logs) >= 2:
            break
        time.sleep(0.05)
    workers[0].send_signal(signal.SIGKILL)
    thread.join(timeout=300)
    assert not thread.is_alive()
    evaluations, _ = results["frames"]
    keys_once(evaluations, ["ga"], [0, 1, 2, 3], 20)
    # Every evaluation was simulated and persisted once: each run's log holds 20 rows, and the
    # retried run simulated only what its log did not hold (a restart from scratch would
    # simulate all 20 again, 80 in all).
    for run_dir in (out / "runs").iterdir():
        log = pd.read_csv(run_dir / "evaluations.csv")
        assert sorted(log["evaluation"]) == list(range(1, 21))
    simulated = evaluations.attrs["simulated"]
    assert sorted(simulated) == ["ga-0", "ga-1", "ga-2", "ga-3"]
    resumed = {run: 20 - n for run, n in simulated.items() if n < 20}
    assert len(resumed) == 1 and min(resumed.values()) >= 6, simulated
    with Theta(max_workers=0) as env:  # a retried run resumed into the uninterrupted history
        fresh = GeneticAlgorithm(env, budget=20, seed=0).run().history
    got = evaluations[evaluations["seed"] == 0].drop(columns=["optimizer", "seed"]).reset_index(drop=True)
    assert got.drop(columns="seconds").equals(fresh.drop(columns="seconds"))


def test_an_embedded_cluster_without_workers_is_an_error_not_a_hang(monkeypatch, tmp_path):
    """All workers gone (here: the cluster scaled to none mid-task): compare's wait stops
    with an error naming where the finished runs are, instead of waiting for ever."""
    from distributed import Client, LocalCluster

    from stormbo.experiments import compare as compare_module

    module = sys.modules[compare_module.__module__]
    monkeypatch.setattr(module, "NO_WORKER_SECONDS", 2.0)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        future = client.submit(time.sleep, 60, pure=False)
        cluster.scale(0)
        t0 = time.monotonic()
        with pytest.raises(RuntimeError, match="no worker for 2 s with 1 runs unfinished.*runs"):
            list(module._completed(client, {future: ("random", 0)}, watch=True, root=tmp_path, poll=0.5))
        assert time.monotonic() - t0 < 30


def test_a_checkout_of_the_table_alone_reads_back_and_extends_its_runs(tmp_path, dask_client):
    """A fresh clone holds an experiment's table only (``evaluations.csv.gz``, ``runs.json``):
    its finished runs are read back, nothing simulated; asked for a larger budget, they resume
    from the table, and the result is the straight run of that budget (random search: the
    same stream; BO: its initial design of 5 at both budgets)."""
    first, _ = compare("theta", ["random", "bo"], seeds=1, budget=6, client=dask_client, out=tmp_path / "a", progress=False)
    assert not any((tmp_path / "a" / "runs").iterdir())  # finished runs live in the table only
    clone = tmp_path / "clone"
    clone.mkdir()
    for name in ("evaluations.csv.gz", "runs.json"):
        (clone / name).write_bytes((tmp_path / "a" / name).read_bytes())
    back, _ = compare("theta", ["random", "bo"], seeds=1, budget=6, client=dask_client, out=clone, progress=False)
    assert back.attrs["runs_submitted"] == 0
    assert back.drop(columns="seconds").equals(first.drop(columns="seconds"))
    longer, _ = compare("theta", ["random", "bo"], seeds=1, budget=8, client=dask_client, out=clone, progress=False)
    assert longer.attrs["simulated"] == {"random-0": 2, "bo-0": 2}
    straight, _ = compare("theta", ["random", "bo"], seeds=1, budget=8, client=dask_client, out=tmp_path / "b", progress=False)
    assert longer.drop(columns="seconds").equals(straight.drop(columns="seconds"))
