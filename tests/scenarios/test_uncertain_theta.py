import gc
import math
import os
import tempfile

import numpy as np
import pytest

from stormbo.objectives import Exp, Flooding, FlowExceedance, PerInflow, Reading
from stormbo.scenarios import SCENARIOS, UncertainTheta
from stormbo.scenarios.uncertain_theta import default_storms
from tests.oracles import imports_torch

X11 = np.linspace(0.0, 1.0, 11)[:, None]


@pytest.fixture(scope="module")
def env():
    with UncertainTheta(n_storms=5, seed=3) as e:
        yield e


@pytest.fixture(scope="module")
def grid(env):
    return env.evaluate_storms(X11)


def test_per_inflow_and_exp_terms():
    f, i, q = Reading("node", "P1", "flooding"), Reading("node", "P1", "inflow"), Reading("link", "1", "flow")
    series = {f: np.array([0.0, 0.5, 0.0]), i: np.array([1.0, 2.0, 1.0]), q: np.array([0.5, 1.5, 2.0])}
    flood = PerInflow(Flooding("P1"), "P1")
    exceed = PerInflow(FlowExceedance("1", 1.0), "P1")
    assert flood.value(series) == 0.5 / 4.0 and exceed.value(series) == 1.5 / 4.0
    objective = Exp(flood + exceed)
    assert objective.value(series) == pytest.approx(math.exp(0.5), rel=1e-15)
    assert objective.readings == (f, i, q)
    assert Exp(flood, scale=2.0).value(series) == pytest.approx(2 * math.exp(0.125))
    # a deferred flooding reading of a node that never flooded is an empty series
    assert flood.value({f: np.zeros(0), i: np.ones(3)}) == 0.0
    assert flood.value({f: np.zeros(0), i: np.zeros(3)}) == 0.0
    assert exceed.value({q: np.array([2.0]), i: np.zeros(1)}) == math.inf
    assert "PerInflow(Flooding(node='P1'" in repr(objective)
    with pytest.raises(ValueError):
        Exp(flood, scale=0.0)
    with pytest.raises(TypeError):
        Exp(3.0)


def test_shapes_bounds_and_objective_range(env, grid):
    assert env.dim == 1 and env.controls == ("1",) and env.fixed == {"2": 1.0}
    assert env.n_storms == 5 and env.storms == default_storms(5)
    assert grid.shape == (11, 5) and grid.dtype == np.float64
    assert np.all(grid >= 1.0) and np.all(grid <= math.e**2)
    assert np.any(grid == 1.0)  # somewhere the objective is met exactly
    closed = grid[0]
    assert np.all(closed > 2.0)  # a closed valve floods most of the inflow
    assert "uncertain-theta" in SCENARIOS and SCENARIOS["uncertain-theta"] is UncertainTheta
    with pytest.raises(TypeError, match="depend on its storm"):
        env.terms([[0.5]])  # the base network's terms would describe no storm of the ensemble


def test_evaluate_storms_equals_each_storm_and_draws_are_seeded(env, grid):
    for k in range(env.n_storms):  # three openings of the grid under each storm
        assert np.array_equal(env.storm_values(X11[::5], k), grid[::5, k])
    X = np.array([[0.0], [0.1], [0.2], [0.3], [0.5], [0.8], [1.0]])
    env.reset()
    Y = env(X)
    assert Y.shape == (7, 1)
    storms = env.last_storms.copy()
    rows = [int(np.flatnonzero(np.isclose(X11[:, 0], x))[0]) for x in X[:, 0]]
    assert np.array_equal(Y.squeeze(-1).numpy(), grid[rows, storms])
    env.reset()
    assert np.array_equal(env(X).numpy(), Y.numpy()) and np.array_equal(env.last_storms, storms)
    assert env.drawn == storms.tolist()
    with UncertainTheta(n_storms=5, seed=3, max_workers=0) as same:
        assert np.array_equal(same(X).numpy(), Y.numpy())
    env.reset(4)
    env(X)
    assert not np.array_equal(env.last_storms, storms)  # another seed, other draws
    env.reset(3)


def test_noise_depends_on_the_valve_for_the_default_ensemble():
    with UncertainTheta() as env:
        assert env.n_storms == 20
        Z = env.evaluate_storms([[0.0], [0.05], [0.16], [0.5], [1.0]])
    std = Z.std(axis=1)
    # closed valves flood by storm size, 0.16 holds every storm, wide ones exceed 1 m3/s
    assert std[0] > 5 * std[4] and std[1] > 3 * std[4]
    assert std[2] < std[4] / 5
    assert std[3] > 0 and std[4] > 0
    assert np.all(Z[2] == 1.0)


def test_storm_files_are_private_and_removed(tmp_path):
    env = UncertainTheta(n_storms=3, max_workers=0)
    path = env.storm_inp(2)
    assert os.path.isfile(path) and path.startswith(tempfile.gettempdir())
    assert "site-packages" not in path
    env.close()
    assert not os.path.exists(path)
    value = env.storm_values([[0.3]], 2)  # files come back on use
    assert os.path.isfile(env.storm_inp(2)) and value.shape == (1,)
    path = env.storm_inp(0)
    del env
    gc.collect()
    assert not os.path.exists(os.path.dirname(path))


def test_simulate_and_csv_ensembles(env, grid, tmp_path):
    frame = env.simulate([0.2], storm=4)
    assert frame.attrs["storm"] == 4
    assert frame.attrs["performance"] == grid[2, 4]
    assert {"flow 1", "inflow P1", "depth P1"} <= set(frame.columns)
    path = env.storms.to_csv(tmp_path / "storms.csv")
    with UncertainTheta(storms=path, max_workers=0) as from_csv:
        assert from_csv.storms == env.storms
        assert from_csv.storm_values([[0.2]], 4)[0] == grid[2, 4]


def test_bad_input_is_a_clear_error(env):
    with pytest.raises(ValueError, match="outside the bounds"):
        env([[1.5]])
    with pytest.raises(ValueError, match="columns"):
        env([[0.1, 0.2]])
    with pytest.raises(ValueError, match="storm"):
        env.storm_values([[0.1]], 5)
    with pytest.raises(ValueError, match="storm"):
        env.storm_inp(-1)
    with pytest.raises(ValueError, match="seed"):
        UncertainTheta(seed=-1)
    with pytest.raises(TypeError):
        UncertainTheta(storms=np.ones((2, 3)))
    with pytest.raises(ValueError, match="drain_hours"):
        UncertainTheta(drain_hours=0.0)


def test_simulation_side_stays_torch_free():
    code = (
        "from stormbo.scenarios import UncertainTheta\n"
        "env = UncertainTheta(n_storms=2, max_workers=0)\n"
        "v = env.evaluate_storms([[0.3]])\n"
        "assert v.shape == (1, 2)\n"
        "env.close()"
    )
    assert not imports_torch(code)
