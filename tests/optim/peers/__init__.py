"""What every peer optimizer must do (:func:`check_peer`), checked the same way for each
(tests/optim/peers/test_*.py), on a cheap objective (:class:`Bowl`)."""

from importlib.metadata import version

import numpy as np
import pandas as pd
import pytest
import torch

from stormbo.optim import RandomSearch, make_optimizer
from tests.optim.conftest import same_history


class Bowl:
    """A cheap objective on bounds that are not the unit cube: the squared distance, in units
    of the ranges, to a minimizer away from the centre (minimum 0). Counts its evaluations
    and can be made to fail after ``fail_after`` of them (a killed run)."""

    name = "bowl"

    def __init__(self, fail_after=None):
        self.bounds = torch.tensor([[-2.0, 1.0], [3.0, 1.5]], dtype=torch.double)
        self.minimizer = torch.tensor([2.0, 1.125], dtype=torch.double)  # 0.8 and 0.25 of the ranges
        self.calls, self.fail_after = 0, fail_after

    def __call__(self, X):
        if self.fail_after is not None and self.calls + len(X) > self.fail_after:
            raise RuntimeError("the simulator broke")
        self.calls += len(X)
        scaled = (X - self.minimizer) / (self.bounds[1] - self.bounds[0])
        return (scaled**2).sum(-1, keepdim=True)


def check_peer(name, package, budget, seeds, tmp_path, better=0.25, **options):
    r"""The properties of a peer registered as ``name`` (the distribution ``package``):

    - exactly ``budget`` evaluations, every decision inside the bounds, the package's
      installed version recorded in ``result.info``;
    - a run cut after a third of its evaluations and resumed equals the uninterrupted run of
      the same seed, bit for bit, and nothing on disk is simulated again;
    - over ``seeds``, its median best is below ``better`` times random search's (``better=None``:
      not checked, for a budget too small to win).
    """
    runs = []
    for seed in seeds:
        bowl = Bowl()
        result = make_optimizer(name, bowl, budget, seed, progress=False, **options).run()
        assert bowl.calls == budget and len(result.history) == budget and result.optimizer == name
        X = result.history[["x_0", "x_1"]].to_numpy()
        lower, upper = bowl.bounds.numpy()
        assert ((X >= lower) & (X <= upper)).all()
        assert result.info["package"] == package and result.info["version"] == version(package)
        runs.append(result)

    cut = budget // 3
    with pytest.raises(RuntimeError, match="simulator broke"):
        make_optimizer(name, Bowl(fail_after=cut), budget, seeds[0], out=tmp_path, progress=False, **options).run()
    assert len(pd.read_csv(tmp_path / "evaluations.csv")) == cut
    resumed_opt = make_optimizer(name, Bowl(), budget, seeds[0], out=tmp_path, resume=True, progress=False, **options)
    resumed = resumed_opt.run()
    assert resumed_opt.last_evaluations.n_simulated == budget - cut
    assert same_history(resumed.history, runs[0].history)

    if better is None:
        return
    random = [RandomSearch(Bowl(), budget, seed, progress=False).run().best_y for seed in seeds]
    best = [run.best_y for run in runs]
    assert np.median(best) < better * np.median(random), (best, random)
