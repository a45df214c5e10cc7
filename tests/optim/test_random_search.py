import numpy as np
import pytest
import torch
from scipy.stats import kstest, uniform

from stormbo.optim import RandomSearch
from tests.optim.conftest import same_history


def test_seeded_whatever_the_batches(branin):
    a = RandomSearch(branin, budget=40, seed=5).run()
    b = RandomSearch(branin, budget=40, seed=5, batch_size=7).run()
    c = RandomSearch(branin, budget=40, seed=6).run()
    assert same_history(a.history, b.history)  # batching does not change the draws
    assert not same_history(a.history, c.history)
    assert np.array_equal(a.recommended_x, a.best_x)


def test_draws_are_uniform_in_the_bounds():
    def box(X):
        return X.sum(-1, keepdim=True)

    box.bounds = torch.tensor([[-2.0, 10.0], [3.0, 10.5]], dtype=torch.double)
    X = RandomSearch(box, budget=400, seed=0, progress=False).run().history[["x_0", "x_1"]].to_numpy()
    for j, (low, high) in enumerate([(-2.0, 3.0), (10.0, 10.5)]):
        assert kstest(X[:, j], uniform(low, high - low).cdf).pvalue > 1e-3  # a uniform sample (a fixed seed)
    assert abs(np.corrcoef(X.T)[0, 1]) < 4 / np.sqrt(400)  # independent coordinates


def test_bad_batch_size(branin):
    with pytest.raises(ValueError, match="batch_size must be a positive integer"):
        RandomSearch(branin, budget=5, batch_size=0)
