import numpy as np
import pytest

from stormbo.scenarios import Theta
from tests.oracles import cut, objective_targets, oracle, pystorms_config, pystorms_targets


def test_theta_controls_and_reads_what_pystorms_theta_does():
    env = Theta()
    assert list(env.controls) == pystorms_config("theta")["action_space"]
    assert objective_targets(env) == pystorms_targets("theta")


def test_theta_equals_pystorms_theta_over_its_first_day(tmp_path):
    X = np.array([[0.3, 0.8], [0.0, 0.0]])  # the last floods
    short = cut(Theta(), 24, tmp_path)
    ours = short.values(X).tolist()
    assert ours[0] > 100.0 and ours[1] >= 1e6
    for x, value in zip(X, ours):
        assert value == pytest.approx(oracle("theta", x, short.run_inp), rel=1e-9, abs=0.0)


def test_theta_equals_pystorms_theta(pystorms_oracle):
    X = np.vstack([np.random.default_rng(13).random((2, 2)), [0.0, 0.0]])  # the last floods
    with Theta() as env:
        ours = env(X).squeeze(-1).tolist()
    assert ours[-1] >= 1e6
    for x, value in zip(X, ours):
        assert value == pytest.approx(pystorms_oracle("theta", x), rel=1e-9, abs=0.0)
