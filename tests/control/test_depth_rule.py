import pickle

import numpy as np
import pytest

from stormbo.control import DepthRule
from stormbo.engine.inp import resolve_inp
from stormbo.envs import SWMMEnv
from stormbo.scenarios import Theta
from tests.control.test_schedule import READS, theta_objective
from tests.oracles.hand_loop import hand_loop, settings_per_step, storage_max_depth

THETA = resolve_inp("pystorms:theta")


@pytest.fixture(scope="module")
def theta():
    return Theta(max_workers=0)


def test_depth_rule_equals_a_hand_loop(theta):
    rule = DepthRule(["1", "2"], sensors=["P1", "P2"])
    env = SWMMEnv("pystorms:theta", theta.objective, policy=rule, control_step=300.0, max_workers=0)
    assert env.dim == 6 and rule.observe == (("node", "P1", "depth"), ("node", "P2", "depth"))
    full = [storage_max_depth(THETA, "P1"), storage_max_depth(THETA, "P2")]  # 2 ft each, from the text
    X = np.array([[0.1, 0.8, 0.1, 0.2, 1.0, 0.15], [1.0, 0.15, 0.05, 0.0, 0.4, 0.25]])
    values = env.values(X)
    for x, value in zip(X, values):
        a, b, h = x[0::3], x[1::3], x[2::3]

        def hand(t, state):
            return [a[i] if state[i] < h[i] * full[i] else b[i] for i in range(2)]

        series, acts = hand_loop(THETA, ["1", "2"], hand, 300.0, READS, observe=rule.observe)
        assert value == pytest.approx(theta_objective(series), rel=1e-13, abs=0)
        switched = {tuple(s) for _, _, s in acts}
        assert len(switched) > 1  # the rule did act on the depths
    frame = env.simulate(X[0])
    _, acts = hand_loop(THETA, ["1", "2"], lambda t, s: [x0 if s[i] < h0 * full[i] else y0 for i, (x0, y0, h0) in
                                                          enumerate(X[0].reshape(2, 3))], 300.0, [],
                        observe=rule.observe)
    assert np.array_equal(frame[["target 1", "target 2"]].to_numpy(), np.array(settings_per_step(acts, len(frame))))


def test_equal_openings_are_static(theta):
    """a == b: the threshold never matters, so the rule holds one setting per link."""
    env = SWMMEnv("pystorms:theta", theta.objective, policy=DepthRule(["1", "2"], ["P1", "P2"]), max_workers=0)
    assert env.values([[0.3, 0.3, 0.7, 0.6, 0.6, 0.1]])[0] == theta.values([[0.3, 0.6]])[0]


def test_pickles():
    rule = DepthRule("O1", "1")
    assert rule.n_params == 3 and repr(pickle.loads(pickle.dumps(rule))) == "DepthRule(['O1'], sensors=['1'])"


def test_bad_sensors():
    with pytest.raises(ValueError, match="1 sensors .* 2 controls"):
        DepthRule(["1", "2"], "P1")
    with pytest.raises(ValueError, match="unknown node 'P9'"):
        SWMMEnv("pystorms:theta", Theta(max_workers=0).objective, policy=DepthRule(["1", "2"], ["P1", "P9"]))


TUTORIAL = """
import numpy as np, pystorms
env, done = pystorms.scenarios.theta(), False
while not done:  # the rule of pystorms' theta tutorial: half open above 0.5 ft, closed below
    done = env.step(np.array([0.5 if d > 0.50 else 0.0 for d in env.state()[:2]]))
print(repr(env.performance()))
"""


def test_the_pystorms_tutorial_rule_is_a_depth_rule(theta):
    """pystorms' own theta tutorial controller (its 1125.82), in a subprocess, is the
    DepthRule (a, b, h) = (0, 0.5, 0.5 ft / full depth) acting after every routing step."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", TUTORIAL], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    tutorial = float(out.stdout.strip().splitlines()[-1])
    full = storage_max_depth(THETA, "P1")
    h = 0.5 / full
    env = SWMMEnv("pystorms:theta", theta.objective, policy=DepthRule(["1", "2"], sensors=["P1", "P2"]),
                  control_step=1.0, max_workers=0)  # theta's steps are at least 1 s: the rule acts after each
    value = float(env.values(np.array([[0.0, 0.5, h, 0.0, 0.5, h]]))[0])
    assert value == pytest.approx(tutorial, rel=1e-9)
    assert tutorial < theta.uncontrolled()  # the rule helps (1125.82 against 1630.34, as pystorms 1.0 computes them)
