from contextlib import contextmanager
from importlib.metadata import version

import numpy as np
import pytest

from stormbo.optim.peers.base import Peer
from tests.optim.peers import Bowl, check_peer


class Grid(Peer):
    """A toy peer: asks the points of a grid over the unit square in order, mapped onto the
    bounds, and keeps what it was told (the oracle of the loop)."""

    name = "grid"
    package = module = "numpy"  # an installed package, whose version the result records
    accepts_initial_X = True

    @contextmanager
    def session(self, evaluations):
        state = {"told": [(x.tolist(), float(y)) for x, y in zip(evaluations.X, evaluations.y)], "asked": 0}
        yield state
        state["closed"] = True

    def ask(self, state, evaluations):
        k, (lower, upper) = state["asked"], self.bounds
        state["asked"] += 1
        unit = np.array([(k % 4) / 3, (k // 4 % 4) / 3])
        return k, lower + unit * (upper - lower)

    def tell(self, state, k, y):
        state["told"].append((k, y))

    def info(self, state):
        self.state = state
        return {"asked": state["asked"], "open": "closed" not in state}


def test_the_loop_asks_evaluates_and_tells_until_the_budget_and_records_the_version():
    bowl = Bowl()
    peer = Grid(bowl, budget=7, seed=0, initial_X=[[0.0, 1.25]], progress=False)
    assert peer.space() == [("x_0", -2.0, 3.0), ("x_1", 1.0, 1.5)]  # the bounds, one float a variable
    result = peer.run()
    assert bowl.calls == 7 and len(result.history) == 7
    assert result.info["package"] == "numpy" and result.info["version"] == version("numpy")
    assert result.info["asked"] == 6 and result.info["open"] and peer.state["closed"]  # info read in the session
    told = peer.state["told"]
    y = result.history["y"].tolist()
    assert told[0] == ([0.0, 1.25], y[0])  # the warm start first, then each asked decision's value
    assert [k for k, _ in told[1:]] == list(range(6)) and [v for _, v in told[1:]] == y[1:]
    X = result.history[["x_0", "x_1"]].to_numpy()
    assert np.allclose(X[2], [-2.0 + 5.0 / 3, 1.0])  # the grid's second point (k = 1), mapped


def test_a_missing_package_says_how_to_install_it_before_anything_runs():
    class Missing(Grid):
        name = "missing"
        package, module = "no-such-package", "stormbo_no_such_package"

    bowl = Bowl()
    with pytest.raises(ImportError, match=r'the missing peer needs no-such-package: pip install -e "\.\[peers\]"'):
        Missing(bowl, budget=3)
    assert bowl.calls == 0


class Batches(Bowl):
    """The bowl, recording the size of each batch it is asked to evaluate."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.sizes = []

    def __call__(self, X):
        self.sizes.append(len(X))
        return super().__call__(X)


def test_the_grid_asked_in_batches_is_the_grid_asked_one_at_a_time():
    one, batched = Bowl(), Batches()
    a = Grid(one, budget=7, seed=0, progress=False).run().history
    b = Grid(batched, budget=7, seed=0, q=3, progress=False).run().history
    assert batched.sizes == [3, 3, 1]  # the last batch is what the budget leaves
    assert a.drop(columns="seconds").equals(b.drop(columns="seconds"))  # the toy's decisions ignore what it is told
    assert "q" not in Grid(one, budget=7).config() and Grid(one, budget=7, q=3).config()["q"] == 3


@pytest.mark.parametrize("name, package", [("tpe", "optuna"), ("optuna-gp", "optuna"), ("cmaes", "optuna"),
                                           ("ax", "ax-platform"), ("hebo", "HEBO"), ("smac", "smac")])
def test_every_peer_proposes_in_batches_and_resumes(name, package, tmp_path):
    from stormbo.optim import make_optimizer

    bowl = Batches()
    result = make_optimizer(name, bowl, 6, 0, q=2, progress=False).run()
    if name == "ax":  # Ax gives fewer trials while it moves from Sobol to BoTorch (a smaller round)
        assert max(bowl.sizes) == 2 and sum(bowl.sizes) == 6
    else:
        assert bowl.sizes == [2, 2, 2]
    assert len(result.history) == 6
    X = result.history[["x_0", "x_1"]].to_numpy()
    assert len(np.unique(X, axis=0)) == 6  # two different decisions a batch
    check_peer(name, package, 6, [0], tmp_path, better=None, q=2)  # bounds, version, a cut run resumed bit for bit
