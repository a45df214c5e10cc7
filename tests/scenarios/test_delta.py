from pathlib import Path

import numpy as np
import pytest
from pystorms.networks import load_network

from stormbo.engine import SimulationError
from stormbo.engine.inp import tokens
from stormbo.envs import SWMMEnv
from stormbo.objectives import Flooding
from stormbo.scenarios import Delta
from tests.oracles import cut, objective_targets, oracle, pystorms_config, pystorms_targets


def test_delta_is_pystorms_delta():
    env = Delta()
    assert list(env.controls) == pystorms_config("delta")["action_space"]
    assert objective_targets(env) == pystorms_targets("delta")


def test_shipped_delta_does_not_load_and_the_copy_only_caps_seven_deficits():
    with pytest.raises(SimulationError) as failed:
        SWMMEnv("pystorms:delta", controls=["weir_C"], objective=Flooding("basin_C"), max_workers=0).uncontrolled()
    assert failed.value.code in (200, 235)
    env = Delta()
    ours = [tokens(line) for line in Path(env.inp).read_text().splitlines()]
    shipped = [tokens(line) for line in Path(load_network("delta")).read_text().splitlines()]
    changed = [(a, b) for a, b in zip(ours, shipped) if a != b]
    assert len(ours) == len(shipped) and len(changed) == 7
    assert all(a[:3] == b[:3] and b[3] == "4" and a[3] == "1.0" for a, b in changed)


def test_delta_equals_pystorms_delta_over_the_first_6_hours_of_the_copy(tmp_path):
    X = np.random.default_rng(24).random((2, 5))
    short = cut(Delta(), 6, tmp_path)  # a cut of delta's copy (the caps of 7 deficits)
    ours = short.values(X).tolist()
    assert min(ours) > 1e4  # the basins leave their depth bands
    for x, value in zip(X, ours):
        assert value == pytest.approx(oracle("delta", x, short.run_inp), rel=1e-9, abs=0.0)


def test_delta_equals_pystorms_delta_on_the_same_copy(pystorms_oracle):
    X = np.random.default_rng(24).random((2, 5))
    with Delta() as env:
        ours = env(X).squeeze(-1).tolist()
        for x, value in zip(X, ours):
            assert value == pytest.approx(pystorms_oracle("delta", x, env.inp), rel=1e-9, abs=0.0)
