import numpy as np
import pytest

from stormbo.control import POLICIES, ConstantFlow, DepthRule, EqualFilling, Schedule, Static, make_policy, with_policy
from stormbo.scenarios import Gamma, Theta, UncertainTheta


def test_every_name_builds_its_policy_for_the_links():
    built = {name: make_policy(name, "pystorms:gamma", ["O1", "O2"]) for name in ("static", "schedule", "depth-rule")}
    assert [type(p) for p in built.values()] == [Static, Schedule, DepthRule]
    assert built["depth-rule"].sensors == ("1", "2")  # the nodes upstream of O1, O2 in gamma's file
    assert {"constant-flow": ConstantFlow, "equal-filling": EqualFilling}.items() <= {
        n: type(make_policy(n, "pystorms:epsilon", ["ISD001", "ISD002"])) for n in POLICIES}.items()
    assert make_policy("equal-filling", "pystorms:epsilon", ["ISD001", "ISD002"]).feedback_index == ()  # not all dams


def test_bad_names_and_options_are_named():
    with pytest.raises(ValueError, match="unknown policy 'pid'; one of static, schedule, depth-rule"):
        make_policy("pid", "pystorms:gamma", ["O1"])
    with pytest.raises(ValueError, match="policy schedule: unknown option 'window'; it takes windows"):
        make_policy("schedule", "pystorms:gamma", ["O1"], window=2)
    with pytest.raises(ValueError, match="UncertainTheta runs its own way"):
        with_policy(UncertainTheta(n_storms=2), "static")
    with pytest.raises(ValueError, match="apply to a policy given by name only"):
        with_policy(Theta(), Static(["1", "2"]), windows=2)


def test_with_policy_is_the_same_problem():
    with Gamma(max_workers=0) as gamma:
        env = with_policy(gamma, "schedule", windows=2, control_step=600.0)
        assert (env.objective, env.fixed, env.name, env.control_step) == (gamma.objective, gamma.fixed, "gamma", 600.0)
        assert env.controls == gamma.controls and env.dim == 8
    x = np.random.default_rng(2).random(2)
    with Theta(max_workers=0) as theta, with_policy(theta, "static") as static:
        assert static(x[None]).item() == theta(x[None]).item()
