import numpy as np
import pytest
import torch

from stormbo.envs import Theta
from stormbo.optim import BayesianOptimization, RandomSearch
from tests.optim.conftest import same_history


def test_algorithm_1_is_reproducible(branin):
    bo = BayesianOptimization(branin, budget=14, seed=3, n_init=5, num_restarts=4, raw_samples=64)
    a = bo.run()
    b = BayesianOptimization(branin, budget=14, seed=3, n_init=5, num_restarts=4, raw_samples=64).run()
    assert len(a.history) == 14 and branin.calls == 28
    assert np.array_equal(a.history[["x_0", "x_1"]].to_numpy()[:5], bo.initial_design())
    assert same_history(a.history, b.history)
    assert a.info["iterations"] == 9
    assert any(np.array_equal(a.recommended_x, x) for x in a.history[["x_0", "x_1"]].to_numpy())


def test_bo_beats_random_search_on_branin(branin):
    bo = [BayesianOptimization(branin, budget=20, seed=s, num_restarts=4, raw_samples=128).run().best_y
          for s in range(4)]
    rs = [RandomSearch(branin, budget=20, seed=s).run().best_y for s in range(4)]
    assert np.median(bo) < np.median(rs)
    assert min(bo) < 0.6  # the global minimum is 0.398


def test_batches_and_the_heteroscedastic_model(branin):
    def noisy(X):
        return branin(X) + (0.1 + 5 * X[:, :1]) * torch.randn(len(X), 1, generator=gen, dtype=torch.double)

    gen = torch.Generator().manual_seed(0)
    noisy.bounds = branin.bounds
    result = BayesianOptimization(noisy, budget=12, seed=0, q=3, model="mlhgp", acquisition="qlognei",
                                  num_restarts=2, raw_samples=32, mc_samples=64).run()
    assert len(result.history) == 12 and result.info["iterations"] == 3  # 5 initial + 3 + 3 + 1


def test_thompson_sampling_on_a_noisy_objective_is_reproducible(branin):
    def noisy(X):
        g = torch.Generator().manual_seed(int(1e6 * float(X.sum())) % 2**31)  # noise fixed by the decision
        return branin(X) + 2.0 * torch.randn(len(X), 1, generator=g, dtype=torch.double)

    noisy.bounds = branin.bounds
    runs = [BayesianOptimization(noisy, budget=16, seed=1, q=2, model="mlhgp", acquisition="ts",
                                 model_options={"max_iter": 2}, deduplicate=False).run() for _ in range(2)]
    assert same_history(runs[0].history, runs[1].history) and len(runs[0].history) == 16
    X = runs[0].history[["x_0", "x_1"]].to_numpy()
    lower, upper = np.asarray(branin.bounds)
    assert np.isfinite(X).all() and (X >= lower).all() and (X <= upper).all()
    assert runs[0].info["iterations"] == 6  # 4 batches of 2 after the 5 initial, then 1
    assert branin(torch.as_tensor(runs[0].recommended_x).reshape(1, -1)).item() < 20  # median of Branin ~ 30


def test_bo_on_an_env_in_parallel():
    with Theta() as env:
        result = BayesianOptimization(env, budget=7, seed=0, n_init=3, q=2, num_restarts=2, raw_samples=32).run()
    assert len(result.history) == 7 and result.best_y < 1630.35


@pytest.mark.parametrize("kwargs, message", [
    ({"model": "rf"}, "model must be one of"),
    ({"transform": "sqrt"}, "transform must be one of"),
    ({"q": 0}, "q must be a positive integer"),
    ({"n_init": 40}, r"n_init must be an integer in \[2, budget=30\]"),
    ({"acquisition": "ucb"}, "unknown acquisition 'ucb'"),
    ({"acquisition": "logei", "q": 2}, "logei is analytic"),
])
def test_bad_arguments(branin, kwargs, message):
    with pytest.raises(ValueError, match=message):
        BayesianOptimization(branin, budget=30, **kwargs)


def test_bo_never_repeats_a_decision():
    def plateau(X):  # flat almost everywhere: EI saturates and would propose the same corner
        return (1.0 + 5.0 * torch.relu(0.05 - X[:, :1])).clamp(max=2.0)

    plateau.bounds = torch.tensor([[0.0], [1.0]], dtype=torch.double)
    result = BayesianOptimization(plateau, budget=15, seed=0, num_restarts=2, raw_samples=32).run()
    X = result.history["x_0"].to_numpy()
    assert len(np.unique(X)) == 15
