from pathlib import Path

import numpy as np
import pytest
from pystorms.networks import load_network

from stormbo.engine.inp import tokens
from stormbo.scenarios import Alpha
from tests.oracles import cut, objective_targets, oracle, pystorms_config, pystorms_targets


def test_alpha_is_pystorms_alpha():
    env = Alpha()
    assert list(env.controls) == pystorms_config("alpha")["action_space"]
    assert objective_targets(env) == pystorms_targets("alpha")


def test_alpha_copy_differs_from_pystorms_only_in_threads():
    env = Alpha()
    ours = [tokens(line) for line in Path(env.run_inp).read_text().splitlines()]
    shipped = [tokens(line) for line in Path(load_network("alpha")).read_text().splitlines()]
    changed = [(a, b) for a, b in zip(ours, shipped) if a != b]
    assert len(ours) == len(shipped) and changed == [(["THREADS", "1"], ["THREADS", "4"])]


def test_alpha_equals_pystorms_alpha_over_its_first_3_hours(tmp_path):
    X = np.random.default_rng(21).random((2, 5))
    short = cut(Alpha(), 3, tmp_path)
    ours = short.values(X).tolist()
    assert min(ours) > 1e4  # the weirs overflow from the first hour
    for x, value in zip(X, ours):
        assert value == pytest.approx(oracle("alpha", x, short.run_inp), rel=1e-9, abs=0.0)


def test_alpha_equals_pystorms_alpha(pystorms_oracle):
    X = np.random.default_rng(21).random((3, 5))
    with Alpha() as env:
        ours = env(X).squeeze(-1).tolist()
        for x, value in zip(X, ours):
            assert value == pytest.approx(pystorms_oracle("alpha", x, env.run_inp), rel=1e-9, abs=0.0)
