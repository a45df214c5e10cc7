"""The evaluations log: a log written before the decision's columns were named, and before
``flooding_outside`` was kept, resumes to the history of a straight run."""

import pandas as pd

from stormbo.optim import RandomSearch
from stormbo.scenarios import Theta


def test_a_log_of_the_earlier_columns_resumes_to_the_straight_run(tmp_path):
    with Theta(max_workers=0) as env:
        straight = RandomSearch(env, budget=4, seed=3, progress=False).run().history
        RandomSearch(env, budget=2, seed=3, out=tmp_path, progress=False).run()
        log = pd.read_csv(tmp_path / "evaluations.csv", dtype=str)  # strings: the values exactly as written
        assert list(log.columns[3:5]) == ["1", "2"] and log.columns[-1] == "flooding_outside"
        old = log.drop(columns="flooding_outside").rename(columns={"1": "x_0", "2": "x_1"})
        old.to_csv(tmp_path / "evaluations.csv", index=False)  # as an earlier version wrote it
        resumed = RandomSearch(env, budget=4, seed=3, out=tmp_path, resume=True, progress=False).run().history
    assert list(pd.read_csv(tmp_path / "evaluations.csv").columns) == list(log.columns)  # rewritten, then appended
    kept = straight.drop(columns=["seconds", "flooding_outside"])
    assert resumed.drop(columns=["seconds", "flooding_outside"]).equals(kept)
    assert resumed["flooding_outside"].isna().tolist() == [True, True, False, False]  # unknown for the old rows
