import numpy as np
import pytest

from stormbo.envs import SWMMEnv
from stormbo.objectives import FlowVolume
from stormbo.scenarios import Beta
from tests.oracles import cut, objective_targets, oracle, pystorms_config, pystorms_targets


def test_beta_is_pystorms_beta():
    env = Beta()
    assert list(env.controls) == pystorms_config("beta")["action_space"]
    assert objective_targets(env) == pystorms_targets("beta")
    assert env.reapply  # P0 is held against its start-up/shut-off depths, as pystorms' loop does
    with pytest.raises(ValueError, match=r"pump 'P0' has start-up/shut-off depths 1/0.5 in \[PUMPS\]"):
        SWMMEnv("pystorms:beta", ["P0"], FlowVolume("P0"), overridden="refuse")


def test_beta_equals_pystorms_beta_over_its_first_6_hours(tmp_path):
    x = np.random.default_rng(23).random(3)
    short = cut(Beta(), 6, tmp_path)  # P0 starts at 4.4 h, ten nodes flood from 5.9 h on
    assert short.reapply
    value = short.values(x)[0]
    assert value > 1e4
    assert value == pytest.approx(oracle("beta", x, short.run_inp), rel=1e-9, abs=0.0)


def test_beta_equals_pystorms_beta(pystorms_oracle):
    X = np.random.default_rng(23).random((2, 3))
    with Beta() as env:
        ours = env(X).squeeze(-1).tolist()
        for x, value in zip(X, ours):
            assert value == pytest.approx(pystorms_oracle("beta", x, env.run_inp), rel=1e-9, abs=0.0)
