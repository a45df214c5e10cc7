import shutil
import warnings

import numpy as np
import pytest
import torch
from botorch.fit import fit_gpytorch_mll
from botorch.models import SingleTaskGP
from botorch.models.transforms.input import Normalize
from botorch.models.transforms.outcome import Standardize
from gpytorch.mlls import ExactMarginalLogLikelihood
from scipy.stats import spearmanr

from stormbo.acquisition.composite import composite_acquisition
from stormbo.models.composite import bilog, fit_terms
from stormbo.optim import BayesianOptimization
from stormbo.scenarios import Theta
from tests.optim.conftest import Branin, same_history

FAST = {"num_restarts": 2, "raw_samples": 32, "mc_samples": 64, "progress": False}


class Parts(Branin):
    """A known sum of three named terms (an x0 part, an x1 part with a penalty wall, the
    offset 1); its minimum is 1 at (0.72, 0.41)."""

    term_names = ("a", "b", "offset")

    def terms(self, X):
        X = np.asarray(X, dtype=np.float64)
        a = 100.0 * (X[:, 0] - 0.72) ** 2
        b = 1e3 * np.maximum(X[:, 1] - 0.6, 0.0) + 10.0 * (X[:, 1] - 0.41) ** 2
        return np.column_stack([a, b, np.ones(len(X))])

    def __call__(self, X):
        self.calls += len(X)
        return torch.as_tensor(self.terms(np.asarray(X)).sum(1)).unsqueeze(-1)


def test_the_default_mc_samples_are_128_for_composite_and_256_for_the_scalar_gp():
    assert BayesianOptimization(Parts(), budget=10, progress=False).mc_samples == 128
    assert BayesianOptimization(Parts(), budget=10, composite=False, progress=False).mc_samples == 256
    assert BayesianOptimization(Branin(), budget=10, q=2, progress=False).mc_samples == 256  # no terms
    assert BayesianOptimization(Parts(), budget=10, mc_samples=32, progress=False).config()["mc_samples"] == 32


def test_the_term_gps_reproduce_the_data_and_leave_constant_terms_out():
    rng = np.random.default_rng(0)
    X = rng.random((12, 2))
    T = Parts().terms(X)
    y = T.sum(1)
    fitted = fit_terms(X, T, np.array([[0.0, 0.0], [1.0, 1.0]]), seed=0)
    assert fitted.kept.tolist() == [0, 1] and fitted.constant == 1.0  # the offset is constant: not modelled
    assert fitted.model.num_outputs == 2
    # the joint fit reaches each term's own optimum: BoTorch's MAP fit of a GP of that term alone
    mll = ExactMarginalLogLikelihood(fitted.model.likelihood, fitted.model).train()
    with torch.no_grad():
        joint = mll(fitted.model(*fitted.model.train_inputs), fitted.model.train_targets)  # one per term
    for k in range(2):
        alone = SingleTaskGP(torch.as_tensor(X), bilog(torch.as_tensor(T[:, k:k + 1])),
                             input_transform=Normalize(d=2), outcome_transform=Standardize(m=1))
        alone_mll = fit_gpytorch_mll(ExactMarginalLogLikelihood(alone.likelihood, alone)).train()
        with torch.no_grad():
            best = alone_mll(alone(*alone.train_inputs), alone.train_targets)
        assert float(joint[k]) >= float(best) - 2e-3  # as high as the term's own MAP fit (or higher)
    fitted.model.eval()
    with torch.no_grad():  # the sum of the posterior means at the data: back to each evaluation's value
        mean = fitted.model.posterior(torch.as_tensor(X)).mean.unsqueeze(0)
        value = fitted.objective()(mean).squeeze(0)
    np.testing.assert_allclose(value.numpy(), -bilog(torch.as_tensor(y)).numpy(), atol=0.15)  # within ~15%
    assert spearmanr(value.numpy(), -y).statistic > 0.95
    acq = composite_acquisition(fitted, "logei", X, y, mc_samples=64, seed=0)
    assert float(acq.best_f) == -np.log1p(y.min())
    for array in (X, T, y):  # read-only arrays (e.g. views of a pandas frame) are taken without a warning
        array.flags.writeable = False
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = fit_terms(X, T, np.array([[0.0, 0.0], [1.0, 1.0]]), seed=0)
        for name in ("logei", "qlognei"):
            composite_acquisition(again, name, X, y, mc_samples=64, seed=0)
    T = T.copy()
    with pytest.raises(ValueError, match="unknown"):
        T[3, 1] = np.nan
        fit_terms(X, T, np.array([[0.0, 0.0], [1.0, 1.0]]), seed=0)


def test_composite_bo_is_seeded_and_finds_the_known_sums_minimum():
    a = BayesianOptimization(Parts(), budget=10, seed=3, composite=True, **FAST).run()
    b = BayesianOptimization(Parts(), budget=10, seed=3, composite=True, **FAST).run()
    assert same_history(a.history, b.history)
    sobol = BayesianOptimization(Parts(), budget=10, seed=3, **FAST).initial_design()
    assert np.array_equal(a.history[["x_0", "x_1"]].to_numpy()[:5], sobol)  # the same design as BO's
    assert a.history["y"][:5].min() > 2.0 and a.best_y < 1.1  # the minimum is 1.0


def test_composite_qlognei_is_the_same_run_whatever_ran_before_in_the_process():
    # its pruning of the baseline draws samples; unseeded (BoTorch's default) they followed torch's
    # global generator, and a run differed from the same run made after another
    runs = []
    for state in (0, 1):
        torch.manual_seed(state)
        torch.rand(state + 1)
        runs.append(BayesianOptimization(Parts(), budget=12, seed=7, q=2, acquisition="qlognei", **FAST).run())
    assert same_history(*(r.history for r in runs))


def test_composite_bo_on_theta_resumes_bit_for_bit(tmp_path):
    with Theta(max_workers=0) as theta:
        full = BayesianOptimization(theta, budget=8, seed=1, composite=True, out=tmp_path / "full", **FAST).run()
        cut = tmp_path / "cut"
        shutil.copytree(tmp_path / "full", cut)
        (cut / "result.json").unlink()
        lines = (cut / "evaluations.csv").read_text().splitlines(keepends=True)
        (cut / "evaluations.csv").write_text("".join(lines[:7]) + lines[7][:9])  # 6 kept, a line cut by a kill
        bo = BayesianOptimization(theta, budget=8, seed=1, composite=True, out=cut, resume=True, **FAST)
        resumed = bo.run()
    assert bo.last_evaluations.n_simulated == 2
    assert same_history(resumed.history, full.history)
    assert full.info["iterations"] == 3


def test_composite_is_part_of_the_run_and_refused_without_terms(branin, tmp_path):
    with pytest.raises(ValueError, match="has none"):
        BayesianOptimization(branin, budget=6, composite=True)
    with pytest.raises(ValueError, match="acquisitions"):
        BayesianOptimization(Parts(), budget=6, composite=True, acquisition="ts")
    with pytest.raises(ValueError, match="model='gp'"):
        BayesianOptimization(Parts(), budget=6, composite=True, model="mlhgp")
    assert BayesianOptimization(Parts(), budget=6, composite=True).config()["composite"] is True
    # composite=False: the scalar GP, whose run.json is that of the runs before composite existed
    assert "composite" not in BayesianOptimization(Parts(), budget=6, composite=False).config()


def test_composite_is_the_default_wherever_it_applies(branin):
    from stormbo.scenarios import UncertainTheta

    with Theta(max_workers=0) as theta:
        assert BayesianOptimization(theta, budget=6).composite  # a network's terms
        assert not BayesianOptimization(theta, budget=6, composite=False).composite
        for options in ({"model": "mlhgp"}, {"acquisition": "ts"}, {"deduplicate": False}):
            assert not BayesianOptimization(theta, budget=6, **options).composite, options
    assert BayesianOptimization(Parts(), budget=6).composite  # a plain callable with terms(X)
    assert not BayesianOptimization(branin, budget=6).composite  # no terms
    with UncertainTheta(n_storms=3, max_workers=0) as ensemble:  # a storm ensemble reports none
        assert not BayesianOptimization(ensemble, budget=6).composite
    default = BayesianOptimization(Parts(), budget=8, seed=2, **FAST).run()
    explicit = BayesianOptimization(Parts(), budget=8, seed=2, composite=True, **FAST).run()
    assert same_history(default.history, explicit.history)


def test_the_joint_fit_can_be_capped_and_the_cap_is_part_of_the_run():
    X = np.random.default_rng(0).random((12, 2))
    T = Parts().terms(X)
    bounds = np.array([[0.0, 0.0], [1.0, 1.0]])

    def mll(fitted):
        m = ExactMarginalLogLikelihood(fitted.model.likelihood, fitted.model).train()
        with torch.no_grad():
            return float(m(fitted.model(*fitted.model.train_inputs), fitted.model.train_targets).sum())

    assert mll(fit_terms(X, T, bounds, seed=0, max_steps=2)) < mll(fit_terms(X, T, bounds, seed=0)) - 1e-3
    assert BayesianOptimization(Parts(), budget=6, composite=True, composite_fit_steps=150).config()[
        "composite_fit_steps"] == 150
    assert BayesianOptimization(Parts(), budget=6).config()["composite_fit_steps"] == 150  # the default
    assert "composite_fit_steps" not in BayesianOptimization(Parts(), budget=6, composite=True,
                                                             composite_fit_steps=None).config()
    assert "composite_fit_steps" not in BayesianOptimization(Parts(), budget=6, composite=False).config()
    with pytest.raises(ValueError, match="composite_fit_steps must be a positive integer"):
        BayesianOptimization(Parts(), budget=6, composite=True, composite_fit_steps=0)
