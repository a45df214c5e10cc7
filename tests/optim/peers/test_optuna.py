import pytest

from stormbo.optim.peers.optuna import CMAES, TPE, OptunaGP
from tests.optim.peers import Bowl, check_peer


@pytest.mark.parametrize(
    "name, budget, seeds",
    [("tpe", 40, range(5)),  # 10 random decisions first (Optuna's default)
     ("optuna-gp", 14, range(3)),  # 10 random first, then the GP (seconds per decision)
     ("cmaes", 80, range(5))],  # an evolution strategy: slow to start, cheap per decision
)
def test_optuna_peer(tmp_path, name, budget, seeds, peer_check):
    peer_check(name, "optuna", budget, list(seeds), tmp_path)


@pytest.mark.parametrize("name", ["tpe", "optuna-gp", "cmaes"])
def test_optuna_peer_in_four_evaluations(tmp_path, name):
    check_peer(name, "optuna", 4, [0], tmp_path, better=None)


def test_each_class_asks_its_sampler():
    import optuna

    bowl = Bowl()
    assert isinstance(TPE(bowl, seed=1).sampler(), optuna.samplers.TPESampler)
    gp = OptunaGP(bowl, seed=1).sampler()
    assert isinstance(gp, optuna.samplers.GPSampler) and gp._deterministic is True
    assert isinstance(CMAES(bowl, seed=1).sampler(), optuna.samplers.CmaEsSampler)
