"""The risk experiment: each approach's run kept in the experiment's table, its decision under
every storm in ``truth.csv``, resumed (and skipped when done) from those two alone."""

import numpy as np
import pandas as pd

from stormbo.experiments import risk
from stormbo.experiments.store import read


def test_runs_land_in_the_table_and_truth_and_a_second_call_runs_nothing(tmp_path, monkeypatch):
    out = tmp_path / "risk"
    truth = risk.run("theta", [0], ["risk-bo"], budget=6, out=out)
    assert len(truth) == 1 and not (out / "theta" / "risk-bo-0").exists()  # a finished run lives in the table
    row = truth.iloc[0]
    outcomes = row[[f"storm_{k:02d}" for k in range(int(row["n_storms"]))]].to_numpy(dtype=float)
    worst = np.sort(outcomes)[::-1][: int(np.ceil(0.1 * len(outcomes) - 1e-9))]  # CVaR_0.9 of 20 storms: the worst 2
    assert abs(row["cvar"] - worst.mean()) <= 1e-12 * worst.mean()
    experiment = read(out)
    (record,) = experiment.runs
    assert record["key"] == {"problem": "uncertain-theta", "approach": "risk-bo", "optimizer": "risk-bo", "seed": 0}
    assert record["decision"] == ["1", "storm"] and len(experiment.frame) == 6
    assert row["1"] == record["result"]["recommended_x"][0]
    monkeypatch.setattr(risk, "run_one", lambda *args, **kwargs: (_ for _ in ()).throw(AssertionError("ran")))
    again = risk.run("theta", [0], ["risk-bo"], budget=6, out=out)
    assert again.equals(pd.read_csv(out / risk.TRUTH)) and len(again) == 1
