from statistics import NormalDist

import numpy as np
import pytest
import torch

from stormbo.optim import BayesianOptimization, RandomSearch
from stormbo.optim.bo import TRANSFORMS, default_n_init
from stormbo.scenarios import Theta
from tests.optim.conftest import same_history

FAST = {"num_restarts": 4, "raw_samples": 64, "progress": False}


def test_algorithm_1_is_reproducible(branin):
    bo = BayesianOptimization(branin, budget=12, seed=3, n_init=5, **FAST)
    a = bo.run()
    b = BayesianOptimization(branin, budget=12, seed=3, n_init=5, **FAST).run()
    assert branin.calls == 24
    assert np.array_equal(a.history[["x_0", "x_1"]].to_numpy()[:5], bo.initial_design())
    assert same_history(a.history, b.history)


def test_bo_beats_random_search_on_branin(branin):
    bo = [BayesianOptimization(branin, budget=14, seed=s, num_restarts=4, raw_samples=128, progress=False).run().best_y
          for s in range(4)]
    rs = [RandomSearch(branin, budget=14, seed=s, progress=False).run().best_y for s in range(4)]
    assert np.median(bo) < np.median(rs)
    assert min(bo) < 0.6  # the global minimum is 0.398


def test_batches_are_distinct_decisions_on_the_heteroscedastic_model(branin):
    def noisy(X):
        return branin(X) + (0.1 + 5 * X[:, :1]) * torch.randn(len(X), 1, generator=gen, dtype=torch.double)

    gen = torch.Generator().manual_seed(0)
    noisy.bounds = branin.bounds
    result = BayesianOptimization(noisy, budget=11, seed=0, q=3, model="mlhgp", acquisition="qlognei",
                                  num_restarts=2, raw_samples=32, mc_samples=64, progress=False).run()
    X = result.history[["x_0", "x_1"]].to_numpy()
    for batch in (X[5:8], X[8:11]):  # a joint batch of q = 3, not one decision three times
        assert len(np.unique(batch.round(6), axis=0)) == 3


def test_thompson_sampling_on_a_noisy_objective_is_reproducible(branin):
    def noisy(X):
        g = torch.Generator().manual_seed(int(1e6 * float(X.sum())) % 2**31)  # noise fixed by the decision
        return branin(X) + 2.0 * torch.randn(len(X), 1, generator=g, dtype=torch.double)

    noisy.bounds = branin.bounds
    runs = [BayesianOptimization(noisy, budget=12, seed=1, q=2, model="mlhgp", acquisition="ts",
                                 model_options={"max_iter": 2}, deduplicate=False, progress=False).run()
            for _ in range(2)]
    assert same_history(runs[0].history, runs[1].history)
    assert runs[0].info["recommendation"]["rule"] == "lowest model mean among evaluated"


def test_the_recommendation_of_a_deterministic_run_is_its_best_evaluation():
    # the case: `stormbo optimize theta --budget 8 --seed 0` recommended its worst evaluation
    with Theta() as env:
        result = BayesianOptimization(env, budget=8, seed=0, progress=False).run()
        y = result.history["y"].to_numpy()
        X = result.history[["1", "2"]].to_numpy()
        again = env.values(X)  # simulated again, serially, in a fresh call
        baseline = env.uncontrolled()
    assert np.array_equal(again, y)  # each history row carries its own decision's performance
    assert np.array_equal(result.recommended_x, X[np.argmin(y)]) and result.best_y == y.min()
    assert result.info["recommendation"] == {"rule": "best evaluated", "evaluation": int(np.argmin(y)) + 1,
                                             "y": float(y.min())}
    assert result.best_y < baseline  # eight simulations improve on the uncontrolled network


def test_recommend_discounts_a_lucky_draw_only_for_a_noisy_objective():
    def unused(X):  # pragma: no cover - recommend() evaluates nothing
        raise AssertionError

    unused.bounds = torch.tensor([[0.0], [1.0]], dtype=torch.double)
    X = np.linspace(0, 1, 21)[:, None]
    y = (X[:, 0] - 0.3) ** 2 + 0.02 * np.random.default_rng(0).standard_normal(21)  # optimum at 0.3
    y[18] = y.min() - 0.05  # a lucky draw at 0.9
    for transform in ("none", "rank"):
        deterministic = BayesianOptimization(unused, budget=30, transform=transform, progress=False)
        assert deterministic.recommend(X, y) == (18, "best evaluated")
        noisy = BayesianOptimization(unused, budget=30, transform=transform, deduplicate=False, progress=False)
        k, rule = noisy.recommend(X, y)
        assert abs(X[k, 0] - 0.3) <= 0.1 and rule == "lowest model mean among evaluated"


def test_log_transform_is_the_bilog_formula():
    y = np.array([-1e9, -3.5, -1e-3, 0.0, 2e-8, 0.5, 1.0, 1088.0, 7.5e8, 9.7e13])
    assert np.allclose(TRANSFORMS["log"](y), np.sign(y) * np.log1p(np.abs(y)), rtol=1e-12, atol=1e-15)
    assert np.array_equal(TRANSFORMS["log"](-y), -TRANSFORMS["log"](y))


def test_rank_transform_is_the_normal_score_of_the_mean_rank():
    y = np.array([5.0, 1e9, 3.0, 3.0, -2.0, 1e3, 3.0, 7.0])
    n = len(y)
    mean_rank = [sum(v < yi for v in y) + (sum(v == yi for v in y) + 1) / 2 for yi in y]  # ties share it
    expected = [NormalDist().inv_cdf((r - 0.5) / n) for r in mean_rank]
    assert np.allclose(TRANSFORMS["rank"](y), expected, rtol=1e-12, atol=1e-12)
    assert TRANSFORMS["rank"](y)[2] == TRANSFORMS["rank"](y)[3] == TRANSFORMS["rank"](y)[6]


@pytest.mark.parametrize("budget, n_init", [(1, 1), (2, 2), (3, 2), (5, 4), (6, 5), (30, 5), (200, 5)])
def test_the_default_initial_design_fits_the_budget(branin, budget, n_init):
    assert default_n_init(budget) == n_init
    assert BayesianOptimization(branin, budget=budget).n_init == n_init


def test_a_budget_of_three_runs_with_the_defaults(branin):
    result = BayesianOptimization(branin, budget=3, seed=0, **FAST).run()
    assert branin.calls == 3 and result.info["iterations"] == 1  # 2 Sobol points, then one acquired


@pytest.mark.parametrize("kwargs, message", [
    ({"model": "rf"}, "model must be one of"),
    ({"transform": "sqrt"}, "transform must be one of"),
    ({"q": 0}, "q must be a positive integer"),
    ({"n_init": 40}, r"n_init \(the initial Sobol design\) must be an integer in \[2, budget=30\], got 40"),
    ({"n_init": 1}, r"n_init .* got 1"),
    ({"n_init": 2.0}, r"n_init .* got 2.0"),
    ({"acquisition": "ucb"}, "acquisition must be one of .*, ts, got 'ucb'"),
    ({"acquisition": "logei", "q": 2}, "logei is analytic"),
    ({"mc_samples": 0}, "mc_samples must be a positive integer or None, got 0"),
    ({"mc_samples": 64.0}, "mc_samples must be a positive integer or None, got 64.0"),
    ({"acquisition_maxiter": 0}, "acquisition_maxiter must be a positive integer or None, got 0"),
])
def test_bad_arguments(branin, kwargs, message):
    with pytest.raises(ValueError, match=message):
        BayesianOptimization(branin, budget=30, **kwargs)


def test_bo_never_repeats_a_decision():
    def plateau(X):  # flat almost everywhere: EI saturates and would propose the same corner
        return (1.0 + 5.0 * torch.relu(0.05 - X[:, :1])).clamp(max=2.0)

    plateau.bounds = torch.tensor([[0.0], [1.0]], dtype=torch.double)
    result = BayesianOptimization(plateau, budget=15, seed=0, num_restarts=2, raw_samples=32, progress=False).run()
    X = result.history["x_0"].to_numpy()
    assert len(np.unique(X)) == 15


def test_initial_x_opens_the_design_and_sobol_completes_it(branin):
    warm = np.array([[0.5, 0.5], [1.0, 1.0]])
    bo = BayesianOptimization(branin, budget=9, seed=2, n_init=5, initial_X=warm, **FAST)
    result = bo.run()
    X = result.history[["x_0", "x_1"]].to_numpy()
    assert np.array_equal(X[:2], warm) and branin.calls == 9
    # the 3 Sobol points that complete the design: the first 3 of the seed's scrambled sequence
    sobol = torch.quasirandom.SobolEngine(2, scramble=True, seed=2).draw(3, dtype=torch.double).numpy()
    assert np.array_equal(X[2:5], sobol)
    assert result.info["iterations"] == 4
    again = BayesianOptimization(branin, budget=9, seed=2, n_init=5, initial_X=warm, **FAST).run()
    assert same_history(result.history, again.history)


def test_an_initial_x_as_large_as_n_init_replaces_the_sobol_design(branin):
    warm = np.array([[0.1, 0.2], [0.9, 0.3], [0.4, 0.8]])
    result = BayesianOptimization(branin, budget=5, seed=0, n_init=2, initial_X=warm, **FAST).run()
    assert np.array_equal(result.history[["x_0", "x_1"]].to_numpy()[:3], warm)
    assert result.info["iterations"] == 2 and branin.calls == 5


def test_dim_scaled_priors_run_reproducibly(branin):
    runs = [BayesianOptimization(branin, budget=9, seed=1, model_options={"priors": "dim-scaled"}, **FAST).run()
            for _ in range(2)]
    assert same_history(runs[0].history, runs[1].history)
    assert runs[0].best_y < 5.0  # global minimum 0.398; the median of 9 uniform draws is ~ 30


def test_a_cap_on_the_acquisitions_iterations_is_in_the_config_only_when_set(branin):
    assert "acquisition_maxiter" not in BayesianOptimization(branin, budget=10).config()  # older runs' configs stay equal
    assert BayesianOptimization(branin, budget=10, acquisition_maxiter=50).config()["acquisition_maxiter"] == 50
