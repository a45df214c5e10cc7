import json
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest

import stormbo.control
from stormbo.control import ConstantFlow, with_policy
from stormbo.envs import SWMMEnv
from stormbo.objectives import FlowExceedance
from stormbo.scenarios import Epsilon
from tests.oracles import cut, epsilon_controller_oracle, imports_torch, pystorms_config
from tests.oracles.hand_loop import TWO_BASINS, hand_loop

TUNED = json.loads((Path(stormbo.control.__file__).parent / "epsilon_tuned.json").read_text())
#: The dams' heights (ft) as the authors' scripts hard-code them (evaluate_baseline_controllers.py).
AUTHORS_HEIGHTS = {"ISD001": 14.7, "ISD002": 9.0, "ISD003": 14.0, "ISD004": 15.5, "ISD005": 15.5, "ISD006": 15.5,
                   "ISD007": 15.5, "ISD008": 12.25, "ISD009": 15.5, "ISD010": 10.5, "ISD011": 11.5}


def test_epsilon_reads_the_authors_geometry_and_pystorms_states():
    policy = ConstantFlow.epsilon()
    assert dict(zip(policy.controls, policy.height.tolist())) == AUTHORS_HEIGHTS
    assert policy.crest.tolist() == [0.0] * 11
    states = pystorms_config("epsilon")["states"][:11]  # the depths the authors' rule reads
    assert policy.observe == tuple(("node", node, "depth") for node, _ in states)
    assert (policy.n_params, policy.control_step, policy.min_setting) == (11, 300.0, 0.09)


@pytest.mark.parametrize("published", ["2025-01-29", "2025-02-20"])
def test_the_head_range_holds_the_published_heads_and_their_scalings(published):
    policy = ConstantFlow.epsilon()
    for scale in (0.99, 1.0, 1.01):
        heads = np.array(TUNED["constant-flow"][published]["heads"]) * scale
        x = policy.params_of_heads(heads)
        assert np.all((x >= 0.0) & (x <= 1.0))
        np.testing.assert_allclose(policy.heads(x), heads, rtol=1e-15, atol=0.0)


def test_the_opening_puts_the_crest_the_target_head_below_the_water():
    policy = ConstantFlow.epsilon()
    rng = np.random.default_rng(3)
    for _ in range(20):
        x, depths = rng.random(11), rng.uniform(0.0, 16.0, 11)
        heads, u = policy.heads(x), policy.act(x, 0.0, depths)
        crest = depths - heads  # where the crest must stand: (1 - u) H above the invert
        inside = (u > 0.09) & (u < 1.0)
        np.testing.assert_allclose(((1.0 - u) * policy.height)[inside], crest[inside], rtol=1e-12)
        assert np.all(u[heads >= depths] == 1.0)  # the water is below the target head: open
        assert np.all(u[crest > 0.91 * policy.height] == 0.09)  # the crest would rise higher: floored


def test_bad_construction_is_refused_before_any_simulation():
    with pytest.raises(ValueError, match="link '001' is a conduit"):
        ConstantFlow("pystorms:epsilon", ["001"])
    with pytest.raises(ValueError, match="no link 'NOPE'"):
        ConstantFlow("pystorms:epsilon", ["ISD001", "NOPE"])
    with pytest.raises(ValueError, match="heads must be"):
        ConstantFlow.epsilon(heads=(3.0, 1.0))
    with pytest.raises(ValueError, match="min_setting"):
        ConstantFlow.epsilon(min_setting=1.5)
    with pytest.raises(ValueError, match=r"11 heads in \[0.5, 5\]"):
        ConstantFlow.epsilon().params_of_heads([6.0] * 11)


def test_the_controllers_are_torch_free_as_the_workers_are():
    assert not imports_torch("from stormbo.control import ConstantFlow, EqualFilling, POLICIES\n"
                             "ConstantFlow.epsilon().act([0.5] * 11, 0.0, [1.0] * 11); EqualFilling.epsilon()")


def test_pickles_as_it_must_to_reach_the_workers():
    policy = ConstantFlow.epsilon()
    again = pickle.loads(pickle.dumps(policy))
    state = np.linspace(0.0, 12.0, 11)
    np.testing.assert_array_equal(again.act(np.full(11, 0.3), 300.0, state), policy.act(np.full(11, 0.3), 300.0, state))


def test_a_weir_with_a_crest_offset_on_another_network_equals_a_hand_loop(tmp_path):
    inp = tmp_path / "two_basins.inp"
    shutil.copy(TWO_BASINS, inp)
    text = inp.read_text()
    assert "W1      SU2   J1  TRANSVERSE  0 " in text
    inp.write_text(text.replace("W1      SU2   J1  TRANSVERSE  0 ", "W1      SU2   J1  TRANSVERSE  0.5 "))
    policy = ConstantFlow(inp, "W1", heads=(0.0, 2.0), control_step=600.0)
    assert (policy.upstream, policy.crest.tolist(), policy.height.tolist()) == (("SU2",), [0.5], [4.0])
    x = np.array([0.2])  # a head of 0.4 ft over the crest

    def rule(t, state):  # the rule written out: crest 0.5 + (1 - u) * 4 = depth - 0.4
        depth = state[0]
        u = 1.0 if 0.4 >= depth - 0.5 else 1.0 - (depth - 0.5 - 0.4) / 4.0
        return [min(1.0, max(0.09, u))]

    series, acts = hand_loop(str(inp), ["W1"], rule, 600.0, [("link", "C1", "flow")],
                             observe=[("node", "SU2", "depth")])
    with SWMMEnv(inp, FlowExceedance("C1", 0.0), policy=policy, max_workers=0) as env:
        ours = env(x[None]).item()
    expected = float(np.sum(np.maximum(np.array(series[("link", "C1", "flow")]), 0.0)))
    assert len({a[2][0] for a in acts}) > 2  # the rule did move the weir
    assert ours == pytest.approx(expected, rel=1e-9, abs=0.0)


def test_epsilon_equals_a_pystorms_loop_running_the_authors_rule_over_its_first_74_hours(tmp_path):
    short = cut(Epsilon(), 74, tmp_path)  # the TSS load first exceeds 1.075 kg/s after 72.7 h
    with with_policy(short, "constant-flow") as env:
        x = env.policy.params_of_heads(TUNED["constant-flow"]["2025-02-20"]["heads"])
        ours = env(x[None]).item()
    value, actions = epsilon_controller_oracle("constant-flow", env.policy.heads(x), "--inp", short.run_inp)
    assert actions == 74 * 12  # every 5 minutes, t = 0 included
    assert ours > 10.0 and ours == pytest.approx(value, rel=1e-9, abs=0.0)


def test_epsilon_equals_a_pystorms_loop_running_the_authors_rule(epsilon_oracle):
    published = TUNED["constant-flow"]["2025-02-20"]
    with with_policy(Epsilon(), "constant-flow", max_workers=0) as env:
        x = env.policy.params_of_heads(published["heads"])
        ours = env(x[None]).item()
    value, actions = epsilon_oracle("constant-flow", env.policy.heads(x))
    assert actions == 15 * 24 * 12  # every 5 minutes over 15 days, t = 0 included
    assert ours == pytest.approx(value, rel=1e-9, abs=0.0)
    # the authors ran pystorms' dev branch (uncontrolled: 7688.327 there, 7688.36 here)
    assert ours == pytest.approx(published["reported"]["1.00"], rel=1e-4)


def test_the_oracle_reproduces_the_authors_17_9(epsilon_oracle):
    """Their 17.9 (heads of 2025-01-29 x 0.99) came from a script that acted at every routing
    step of each fifth minute; the oracle run so gives their number, which validates it."""
    published = TUNED["constant-flow"]["2025-01-29"]
    value, _ = epsilon_oracle("constant-flow", np.array(published["heads"]) * 0.99, "--every-step")
    assert value == pytest.approx(published["reported"]["0.99"], rel=1e-9)
