import pickle

import numpy as np
import pandas as pd
import pytest

from stormbo.control import Schedule
from stormbo.experiments.control import SUMMARY_COLUMNS, PolicyProblem, best_at_budgets, run_experiment
from stormbo.experiments.store import read, rows


def test_a_policy_problem_pickles_and_builds_the_scenario_under_the_policy():
    problem = pickle.loads(pickle.dumps(PolicyProblem("theta", "schedule", (("windows", 3),))))
    with problem(max_workers=0) as env:
        assert isinstance(env.policy, Schedule) and env.policy.windows == 3 and env.dim == 6
        assert env.name == "theta"
    with pytest.raises(ValueError, match="unknown policy 'nope'"):
        PolicyProblem("theta", "nope")()


def test_best_at_budgets_is_the_best_of_the_first_evaluations():
    rng = np.random.default_rng(0)
    evaluations = pd.DataFrame([{"optimizer": o, "seed": s, "evaluation": e, "y": rng.random()}
                                for o in ("bo", "random") for s in range(3) for e in range(1, 6)])
    table = best_at_budgets(evaluations, [2, 5]).set_index(["optimizer", "budget"])
    for o in ("bo", "random"):
        for b in (2, 5):
            best = [min(r.y for r in evaluations.itertuples() if r.optimizer == o and r.seed == s and r.evaluation <= b)
                    for s in range(3)]
            assert table.loc[(o, b), "median"] == np.median(best)
            assert table.loc[(o, b), "mean"] == pytest.approx(np.mean(best), rel=1e-15)
            assert table.loc[(o, b), "std"] == pytest.approx(np.std(best, ddof=1), rel=1e-14)
            assert table.loc[(o, b), "runs"] == 3
    with pytest.raises(ValueError, match="fewer than 6 evaluations"):
        best_at_budgets(evaluations, [6])


def test_the_experiment_runs_resumes_and_extends(tmp_path, dask_client):
    client = dask_client
    out = tmp_path / "control"
    experiments = {"theta": ["static", "depth-rule"]}
    summary = run_experiment(out, experiments, optimizers=["random"], seeds=1, budgets=[1, 2], client=client,
                             progress=False)
    assert list(summary.columns) == SUMMARY_COLUMNS
    assert pd.read_csv(out / "summary.csv").equals(summary)
    assert summary[["policy", "budget"]].values.tolist() == [["static", 1], ["static", 2], ["depth-rule", 1],
                                                           ["depth-rule", 2]]
    key = {"problem": "theta", "policy": "depth-rule", "optimizer": "random", "seed": 0}
    history = rows(read(out), key)  # the experiment's one table holds every run
    assert summary.iloc[3]["median"] == history["y"].min()
    assert history[[f"{v} {p}" for v in "12" for p in ("below", "above", "depth")]].shape[1] == 6  # 3 a valve
    assert not (out / "theta" / "depth-rule" / "runs" / "random-0").exists()  # a finished run lives in the table
    other = pd.DataFrame([["gamma", "static", "bo", 30, 10, 136.7, 150.6, 38.1]], columns=SUMMARY_COLUMNS)
    pd.concat([other, pd.read_csv(out / "summary.csv")]).to_csv(out / "summary.csv", index=False)
    again = run_experiment(out, experiments, optimizers=["random"], seeds=1, budgets=[1, 3], client=client,
                           progress=False)  # extends the runs to 3 simulations, the first 2 read back
    on_disk = pd.read_csv(out / "summary.csv")  # another scenario's rows stay, theta's are replaced
    assert on_disk.iloc[:1].equals(other) and on_disk.iloc[1:].reset_index(drop=True).equals(again)
    longer = rows(read(out), key)
    assert len(longer) == 3 and longer.iloc[:2].drop(columns="seconds").equals(history.drop(columns="seconds"))
    assert again.loc[again["budget"] == 1, "median"].tolist() == summary.loc[summary["budget"] == 1, "median"].tolist()
    one = run_experiment(out, {"theta": ["depth-rule"]}, optimizers=["random"], seeds=2, budgets=[1, 3],
                         client=client, progress=False)  # one policy's seeds extended
    on_disk = pd.read_csv(out / "summary.csv")  # gamma's and theta static's rows stay, depth-rule's are replaced
    assert on_disk.iloc[:3].equals(pd.concat([other, again.iloc[:2]], ignore_index=True))
    assert on_disk.iloc[3:].reset_index(drop=True).equals(one) and one["runs"].tolist() == [2, 2]
