import json
import shutil

import numpy as np
import pandas as pd
import pytest
import torch

from stormbo.experiments.store import TABLE, find, merge, pack, read, unpack, write
from stormbo.optim import BayesianOptimization, RandomSearch
from stormbo.scenarios import Theta

FAST = {"num_restarts": 2, "raw_samples": 32, "mc_samples": 64, "n_init": 3, "composite": False, "progress": False}


class Parts:
    """A plain function that is a known sum of named terms (one of them a penalty); it counts
    its evaluations."""

    name = "parts"
    term_names = ("a", "b", "wall")

    def __init__(self):
        self.bounds = torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.double)
        self.calls = 0

    def terms(self, X):
        X = np.asarray(X, dtype=np.float64)
        a = 100.0 * (X[:, 0] - 0.72) ** 2
        b = 10.0 * (X[:, 1] - 0.41) ** 2 + np.sin(7 * X[:, 0])
        return np.column_stack([a, b, 1e3 * (X[:, 1] > 0.8)])

    def __call__(self, X):
        self.calls += len(X)
        return torch.as_tensor(self.terms(np.asarray(X)).sum(1)).unsqueeze(-1)


def same_history(a, b):
    """Bit-for-bit equal histories, but for the wall-time column."""
    return a.drop(columns="seconds").equals(b.drop(columns="seconds"))


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    """An experiment of three runs in ``compare``'s layout (``runs/OPTIMIZER-SEED``), packed."""
    root = tmp_path_factory.mktemp("experiment")
    for seed in (0, 1):
        RandomSearch(Parts(), budget=4, seed=seed, out=root / "runs" / f"random-{seed}", progress=False).run()
    BayesianOptimization(Parts(), budget=5, seed=0, out=root / "runs" / "bo-0", **FAST).run()
    frame, runs = pack(root, decision=["O1", "O2"], keys={"problem": "parts"})
    return root, frame, runs


def test_the_table_has_one_row_per_evaluation_with_the_decision_by_name(experiment):
    root, frame, runs = experiment
    assert list(frame.columns) == ["problem", "optimizer", "seed", "evaluation", "O1", "O2", "term a", "term b",
                                   "term wall", "y", "seconds", "continuity_error", "flooding_outside"]
    assert [r["key"] for r in runs] == [{"problem": "parts", "optimizer": "bo", "seed": 0},
                                        {"problem": "parts", "optimizer": "random", "seed": 0},
                                        {"problem": "parts", "optimizer": "random", "seed": 1}]
    assert frame.groupby(["optimizer", "seed"]).size().to_dict() == {("bo", 0): 5, ("random", 0): 4, ("random", 1): 4}
    for record in runs:  # the table holds the run's log exactly, and its files as plain data
        run_dir = root / record["path"]
        log = pd.read_csv(run_dir / "evaluations.csv").sort_values("evaluation")
        rows = frame[(frame.optimizer == record["key"]["optimizer"]) & (frame.seed == record["key"]["seed"])]
        assert np.array_equal(rows[["O1", "O2"]].to_numpy(), log[["x_0", "x_1"]].to_numpy())
        assert np.array_equal(rows["y"].to_numpy(), log["y"].to_numpy())
        assert np.allclose(rows[["term a", "term b", "term wall"]].sum(axis=1), rows["y"], rtol=1e-12)
        assert record["run"] == json.loads((run_dir / "run.json").read_text())
        assert record["result"] == json.loads((run_dir / "result.json").read_text())
        assert record["terms"] == ["a", "b", "wall"]
        assert record["environment"] == json.loads((run_dir / "environment.json").read_text())


def test_write_then_read_gives_back_the_same_frame_and_the_same_bytes(experiment, tmp_path):
    _, frame, runs = experiment
    write(tmp_path / "a", frame, runs, invocations=[{"command": "test", "simulated": 3, "seconds": 1.5}])
    back = read(tmp_path / "a")
    pd.testing.assert_frame_equal(back.frame, frame, check_exact=True)
    assert back.runs == runs and back.invocations == [{"command": "test", "simulated": 3, "seconds": 1.5}]
    write(tmp_path / "b", back.frame, back.runs, back.invocations)
    for name in (TABLE, "runs.json"):  # no time stamp in the gzip stream: the same table, the same bytes
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_unpack_writes_the_run_as_its_optimizer_did(experiment, tmp_path):
    root, frame, runs = experiment
    write(tmp_path / "store", frame, runs)
    for record in runs:  # q = 1 and random search log in evaluation order: the same bytes
        again = unpack(tmp_path / "store", record["key"], tmp_path / record["path"])
        for name in ("run.json", "evaluations.csv", "environment.json"):
            assert (again / name).read_bytes() == (root / record["path"] / name).read_bytes(), name
        assert not (again / "result.json").exists()
    assert unpack(tmp_path / "store", {"optimizer": "bo"}) == tmp_path / "store" / "runs" / "bo-0"
    with pytest.raises(Exception, match="already holds a run"):
        unpack(tmp_path / "store", {"optimizer": "bo"})


@pytest.mark.parametrize("make, options", [(BayesianOptimization, FAST), (RandomSearch, {"progress": False})],
                         ids=["bo", "random"])
def test_an_unpacked_run_resumes_to_a_larger_budget_as_a_straight_run(tmp_path, make, options):
    make(Parts(), budget=6, seed=3, out=tmp_path / "exp" / "runs" / "a-3", **options).run()
    write(tmp_path / "exp", *pack(tmp_path / "exp"))
    shutil.rmtree(tmp_path / "exp" / "runs")
    run_dir = unpack(tmp_path / "exp", {"seed": 3}, tmp_path / "fresh")
    objective = Parts()
    opt = make(objective, budget=9, seed=3, out=run_dir, resume=True, **options)
    resumed = opt.run()
    assert objective.calls == 3 and opt.last_evaluations.n_simulated == 3  # only what the table did not hold
    straight = make(Parts(), budget=9, seed=3, **options).run()
    assert same_history(resumed.history, straight.history)
    assert np.array_equal(resumed.recommended_x, straight.recommended_x)


def test_a_resumed_run_merged_into_the_table_is_as_if_packed_with_the_others(experiment, tmp_path):
    root, frame, runs = experiment
    write(tmp_path / "store", frame, runs)
    resumed = tmp_path / "work" / "runs" / "bo-0"
    unpack(tmp_path / "store", {"optimizer": "bo"}, resumed)
    BayesianOptimization(Parts(), budget=7, seed=0, out=resumed, resume=True, **FAST).run()  # extended by 2
    merged = merge(read(tmp_path / "store"), pack(tmp_path / "work", keys={"problem": "parts"}, decision=["O1", "O2"]))
    shutil.copytree(root / "runs", tmp_path / "all" / "runs", ignore=shutil.ignore_patterns("bo-0"))
    shutil.copytree(resumed, tmp_path / "all" / "runs" / "bo-0")
    everything = pack(tmp_path / "all", keys={"problem": "parts"}, decision=["O1", "O2"])
    pd.testing.assert_frame_equal(merged[0], everything[0], check_exact=True)
    assert merged[1] == everything[1] and merged[1][0]["run"]["earlier_budgets"] == [5]


def test_an_unfinished_run_packs_without_a_result_and_resumes(tmp_path):
    """A run killed after 4 of its 6 evaluations (its log cut, no result.json)."""
    BayesianOptimization(Parts(), budget=6, seed=1, out=tmp_path / "runs" / "bo-1", **FAST).run()
    log = tmp_path / "runs" / "bo-1" / "evaluations.csv"
    lines = log.read_text().splitlines(keepends=True)
    log.write_text("".join(lines[:5]) + lines[5][:9])  # 4 evaluations and a line cut by the kill
    for name in ("result.json", "history.csv"):
        (tmp_path / "runs" / "bo-1" / name).unlink()
    frame, runs = pack(tmp_path)
    assert runs[0]["result"] is None and frame["evaluation"].tolist() == [1, 2, 3, 4]
    write(tmp_path / "store", frame, runs)
    objective = Parts()
    opt = BayesianOptimization(objective, budget=6, seed=1, out=unpack(tmp_path / "store", {"seed": 1}),
                               resume=True, **FAST)
    resumed = opt.run()
    assert objective.calls == 2
    assert same_history(resumed.history, BayesianOptimization(Parts(), budget=6, seed=1, **FAST).run().history)


def test_a_scenario_run_keeps_its_link_ids_terms_and_continuity_and_resumes(tmp_path):
    with Theta(max_workers=0) as env:
        RandomSearch(env, budget=2, seed=0, out=tmp_path / "runs" / "random-0", progress=False).run()
        frame, runs = pack(tmp_path, decision=list(env.controls))
        write(tmp_path, frame, runs)
        assert list(frame.columns[4:6]) == ["1", "2"] and runs[0]["terms"] == list(env.term_names)
        assert np.isfinite(frame["continuity_error"]).all()
        opt = RandomSearch(env, budget=3, seed=0, out=unpack(tmp_path, {"seed": 0}, tmp_path / "fresh"),
                           resume=True, progress=False)
        resumed = opt.run()
        assert opt.last_evaluations.n_simulated == 1
        straight = RandomSearch(env, budget=3, seed=0, progress=False).run()
    assert same_history(resumed.history, straight.history)


def test_pack_refuses_runs_it_cannot_tell_apart_or_name(experiment, tmp_path):
    root, _, _ = experiment
    with pytest.raises(ValueError, match="the same keys"):
        pack(root, keys={"optimizer": "x", "seed": 0})
    with pytest.raises(ValueError, match="do not name its 2 variables"):
        pack(root, decision=["O1"])
    with pytest.raises(ValueError, match="hit other columns"):
        pack(root, decision=["y", "O2"])
    shutil.copytree(root / "runs" / "bo-0", tmp_path / "runs" / "bo-0")
    history = tmp_path / "runs" / "bo-0" / "history.csv"
    frame = pd.read_csv(history)
    frame.loc[2, "y"] += 1.0
    frame.to_csv(history, index=False)
    with pytest.raises(ValueError, match="disagree"):
        pack(tmp_path)


def test_find_names_what_matches(experiment):
    _, _, runs = experiment
    assert find(runs, {"optimizer": "random", "seed": 1})["path"] == "runs/random-1"
    with pytest.raises(KeyError, match="2 runs match"):
        find(runs, {"optimizer": "random"})
    with pytest.raises(KeyError, match="0 runs match"):
        find(runs, {"optimizer": "ga"})
