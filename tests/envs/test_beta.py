import numpy as np
import pytest

from stormbo.envs import Beta
from tests.envs.conftest import objective_targets, pystorms_config, pystorms_targets


def test_beta_is_pystorms_beta():
    env = Beta()
    assert list(env.controls) == pystorms_config("beta")["action_space"]
    assert objective_targets(env) - {("", "clock")} == pystorms_targets("beta")



@pytest.mark.slow
def test_beta_equals_pystorms_beta(pystorms_oracle):
    X = np.random.default_rng(23).random((2, 3))
    with Beta() as env:
        ours = env(X).squeeze(-1).tolist()
        for x, value in zip(X, ours):
            assert value == pytest.approx(pystorms_oracle("beta", x, env.run_inp), rel=1e-9, abs=0.0)
