import numpy as np
import pytest

from stormbo.scenarios import Epsilon
from tests.oracles import cut, objective_targets, oracle, pystorms_config, pystorms_targets


def test_epsilon_controls_and_reads_what_pystorms_epsilon_does():
    env = Epsilon()
    assert list(env.controls) == pystorms_config("epsilon")["action_space"]
    assert objective_targets(env) == pystorms_targets("epsilon")
    assert env.bounds.shape == (2, 11)


def test_epsilon_equals_pystorms_epsilon_over_its_first_74_hours(tmp_path):
    x = np.random.default_rng(14).random(11)
    short = cut(Epsilon(), 74, tmp_path)  # the TSS load first exceeds 1.075 kg/s after 72.7 h
    value = short.values(x)[0]
    assert value > 10.0
    assert value == pytest.approx(oracle("epsilon", x, short.run_inp), rel=1e-9, abs=0.0)


def test_epsilon_equals_pystorms_epsilon(pystorms_oracle):
    x = np.random.default_rng(14).random(11)
    with Epsilon() as env:
        value = env(x).item()
    assert value == pytest.approx(pystorms_oracle("epsilon", x), rel=1e-9, abs=0.0)
