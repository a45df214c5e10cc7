import numpy as np
import pandas as pd
import pytest
import torch
from torch.quasirandom import SobolEngine

from stormbo.optim.bo_base import BOBase
from tests.optim.conftest import same_history


class Centroid(BOBase):
    """A toy model-based optimizer on the loop: proposes the centroid of the best q + 1 decisions
    so far, shifted by a draw seeded from the iteration; keeps a log of its calls (the oracle)."""

    name = "centroid"
    accepts_initial_X = True

    def __init__(self, objective, budget=12, seed=0, n_init=None, q=1, **kwargs):
        super().__init__(objective, budget, seed, n_init=n_init, q=q, num_restarts=1, raw_samples=1, **kwargs)
        self.calls = []

    def default_n_init(self):
        return 4 if self.budget > 4 else self.budget

    def propose(self, X, y, q, iteration):
        self.calls.append((len(y), q, iteration))
        best = X[np.argsort(y, kind="stable")[: q + 1]]
        step = self._rng(iteration).uniform(-0.05, 0.05, size=(q, self.dim))
        lower, upper = self.bounds
        return np.clip(best.mean(axis=0) + step, lower, upper)

    def recommendation(self, evaluations):
        k = int(np.argmin(evaluations.y))
        return {"recommended_x": evaluations.X[k].copy(), "recommendation": {"rule": "best", "evaluation": k + 1}}


def test_the_loop_designs_then_proposes_each_batch_from_what_it_has_seen(branin):
    opt = Centroid(branin, budget=11, seed=3, q=3, progress=False)
    result = opt.run()
    X = result.history[["x_0", "x_1"]].to_numpy()
    sobol = SobolEngine(2, scramble=True, seed=3).draw(4, dtype=torch.double).numpy()
    np.testing.assert_array_equal(X[:4], sobol)  # the initial design: n_init Sobol points (unit bounds)
    # then batches of q = 3, the last cut to the budget, each from the evaluations before it
    assert opt.calls == [(4, 3, 0), (7, 3, 1), (10, 1, 2)]
    assert result.info["iterations"] == 3 and result.info["recommendation"]["rule"] == "best"
    assert result.info["seconds_per_iteration"] >= 0.0
    again = Centroid(branin, budget=11, seed=3, q=3, progress=False).run()
    assert same_history(result.history, again.history)  # seeded from (seed, iteration)


def test_a_resumed_run_replays_its_batches_and_proposes_only_the_last_on_disk(branin, tmp_path):
    full = Centroid(branin, budget=10, seed=1, q=2, out=tmp_path / "a", progress=False).run()
    cut = tmp_path / "cut"
    cut.mkdir()
    for name in ("run.json", "environment.json"):
        (cut / name).write_text((tmp_path / "a" / name).read_text())
    log = pd.read_csv(tmp_path / "a" / "evaluations.csv")
    log.iloc[:8].to_csv(cut / "evaluations.csv", index=False)  # killed after 8 of 10
    resumed = Centroid(branin, budget=10, seed=1, q=2, out=cut, resume=True, progress=False)
    assert same_history(resumed.run().history, full.history)
    assert resumed.calls == [(6, 2, 1), (8, 2, 2)]  # the batches at 4-5 replayed from disk, 6-7 proposed again
    assert resumed.last_evaluations.n_simulated == 2


def test_an_initial_design_completes_a_warm_start_and_n_init_is_checked(branin):
    opt = Centroid(branin, budget=6, seed=0, initial_X=[[0.5, 0.5]], progress=False)
    X = opt.run().history[["x_0", "x_1"]].to_numpy()
    np.testing.assert_array_equal(X[0], [0.5, 0.5])
    np.testing.assert_array_equal(X[1:4], SobolEngine(2, scramble=True, seed=0).draw(3, dtype=torch.double).numpy())
    assert opt.calls[0][0] == 4  # the first proposal saw the warm start and the 3 Sobol points
    with pytest.raises(ValueError, match=r"n_init \(the initial Sobol design\) must be an integer in \[2, budget=6\]"):
        Centroid(branin, budget=6, n_init=7)
    assert Centroid(branin, budget=3).n_init == 3  # the default: not held to the bound
