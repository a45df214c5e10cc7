import numpy as np
import pytest

from stormbo.objectives import step_lengths
from stormbo.scenarios import Zeta
from tests.oracles import cut, objective_targets, oracle, pystorms_config, pystorms_targets


def test_zeta_is_pystorms_zeta():
    env = Zeta()
    assert list(env.controls) == pystorms_config("zeta")["action_space"]
    assert objective_targets(env) == pystorms_targets("zeta")


def test_zeta_equals_pystorms_zeta_over_its_first_20_hours(tmp_path):
    x = np.random.default_rng(22).random(4)
    short = cut(Zeta(), 20, tmp_path)
    value = short.values(x)[0]
    assert value > 1e4  # its tanks and CSOs overflow from 18.7 h on
    assert value == pytest.approx(oracle("zeta", x, short.run_inp), rel=1e-9, abs=0.0)


def test_zeta_equals_pystorms_zeta(pystorms_oracle):
    X = np.random.default_rng(22).random((2, 4))
    with Zeta() as env:
        ours = env(X).squeeze(-1).tolist()
    for x, value in zip(X, ours):
        assert value == pytest.approx(pystorms_oracle("zeta", x), rel=1e-9, abs=0.0)


def test_the_clock_is_swmms_time_in_whole_seconds():
    with Zeta(max_workers=0) as env:
        frame = env.simulate(np.full(4, 0.5))
    clock = frame["clock"].to_numpy()
    elapsed = (frame.index - frame.index[0].normalize()).total_seconds().to_numpy()  # starts at midnight
    assert np.array_equal(clock, np.round(clock)) and np.all(np.diff(clock) >= 0)
    # the time index rounded to the second (SWMM adds 1 ms, and caps 23:59:59.5 and later at 23:59:59)
    assert np.max(np.abs(clock - elapsed)) <= 1.0
    assert np.sum(np.abs(clock - elapsed) > 0.5 + 2e-3) <= 4  # the cap: at most once a midnight
    assert np.all(step_lengths(clock)[1:] == np.diff(clock))
