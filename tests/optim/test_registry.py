import os
import subprocess
import sys
from pathlib import Path

import pytest

from stormbo.optim import OPTIMIZERS, BayesianOptimization, GeneticAlgorithm, RandomSearch, make_optimizer
from stormbo.optim.peers.optuna import TPE

EXPECTED = {"bo": BayesianOptimization, "ga": GeneticAlgorithm, "ga-paper": GeneticAlgorithm, "random": RandomSearch,
            "tpe": TPE}
PAPER = ["bo", "ga", "ga-paper", "random", "tpe"]  # the comparison of docs/results.md


ROOT = Path(__file__).resolve().parents[2]
ENSEMBLE_ONLY = {"risk-bo"}  # needs an env with a storm ensemble (tests/optim/test_risk_bo.py)


@pytest.mark.parametrize("name", sorted(set(OPTIMIZERS) - ENSEMBLE_ONLY))
def test_every_name_builds_its_optimizer(branin, name):
    optimizer = make_optimizer(name, branin, 6, 3, progress=False)
    assert optimizer.name == name and (optimizer.budget, optimizer.seed) == (6, 3)
    if name in EXPECTED:
        assert type(optimizer) is EXPECTED[name]
    assert branin.calls == 0  # built, not run


@pytest.mark.parametrize("name", PAPER)
def test_the_paper_comparison_runs_by_name(branin, name):
    result = make_optimizer(name, branin, 6, 3, progress=False).run()
    assert result.optimizer == name and branin.calls == 6


def test_the_names_of_the_paper_comparison_are_registered():
    assert set(PAPER) <= set(OPTIMIZERS)


def test_options_reach_the_optimizer(branin):
    assert make_optimizer("bo", branin, 10, 0, n_init=3).n_init == 3
    assert make_optimizer("ga", branin, 10, 0, population=4).params["population"] == 4
    assert make_optimizer("ga-paper", branin, 10, 0).preset == "paper"


def test_unknown_name_lists_the_known_ones(branin):
    with pytest.raises(ValueError, match="optimizer must be one of .*, got 'hill-climbing-xyz'") as error:
        make_optimizer("hill-climbing-xyz", branin, 10, 0)
    assert all(name in str(error.value) for name in OPTIMIZERS)


def test_risk_bo_refuses_an_objective_without_storms(branin):
    with pytest.raises((TypeError, ValueError), match="storm"):
        make_optimizer("risk-bo", branin, 6, 3, progress=False)


RUN_EVERY_OPTIMIZER = """
import sys
import torch
from stormbo.optim import make_optimizer
from tests.optim.peers import Bowl
class TermBowl(Bowl):  # the bowl as a known sum of two terms: BO's composite form
    term_names = ("x_0", "x_1")

    def terms(self, X):
        return ((torch.as_tensor(X) - self.minimizer) / (self.bounds[1] - self.bounds[0])).numpy() ** 2

for name, objective in [(name, Bowl()) for name in sys.argv[1:]] + [("bo", TermBowl())]:
    result = make_optimizer(name, objective, 8, 0, progress=False).run()
    # the history itself (repr: every bit), so that two processes that differ show where
    print(name, type(objective).__name__, result.history[["x_0", "x_1", "y"]].to_numpy().tolist())
"""


def test_a_seed_gives_one_history_whatever_the_process_and_nothing_on_stderr(every_optimizer):
    # Python salts the hash of strings per process (PYTHONHASHSEED): an optimizer that
    # iterates over a set of strings, or of objects hashed by their repr, gives a different
    # history in every process. SMAC 2.4.1 did (stormbo.optim.peers.smac); so did nothing else.
    names = sorted(set(every_optimizer) - ENSEMBLE_ONLY - {"ga-paper"})  # ga-paper: unit bounds only
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    procs = [subprocess.Popen([sys.executable, "-c", RUN_EVERY_OPTIMIZER, *names],
                              env={**env, "PYTHONHASHSEED": str(salt)}, cwd=ROOT, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for salt in (0, 1)]
    (out0, err0), (out1, err1) = (proc.communicate(timeout=600) for proc in procs)
    assert [proc.returncode for proc in procs] == [0, 0], err0 + err1
    assert err0 == err1 == ""  # a user sees no warning or log line of a third party
    assert len(out0.splitlines()) == len(names) + 1 and out0 == out1
