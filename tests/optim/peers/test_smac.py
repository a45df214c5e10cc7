import logging

import pytest
from ConfigSpace import ConfigurationSpace, Float
from smac import BlackBoxFacade, Scenario

from stormbo.optim.peers.smac import SMAC, default_n_init
from tests.optim.peers import Bowl, check_peer


def test_smac_peer_in_four_evaluations(tmp_path):
    check_peer("smac", "smac", 4, [0], tmp_path, better=None)  # 1 Sobol, then the GP


def test_smac_peer(tmp_path, monkeypatch, peer_check):
    monkeypatch.chdir(tmp_path)
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    peer_check("smac", "smac", 9, [0, 1, 2], tmp_path / "run")  # 2 Sobol (a quarter of 9), then the GP
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no smac3_output left behind
    assert root.handlers == handlers and root.level == level  # the caller's logging is untouched


@pytest.mark.parametrize("budget, dim", [(9, 2), (30, 4), (30, 11), (200, 3), (3, 2)])
def test_default_initial_design_is_smacs(tmp_path, budget, dim):
    space = ConfigurationSpace(seed=0)
    space.add([Float(f"x_{j}", (0.0, 1.0)) for j in range(dim)])
    scenario = Scenario(space, deterministic=True, n_trials=budget, output_directory=tmp_path)
    assert default_n_init(budget, dim) == BlackBoxFacade.get_initial_design(scenario)._n_configs


def test_bad_initial_design_is_refused_before_any_simulation():
    bowl = Bowl()
    with pytest.raises(ValueError, match=r"n_init .* must be an integer in \[1, budget=9\]"):
        SMAC(bowl, budget=9, n_init=10)
    assert bowl.calls == 0
