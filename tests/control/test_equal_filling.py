import json
import pickle
from pathlib import Path

import numpy as np
import pytest

import stormbo.control
from stormbo.control import ConstantFlow, EqualFilling, make_policy, with_policy
from stormbo.control.constant_flow import EPSILON_DAMS
from stormbo.control.equal_filling import EPSILON_FEEDBACK
from stormbo.scenarios import Epsilon
from tests.oracles import cut, epsilon_controller_oracle, pystorms_config

TUNED = json.loads((Path(stormbo.control.__file__).parent / "epsilon_tuned.json").read_text())


def test_epsilon_observes_pystorms_states_and_feeds_back_on_the_outlet_dams():
    policy = EqualFilling.epsilon()
    states = pystorms_config("epsilon")["states"]
    assert policy.observe[:11] == tuple(("node", node, "depth") for node, _ in states[:11])
    node, quantity, pollutant = states[-1]  # pystorms' TSS state: its link reader calls the node function
    assert (quantity, policy.observe[11]) == ("pollutantL", ("node", node, "pollutant", pollutant))
    assert [policy.controls[i] for i in policy.feedback_index] == ["ISD001", "ISD004", "ISD009"]
    assert (policy.n_params, policy.reference, policy.control_step) == (13, 150.0, 300.0)
    assert make_policy("equal-filling", "pystorms:epsilon", EPSILON_DAMS).observe == policy.observe


@pytest.mark.parametrize("published", ["2025-01-29", "2025-02-20"])
def test_the_ranges_hold_the_published_parameters(published):
    policy, p = EqualFilling.epsilon(), TUNED["equal-filling"][published]
    x = policy.params_of(p["heads"], p["g"], p["k"])
    assert x.shape == (13,) and np.all((x >= 0.0) & (x <= 1.0))
    k, g = policy.gains(x)
    assert k == pytest.approx(p["k"], rel=1e-14) and g == pytest.approx(p["g"], rel=1e-14)


def test_the_rule_against_its_limits():
    rng = np.random.default_rng(5)
    plain = EqualFilling("pystorms:epsilon", EPSILON_DAMS)  # no feedback: heads, g
    assert plain.n_params == 12 and len(plain.observe) == 11
    constant = ConstantFlow.epsilon()
    for _ in range(10):
        heads, depths = rng.random(11), rng.uniform(0.0, 16.0, 11)
        # g = 0: the constant-flow openings
        np.testing.assert_array_equal(plain.act(np.r_[heads, 0.0], 0.0, depths), constant.act(heads, 0.0, depths))
        # g = 1 (param 1/3): every opening is their mean, the filling is equalized
        u = constant.openings(constant.heads(heads), depths)
        np.testing.assert_allclose(plain.act(np.r_[heads, 1 / 3], 0.0, depths), max(u.mean(), 0.09), rtol=1e-12)
    feedback = EqualFilling.epsilon()
    heads, depths = rng.random(11), rng.uniform(0.0, 16.0, 11)
    k, g = -0.02, 0.5
    x = np.r_[heads, feedback.params_of(feedback.heads(heads), g, k)[11:]]
    for tss in (100.0, 150.0, 200.0):
        u = constant.openings(constant.heads(heads), depths)
        expected = u + g * (u.mean() - u)
        expected[[0, 3, 8]] = u[[0, 3, 8]] + g * k * (tss - 150.0)
        np.testing.assert_allclose(feedback.act(x, 0.0, np.r_[depths, tss]), np.clip(expected, 0.09, 1.0), rtol=1e-12)


def test_bad_feedback_is_refused():
    with pytest.raises(ValueError, match="not among the controls"):
        EqualFilling("pystorms:epsilon", EPSILON_DAMS,
                     feedback={"controls": ["W9"], "observe": ("node", "001", "depth"), "reference": 1.0})
    with pytest.raises(ValueError, match="exactly the keys"):
        EqualFilling("pystorms:epsilon", EPSILON_DAMS, feedback={"controls": ["ISD001"]})
    with pytest.raises(ValueError, match="gain must be"):
        EqualFilling.epsilon(gain=(1.0, 1.0))
    with pytest.raises(ValueError, match="give it exactly when"):
        EqualFilling.epsilon().params_of([1.0] * 11, 0.5)


def test_pickles():
    policy = EqualFilling.epsilon()
    state = np.r_[np.linspace(0.0, 12.0, 11), 180.0]
    x = np.full(13, 0.4)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(policy)).act(x, 0.0, state), policy.act(x, 0.0, state))


def test_epsilon_equals_a_pystorms_loop_running_the_authors_rule_over_its_first_74_hours(tmp_path):
    published = TUNED["equal-filling"]["2025-02-20"]
    short = cut(Epsilon(), 74, tmp_path)  # the TSS load first exceeds 1.075 kg/s after 72.7 h
    policy = EqualFilling(short.inp, EPSILON_DAMS, feedback=EPSILON_FEEDBACK)  # the copy: the same dams
    with with_policy(short, policy) as env:
        x = policy.params_of(published["heads"], published["g"], published["k"])
        ours = env(x[None]).item()
    k, g = policy.gains(x)
    value, actions = epsilon_controller_oracle("equal-filling", [*policy.heads(x), k, g], "--inp", short.run_inp)
    assert actions == 74 * 12
    assert ours > 10.0 and ours == pytest.approx(value, rel=1e-9, abs=0.0)


def test_epsilon_equals_a_pystorms_loop_running_the_authors_rule(epsilon_oracle):
    published = TUNED["equal-filling"]["2025-02-20"]
    with with_policy(Epsilon(), "equal-filling", max_workers=0) as env:
        x = env.policy.params_of(published["heads"], published["g"], published["k"])
        ours = env(x[None]).item()
    k, g = env.policy.gains(x)
    value, actions = epsilon_oracle("equal-filling", [*env.policy.heads(x), k, g])
    assert actions == 15 * 24 * 12
    assert ours == pytest.approx(value, rel=1e-9, abs=0.0)
