"""Tests of stormbo.models.homoscedastic: the paper's surrogate (Section 3.1)."""

import math

import pytest
import torch
from botorch.acquisition import (
    ExpectedImprovement,
    LogExpectedImprovement,
    qExpectedImprovement,
    qLogExpectedImprovement,
    qLogNoisyExpectedImprovement,
    qNoisyExpectedImprovement,
)
from botorch.exceptions.warnings import NumericsWarning
from botorch.fit import fit_gpytorch_mll
from botorch.optim import optimize_acqf
from gpytorch.kernels import RBFKernel, ScaleKernel
from gpytorch.mlls import ExactMarginalLogLikelihood
from linear_operator.settings import cholesky_jitter

from stormbo.models import HomoscedasticGP


def _data(n=60, d=2, noise_std=0.1, seed=0, scale=1.0, shift=0.0):
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(n, d, dtype=torch.double, generator=g)
    # A smooth function with its optimum inside the domain.
    f = torch.sin(2 * math.pi * X[:, :1]) * torch.cos(math.pi * X[:, -1:])
    Y = f + noise_std * torch.randn(n, 1, dtype=torch.double, generator=g)
    return X, scale * Y + shift


@pytest.fixture(scope="module")
def fitted():
    X, Y = _data()
    return X, Y, HomoscedasticGP(X, Y).fit()


# ----------------------------------------------------------------- bad input
def test_bad_input_raises_value_error():
    # The checks themselves are tested in test_utils; the model runs them.
    with pytest.raises(ValueError, match="train_X has 5 rows but train_Y has 4"):
        HomoscedasticGP(torch.rand(5, 2), torch.rand(4, 1))
    X, Y = _data(n=10)
    with pytest.raises(ValueError, match="bounds must be a 2 x d"):
        HomoscedasticGP(X, Y, bounds=torch.tensor([0.0, 1.0]))


def test_bad_test_inputs_raise_value_error(fitted):
    _, _, gp = fitted
    with pytest.raises(ValueError, match="X must have shape batch_shape x q x 2"):
        gp.posterior(torch.rand(4, 3, dtype=torch.double))
    with pytest.raises(ValueError, match="X must have shape"):
        gp.noise_variance(torch.rand(4, dtype=torch.double))


def test_botorch_keyword_conventions():
    # Data positional, everything else keyword-only: bounds cannot land in train_Yvar's place.
    X, Y = _data(n=10)
    with pytest.raises(TypeError):
        HomoscedasticGP(X, Y, torch.tensor([[0.0, 0.0], [1.0, 1.0]]))
    gp = HomoscedasticGP(train_X=X, train_Y=Y, bounds=torch.tensor([[0.0, 0.0], [1.0, 1.0]]), seed=3)
    assert gp.seed == 3 and torch.equal(gp.bounds, torch.tensor([[0.0, 0.0], [1.0, 1.0]]).double())


# ------------------------------------------------------------------ the model
def test_structure_and_precision(fitted):
    X, _, gp = fitted
    assert gp.num_outputs == 1 and gp.batch_shape == torch.Size([])
    assert isinstance(gp.covar_module, ScaleKernel)
    assert isinstance(gp.covar_module.base_kernel, RBFKernel)
    assert gp.covar_module.base_kernel.lengthscale.shape == (1, 2)  # ARD
    iso = HomoscedasticGP(X, X[:, :1], ard=False)
    assert iso.covar_module.base_kernel.lengthscale.shape == (1, 1)
    post = gp.posterior(X[:5].float())
    assert post.mean.dtype == torch.double
    assert all(p.dtype == torch.double for p in gp.parameters())


def _mll_value(model):
    model.train()
    mll = ExactMarginalLogLikelihood(model.likelihood, model)
    with torch.no_grad():
        value = mll(model(*model.train_inputs), model.train_targets).item()
    model.eval()
    return value


def test_fit_returns_self_and_maximizes_mll(fitted):
    X, Y, _ = fitted
    gp = HomoscedasticGP(X, Y)
    before = _mll_value(gp)
    assert gp.fit() is gp
    assert not gp.training
    assert _mll_value(gp) > before + 0.1


def test_fit_through_botorch_fit_gpytorch_mll(fitted):
    # BoTorch's entry point fits the model as .fit() does (the custom_fit protocol).
    X, Y, gp = fitted
    other = HomoscedasticGP(X, Y)
    mll = other.mll
    assert isinstance(mll, ExactMarginalLogLikelihood) and mll.model is other
    assert fit_gpytorch_mll(mll) is mll and not mll.training and not other.training
    for (na, pa), (nb, pb) in zip(gp.named_parameters(), other.named_parameters()):
        assert na == nb and torch.equal(pa, pb)
    with pytest.raises(ValueError, match="takes no fitting options"):
        fit_gpytorch_mll(other.mll, optimizer_kwargs={"options": {"maxiter": 1}})


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_recovers_known_noise_in_original_units(seed):
    # Y in large units with an offset: the noise variance must come out in those units.
    # With n = 200 the maximum-likelihood noise std has a relative error of about
    # 1 / sqrt(2 n) = 5%; 15% is three of them, on each of three data sets.
    X, Y = _data(n=200, d=1, noise_std=0.1, seed=seed, scale=1000.0, shift=5e4)
    gp = HomoscedasticGP(X, Y).fit()
    nv = gp.noise_variance(torch.rand(7, 1, dtype=torch.double))
    assert nv.shape == (7, 1)
    assert torch.all(nv == nv[0])
    std = nv[0].sqrt().item()
    assert abs(std - 100.0) / 100.0 < 0.15, std


def test_posterior_equals_the_exact_gp_by_hand(fitted, by_hand):
    # Oracle: the textbook GP formulas with the fitted hyperparameters (conftest).
    X, Y, gp = fitted
    Xt = torch.rand(6, 2, dtype=torch.double, generator=torch.Generator().manual_seed(3))
    noise = gp.likelihood.noise.detach().reshape(()).expand(X.shape[0])
    mean, cov = by_hand(gp, X, Y, noise, Xt)
    lat = gp.posterior(Xt)
    obs = gp.posterior(Xt, observation_noise=True)
    scale = gp.outcome_transform.stdvs.reshape(()) ** 2
    assert torch.allclose(lat.mean.reshape(-1), mean, rtol=1e-8)
    assert torch.allclose(lat.distribution.covariance_matrix, cov, rtol=1e-6, atol=1e-12)
    assert torch.allclose(obs.mean, lat.mean)
    assert torch.allclose(obs.variance.reshape(-1), cov.diagonal() + noise[0] * scale, rtol=1e-6)
    batched = gp.posterior(Xt.reshape(2, 3, 2), observation_noise=True)
    assert torch.allclose(batched.variance.reshape(-1), obs.variance.reshape(-1), rtol=1e-9)


def test_same_seed_same_model():
    X, Y = _data(n=40, seed=4)
    a = HomoscedasticGP(X, Y, seed=7).fit()
    b = HomoscedasticGP(X, Y, seed=7).fit()
    for (na, pa), (nb, pb) in zip(a.named_parameters(), b.named_parameters()):
        assert na == nb and torch.equal(pa, pb)
    Xt = torch.rand(10, 2, dtype=torch.double)
    assert torch.equal(a.posterior(Xt).mean, b.posterior(Xt).mean)
    assert torch.equal(a.posterior(Xt).variance, b.posterior(Xt).variance)


def test_fit_and_posterior_leave_global_state_alone():
    X, Y = _data(n=20, seed=5)
    threads, jitter = torch.get_num_threads(), cholesky_jitter.value(torch.double)
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    gp = HomoscedasticGP(X, Y, input_warping=True).fit()  # the warp has priors: a seeded fit
    assert torch.equal(torch.rand(3), expected)
    gp.fit_jitter_ = 1e-4
    gp.posterior(X[:4]).rsample(torch.Size([2]))
    assert torch.get_num_threads() == threads
    assert cholesky_jitter.value(torch.double) == jitter


def test_noiseless_duplicated_data_fits():
    X = torch.linspace(0, 1, 30, dtype=torch.double).unsqueeze(-1)
    X = torch.cat([X, X])
    gp = HomoscedasticGP(X, torch.sin(6 * X)).fit()
    post = gp.posterior(X[:30])
    assert torch.allclose(post.mean, torch.sin(6 * X[:30]), atol=1e-3)


# --------------------------------------------------------- with acquisitions
@pytest.mark.parametrize(
    ("acqf_cls", "q", "legacy"),
    [
        (LogExpectedImprovement, 1, False),
        (ExpectedImprovement, 1, True),
        (qLogExpectedImprovement, 2, False),
        (qExpectedImprovement, 2, True),
        (qLogNoisyExpectedImprovement, 2, False),
        (qNoisyExpectedImprovement, 2, True),
    ],
)
def test_every_acquisition_optimizes(fitted, acqf_cls, q, legacy):
    X, Y, gp = fitted
    bounds = torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.double)
    noisy = acqf_cls in (qLogNoisyExpectedImprovement, qNoisyExpectedImprovement)
    arg = X if noisy else Y.max()
    if legacy:  # BoTorch's own advice to use the Log variants
        with pytest.warns(NumericsWarning):
            acqf = acqf_cls(gp, arg)
    else:
        acqf = acqf_cls(gp, arg)
    cand, value = optimize_acqf(
        acqf, bounds=bounds, q=q, num_restarts=2, raw_samples=16,
        options={"seed": 0, "maxiter": 30},
    )
    assert cand.shape == (q, 2)
    assert torch.all((cand >= 0) & (cand <= 1))
    assert torch.isfinite(value)


def test_dim_scaled_priors_are_botorchs_default_single_task_gp():
    # oracle: BoTorch's own SingleTaskGP, whose default since 0.12 is the dim-scaled prior
    # (Hvarfner et al. 2024), fitted by BoTorch's fit_gpytorch_mll on the same data
    from botorch.models import SingleTaskGP
    from botorch.models.transforms.input import Normalize
    from botorch.models.transforms.outcome import Standardize

    X, Y = _data(n=25, d=3, seed=4)
    bounds = torch.stack([torch.zeros(3), torch.ones(3)]).double()
    ours = HomoscedasticGP(X, Y, bounds=bounds, priors="dim-scaled").fit()
    prior = ours.covar_module.lengthscale_prior
    assert prior.loc.item() == pytest.approx(math.sqrt(2) + math.log(3) / 2)
    assert prior.scale.item() == pytest.approx(math.sqrt(3))
    theirs = SingleTaskGP(X, Y, input_transform=Normalize(d=3, bounds=bounds), outcome_transform=Standardize(m=1))
    fit_gpytorch_mll(ExactMarginalLogLikelihood(theirs.likelihood, theirs))
    assert torch.allclose(ours.covar_module.lengthscale, theirs.covar_module.lengthscale, rtol=1e-3)
    assert torch.allclose(ours.likelihood.noise, theirs.likelihood.noise, rtol=1e-3)
    test_X = torch.rand(7, 3, dtype=torch.double, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        a, b = ours.posterior(test_X), theirs.posterior(test_X)
    assert torch.allclose(a.mean, b.mean, rtol=1e-4, atol=1e-6)
    assert torch.allclose(a.variance, b.variance, rtol=1e-3, atol=1e-8)


def test_dim_scaled_priors_keep_irrelevant_lengthscales_in_the_prior_interval():
    # few points in d = 6 on a function of x_0 alone: maximum likelihood sends the
    # lengthscales of the five irrelevant inputs off to 1e5 (a flat direction of the
    # likelihood); the prior keeps them inside its central 95% interval exp(loc +- 1.96 scale)
    g = torch.Generator().manual_seed(0)
    X = torch.rand(8, 6, dtype=torch.double, generator=g)
    Y = torch.sin(6 * X[:, :1])
    ml = HomoscedasticGP(X, Y).fit().covar_module.base_kernel.lengthscale.detach().reshape(-1)
    mp = HomoscedasticGP(X, Y, priors="dim-scaled").fit().covar_module.lengthscale.detach().reshape(-1)
    loc, scale = math.sqrt(2) + math.log(6) / 2, math.sqrt(3)
    assert ml[1:].min() > 1e3
    assert (mp[1:] > math.exp(loc - 1.96 * scale)).all() and (mp[1:] < math.exp(loc + 1.96 * scale)).all()


def test_unknown_priors_are_refused():
    X, Y = _data(n=5)
    with pytest.raises(ValueError, match="priors must be one of"):
        HomoscedasticGP(X, Y, priors="hvarfner")
