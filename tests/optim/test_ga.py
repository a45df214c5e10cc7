import random

import numpy as np
import pytest
import torch

from stormbo.optim import GeneticAlgorithm
from stormbo.scenarios import Theta
from tests.optim.conftest import same_history


def test_real_ga_is_seeded_and_isolated(branin):
    state = random.getstate()
    a = GeneticAlgorithm(branin, budget=30, seed=2).run()
    assert random.getstate() == state  # DEAP drew from the GA's own Random only
    random.seed(12345)  # whatever else uses `random` does not change the run
    b = GeneticAlgorithm(branin, budget=30, seed=2).run()
    assert same_history(a.history, b.history)
    assert not same_history(a.history, GeneticAlgorithm(branin, budget=30, seed=3).run().history)
    X = a.history[["x_0", "x_1"]].to_numpy()
    assert len(np.unique(X, axis=0)) == 30  # no unchanged clone was simulated twice
    assert a.optimizer == "ga"


def test_real_ga_beats_random_search_on_average(branin):
    from stormbo.optim import RandomSearch

    ga = [GeneticAlgorithm(branin, budget=30, seed=s).run().best_y for s in range(10)]
    rs = [RandomSearch(branin, budget=30, seed=s).run().best_y for s in range(10)]
    assert np.median(ga) < np.median(rs)


def test_paper_preset_keeps_its_flip_bit_defect(branin):
    result = GeneticAlgorithm(branin, budget=30, seed=0, preset="paper").run()
    assert result.optimizer == "ga-paper"
    X = result.history[["x_0", "x_1"]].to_numpy()
    initial = X[:10]
    assert not np.isin(initial, [0.0, 1.0]).any()
    assert np.isin(X[10:], [0.0, 1.0]).any()  # mutFlipBit turned settings into 0 or 1
    assert len(np.unique(X, axis=0)) < 30  # and it simulates repeats: one of its kept defects


def test_paper_preset_needs_unit_bounds(branin):
    def wide(X):  # pragma: no cover - refused before any evaluation
        return branin(X)

    wide.bounds = torch.tensor([[0.0, 0.0], [2.0, 1.0]], dtype=torch.double)
    with pytest.raises(ValueError, match=r"the paper's GA needs bounds \[0, 1\]"):
        GeneticAlgorithm(wide, budget=10, preset="paper")
    GeneticAlgorithm(wide, budget=10)  # the real GA takes any bounds


def test_real_ga_stays_inside_bounds_that_are_not_the_unit_cube(branin):
    def shifted(X):
        return branin((X + 3.0) / 5.0)

    shifted.bounds = torch.tensor([[-3.0, -3.0], [2.0, 2.0]], dtype=torch.double)
    for seed in range(3):  # an optimizer outside the bounds would be an error, not a clip
        result = GeneticAlgorithm(shifted, budget=30, seed=seed, progress=False).run()
        assert result.best_y < 10.0  # the median of Branin over its domain is about 30


def test_ga_on_an_env_in_batches():
    with Theta() as env:
        result = GeneticAlgorithm(env, budget=8, seed=0, population=4, progress=False).run()
        X = result.history[["1", "2"]].to_numpy()  # theta's valves, by link id
        again = env.values(X)  # simulated again in one fresh call
        baseline = env.uncontrolled()
    assert np.array_equal(again, result.history["y"].to_numpy())  # rows kept their own performance
    assert result.best_y < baseline


@pytest.mark.parametrize("kwargs, message", [
    ({"preset": "fast"}, "preset must be one of"),
    ({"population": 1}, "population must be an integer >= 2, got 1"),
    ({"preset": "paper", "eta_mutation": 3.0}, r"preset 'paper' has no eta_mutation \(options of preset 'real'\)"),
])
def test_bad_arguments(branin, kwargs, message):
    with pytest.raises(ValueError, match=message):
        GeneticAlgorithm(branin, budget=10, **kwargs)
    with pytest.raises(TypeError, match="unexpected keyword argument 'eta'"):
        GeneticAlgorithm(branin, budget=10, eta=3.0)
