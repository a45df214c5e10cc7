import pickle

import numpy as np
import pytest

from stormbo.control import Policy, Static
from stormbo.envs import SWMMEnv
from stormbo.objectives import FinalDepth, Flooding, FlowExceedance
from stormbo.scenarios import Theta
from tests.oracles import imports_torch
from tests.oracles.hand_loop import TWO_BASINS, hand_loop

OBJECTIVE = FlowExceedance("C1", 8.0) + Flooding("SU1", weight=1e3) + FinalDepth("SU2", above=1.0, weight=10.0)


def two_basins_objective(series):
    """OBJECTIVE by hand: cfs above 8 in C1 and 1e3 x SU1's overflow, per step; 10 x SU2's final depth above 1."""
    q = np.array(series[("link", "C1", "flow")])
    f = np.array(series[("node", "SU1", "flooding")])
    d = series[("node", "SU2", "depth")][-1]
    return np.maximum(q - 8.0, 0.0).sum() + 1e3 * f.sum() + (10.0 * d if d > 1.0 else 0.0)


READS = [("link", "C1", "flow"), ("node", "SU1", "flooding"), ("node", "SU2", "depth")]


class Feedback(Policy):
    """A user's rule: OR1 opens with SU1's depth, W1 stays shut for the first p[2] x 4 h, then
    opens fully when the pipe runs below p[1] x 20 cfs."""

    def __init__(self):
        self.controls = ("OR1", "W1")
        self.observe = (("node", "SU1", "depth"), ("link", "C1", "flow"))
        self.n_params = 3

    def act(self, params, t, state):
        orifice = min(1.0, params[0] + state[0] / 10.0)
        weir = 0.0 if t < params[2] * 4 * 3600 else (1.0 if state[1] < 20.0 * params[1] else 0.3)
        return [orifice, weir]


def feedback_rule(p):
    def rule(t, state):
        orifice = min(1.0, p[0] + state[0] / 10.0)
        weir = 0.0 if t < p[2] * 4 * 3600 else (1.0 if state[1] < 20.0 * p[1] else 0.3)
        return [orifice, weir]

    return rule


@pytest.fixture(scope="module")
def feedback():
    with SWMMEnv(TWO_BASINS, OBJECTIVE, policy=Feedback(), control_step=600.0, max_workers=0) as env:
        yield env


def test_user_policy_equals_a_hand_loop(feedback):
    assert feedback.dim == 3 and feedback.controls == ("OR1", "W1")
    assert feedback.bounds.tolist() == [[0.0] * 3, [1.0] * 3]
    X = np.array([[0.2, 0.5, 0.3], [0.0, 0.9, 0.6], [0.6, 0.1, 0.05]])
    values = feedback.values(X)
    for x, value in zip(X, values):
        series, acts = hand_loop(TWO_BASINS, ["OR1", "W1"], feedback_rule(x), 600.0, READS,
                                 observe=Feedback().observe)
        assert value == pytest.approx(two_basins_objective(series), rel=1e-13, abs=0)  # summation order aside
        assert len(acts) > 40  # 12 h at one act every 10 min or a little more
    assert len(set(values.tolist())) == 3


def test_uncontrolled_and_process_pool(feedback):
    with SWMMEnv(TWO_BASINS, ["OR1", "W1"], OBJECTIVE, max_workers=0) as static:
        assert feedback.uncontrolled() == static.uncontrolled()
    X = np.array([[0.2, 0.5, 0.3], [0.7, 0.2, 0.9]])
    with SWMMEnv(TWO_BASINS, OBJECTIVE, policy=Feedback(), control_step=600.0, max_workers=2) as pooled:
        assert np.array_equal(pooled.values(X), feedback.values(X))  # pickled to spawned workers: the same


class Constant(Policy):
    def __init__(self, controls, settings):
        self.controls, self.observe, self.n_params = tuple(controls), (), 0
        self.settings = list(settings)

    def act(self, params, t, state):
        return self.settings


def test_static_equals_controls_and_a_hand_loop():
    theta = Theta(max_workers=0)
    static = SWMMEnv("pystorms:theta", theta.objective, policy=Static(["1", "2"]), max_workers=0)
    X = np.array([[0.3, 0.7], [1.0, 0.05], [0.45, 0.45]])
    values = theta.values(X)
    assert np.array_equal(static.values(X), values)
    assert static.held and static.simulate(X[0]).equals(theta.simulate(X[0]))  # no target columns: as today
    from stormbo.engine.inp import resolve_inp

    reads = [("link", "8", "flow"), ("node", "P1", "flooding"), ("node", "P2", "flooding")]
    for x, value in zip(X, values):
        series, acts = hand_loop(resolve_inp("pystorms:theta"), ["1", "2"], lambda t, s: x, 1e12, reads)
        q, f1, f2 = (np.array(series[r]) for r in reads)
        assert len(acts) == 1
        assert value == 10.0 * np.maximum(q - 0.5, 0.0).sum() + 1e6 * ((f1 > 0).sum() + (f2 > 0).sum())
    # the same settings set again at every control step: the same run as holding them
    again = SWMMEnv("pystorms:theta", theta.objective, policy=Constant(["1", "2"], X[0]), control_step=300.0,
                    max_workers=0)
    assert again.values(np.zeros((1, 0)))[0] == values[0]


def test_bad_construction_before_any_run():
    with pytest.raises(ValueError, match="not both"):
        SWMMEnv(TWO_BASINS, ["OR1"], OBJECTIVE, policy=Static(["OR1"]))
    with pytest.raises(ValueError, match="controls .* or a policy"):
        SWMMEnv(TWO_BASINS, objective=OBJECTIVE)
    with pytest.raises(TypeError, match="stormbo.control.Policy"):
        SWMMEnv(TWO_BASINS, OBJECTIVE, policy="OR1")
    with pytest.raises(ValueError, match="unknown node 'SU9'"):
        p = Feedback()
        p.observe = (("node", "SU9", "depth"),)
        SWMMEnv(TWO_BASINS, OBJECTIVE, policy=p)
    with pytest.raises(ValueError, match="unknown node quantity 'speed'"):
        p.observe = (("node", "SU1", "speed"),)
        SWMMEnv(TWO_BASINS, OBJECTIVE, policy=p)
    with pytest.raises(ValueError, match="observe holds"):
        p.observe = ("SU1",)
        SWMMEnv(TWO_BASINS, OBJECTIVE, policy=p)
    with pytest.raises(ValueError, match="is a conduit"):
        SWMMEnv(TWO_BASINS, OBJECTIVE, policy=Constant(["C1"], [1.0]))
    for step in (0.0, -60.0, float("nan"), "soon"):
        with pytest.raises(ValueError, match="control_step"):
            SWMMEnv(TWO_BASINS, OBJECTIVE, policy=Feedback(), control_step=step)
    p = Feedback()
    p.n_params = 1.5
    with pytest.raises(ValueError, match="n_params"):
        SWMMEnv(TWO_BASINS, OBJECTIVE, policy=p)
    env = SWMMEnv(TWO_BASINS, OBJECTIVE, policy=Feedback(), max_workers=0)
    with pytest.raises(ValueError, match="2 columns but the policy Feedback .* has 3 parameters"):
        env.values([[0.5, 0.5]])
    with pytest.raises(ValueError, match=r"X\[0, 2\] = 1.5 is outside the bounds \[0, 1\] of parameter 2"):
        env.values([[0.5, 0.5, 1.5]])


def test_a_policy_pickles_and_stays_torch_free():
    s = pickle.loads(pickle.dumps(Static("OR1")))
    assert s.controls == ("OR1",) and s.n_params == 1 and s.observe == ()
    assert np.array_equal(s.act(np.array([0.25]), 0.0, np.zeros(0)), [0.25])
    assert not imports_torch("import stormbo.control, stormbo.engine.run")


def test_the_policy_control_step_is_the_default_and_its_name_is_settable():
    policy = Feedback()
    policy.control_step, policy.name = 1200.0, "my feedback"
    env = SWMMEnv(TWO_BASINS, OBJECTIVE, policy=policy, max_workers=0)
    assert env.control_step == 1200.0 and "my feedback" in repr(env)
    x = np.array([0.3, 0.6, 0.1])
    series, _ = hand_loop(TWO_BASINS, ["OR1", "W1"], feedback_rule(x), 1200.0, READS, observe=policy.observe)
    assert env.values(x)[0] == pytest.approx(two_basins_objective(series), rel=1e-13, abs=0)
    assert SWMMEnv(TWO_BASINS, OBJECTIVE, policy=policy, control_step=60.0).control_step == 60.0  # the env's wins
    assert SWMMEnv(TWO_BASINS, OBJECTIVE, policy=Feedback()).control_step == 900.0
