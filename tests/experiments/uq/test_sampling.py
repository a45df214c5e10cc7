import numpy as np
import pytest

from stormbo.experiments.uq import bo_samples, samples_frame, uniform_samples
from stormbo.scenarios import UncertainTheta


@pytest.fixture(scope="module")
def env():
    with UncertainTheta(n_storms=3) as env:
        yield env


@pytest.fixture(scope="module")
def inline():
    with UncertainTheta(n_storms=3, max_workers=0) as env:  # re-simulates one run at a time, no draws
        yield env


def test_uniform_samples_are_the_scenario_under_the_drawn_storms(env, inline):
    X, y, storms = uniform_samples(env, 12, seed=4)
    assert X.shape == (12, 1) and y.shape == (12,) and storms.dtype == np.int64
    assert np.all((0.0 <= X) & (X < 1.0)) and len(np.unique(X)) == 12
    assert set(storms.tolist()) <= {0, 1, 2}
    for x, k, value in zip(X[:, 0], storms, y):
        assert inline.storm_values([[x]], [k])[0] == value
    # the same seed gives the same samples, whatever was drawn before; another seed others
    env(np.array([[0.3]]))
    X2, y2, storms2 = uniform_samples(env, 12, seed=4)
    assert np.array_equal(X2, X) and np.array_equal(y2, y) and np.array_equal(storms2, storms)
    X3, _, _ = uniform_samples(env, 12, seed=5)
    assert not np.any(np.isin(X3, X))
    for bad in (1, 2.5, True):
        with pytest.raises(ValueError, match="n_uniform"):
            uniform_samples(env, bad)


def test_bo_samples_are_its_evaluations_under_the_drawn_storms(env, inline):
    env(np.array([[0.3], [0.6]]))  # draws before the run: bo_samples restarts them from its seed
    X, y, storms, result = bo_samples(env, budget=5, seed=2, n_init=3, model_options={"max_iter": 2},
                                      progress=False)
    assert X.shape == (5, 1) and y.shape == (5,) and storms.shape == (5,)
    assert env.drawn == storms.tolist()
    assert np.array_equal(result.history["y"].to_numpy(), y)
    for x, k, value in zip(X[:, 0], storms, y):
        assert inline.storm_values([[x]], [k])[0] == value


def test_samples_frame():
    frame = samples_frame(np.array([[0.25], [0.5]]), np.array([2, 0]), np.array([1.5, 1.0]))
    assert list(frame.columns) == ["valve", "storm", "y"]
    assert frame.to_dict(orient="list") == {"valve": [0.25, 0.5], "storm": [2, 0], "y": [1.5, 1.0]}
    assert str(frame["storm"].dtype) == "int64"
