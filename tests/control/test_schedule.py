import pickle

import numpy as np
import pandas as pd
import pytest

from stormbo.control import Schedule
from stormbo.engine.inp import resolve_inp
from stormbo.envs import SWMMEnv
from stormbo.scenarios import Theta
from tests.oracles.hand_loop import hand_loop, settings_per_step

THETA = resolve_inp("pystorms:theta")
READS = [("link", "8", "flow"), ("node", "P1", "flooding"), ("node", "P2", "flooding")]
DURATION = (3 * 24 + 6) * 3600.0  # theta's .inp: 02/25/2018 00:00 to 02/28/2018 06:00


def theta_objective(series):
    q, f1, f2 = (np.array(series[r]) for r in READS)
    return 10.0 * np.maximum(q - 0.5, 0.0).sum() + 1e6 * ((f1 > 0).sum() + (f2 > 0).sum())


@pytest.fixture(scope="module")
def theta():
    return Theta(max_workers=0)


def test_schedule_equals_a_hand_loop(theta):
    k = 4
    env = SWMMEnv("pystorms:theta", theta.objective, policy=Schedule(["1", "2"], windows=k), control_step=900.0,
                  max_workers=0)
    assert env.dim == 8 and env.controls == ("1", "2")
    x = np.array([0.2, 0.9, 1.0, 0.3, 0.5, 0.5, 0.05, 1.0])

    def rule(t, state):  # window w = how many of the k - 1 inner boundaries t has reached
        w = sum(t >= j * DURATION / k for j in range(1, k))
        return x[2 * w:2 * w + 2]

    series, acts = hand_loop(THETA, ["1", "2"], rule, 900.0, READS)
    assert env.values(x)[0] == pytest.approx(theta_objective(series), rel=1e-13, abs=0)
    frame = env.simulate(x)
    expected = np.array(settings_per_step(acts, len(frame)))
    assert np.array_equal(frame[["target 1", "target 2"]].to_numpy(), expected)
    # each window's settings hold from the step after the clock reaches its start (D / 4 is 78 x 900 s)
    changes = np.flatnonzero(np.any(np.diff(expected, axis=0) != 0, axis=1)) + 1
    assert len(changes) == k - 1
    clock = (frame.index - pd.Timestamp("2018-02-25 00:00")).total_seconds().to_numpy()  # after each step
    for j, c in enumerate(changes, start=1):
        assert clock[c - 1] >= j * DURATION / k > clock[c - 2]


def test_one_window_is_static(theta):
    env = SWMMEnv("pystorms:theta", theta.objective, policy=Schedule(["1", "2"], windows=1), control_step=600.0,
                  max_workers=0)
    X = np.array([[0.3, 0.7], [0.1, 1.0]])
    assert np.array_equal(env.values(X), theta.values(X))


@pytest.mark.parametrize("windows", [0, -2, 1.5, True, "3"])
def test_bad_windows(windows):
    with pytest.raises(ValueError, match="windows must be a positive integer"):
        Schedule(["1"], windows=windows)


def test_window_width():
    s = Schedule("O1", windows=3)
    assert s.controls == ("O1",) and s.n_params == 3 and s.observe == ()
    copy = pickle.loads(pickle.dumps(s))
    assert repr(copy) == repr(s) == "Schedule(['O1'], windows=3)"
