import numpy as np
import pytest

from stormbo.scenarios import Epsilon
from tests.oracles import objective_targets, pystorms_config, pystorms_targets


def test_epsilon_controls_and_reads_what_pystorms_epsilon_does():
    env = Epsilon()
    assert list(env.controls) == pystorms_config("epsilon")["action_space"]
    assert objective_targets(env) == pystorms_targets("epsilon")
    assert env.bounds.shape == (2, 11)


@pytest.mark.slow
def test_epsilon_equals_pystorms_epsilon(pystorms_oracle):
    x = np.random.default_rng(14).random(11)
    with Epsilon() as env:
        value = env(x).item()
    assert value == pytest.approx(pystorms_oracle("epsilon", x), rel=1e-9, abs=0.0)
