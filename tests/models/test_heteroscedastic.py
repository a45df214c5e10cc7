"""Tests of stormbo.models.heteroscedastic: MLH-GP, Algorithm 2 of the paper."""

import math
import warnings

import pytest
import torch
from botorch.acquisition import (
    ExpectedImprovement,
    LogExpectedImprovement,
    qExpectedImprovement,
    qKnowledgeGradient,
    qLogExpectedImprovement,
    qLogNoisyExpectedImprovement,
    qNegIntegratedPosteriorVariance,
    qNoisyExpectedImprovement,
)
from botorch.exceptions.warnings import NumericsWarning
from botorch.fit import fit_gpytorch_mll
from botorch.optim import optimize_acqf
from botorch.sampling import SobolQMCNormalSampler

from stormbo.models import HomoscedasticGP, MostLikelyHeteroscedasticGP
from stormbo.models.heteroscedastic import log_variance_bias

N_FRESH = 4000


def _f1(X):
    return torch.sin(2 * math.pi * X[:, :1])


def _sd1(X):  # noise std grows 51-fold over [0, 1]
    return 0.02 + X[:, :1] ** 2


def _f4(X):
    return torch.sin(2 * math.pi * X[:, :1]) + torch.cos(3 * X[:, 1:2]) + X[:, 2:3] ** 2


def _sd4(X):  # depends on the first two inputs only
    return 0.02 + 0.5 * X[:, :1] ** 2 + 0.3 * X[:, 1:2]


def _const(X):
    return torch.full_like(X[:, :1], 0.1)


def _sample(f, sd, n, d, seed):
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(n, d, dtype=torch.double, generator=g)
    return X, f(X) + sd(X) * torch.randn(n, 1, dtype=torch.double, generator=g)


def _noise_std_error(model, sd, X):
    """Mean relative error of the predicted noise std over ``X``."""
    truth = sd(X)
    return ((model.noise_variance(X).sqrt() - truth).abs() / truth).mean().item()


def _coverage(model, f, sd, d, seed):
    """Fraction of fresh draws inside the 95% predictive interval."""
    X, Y = _sample(f, sd, N_FRESH, d, seed)
    with torch.no_grad():
        post = model.posterior(X, observation_noise=True)
    inside = (Y - post.mean).abs() <= 1.959964 * post.variance.sqrt()
    return inside.double().mean().item()


@pytest.fixture(scope="module")
def one_d():
    X, Y = _sample(_f1, _sd1, 200, 1, seed=0)
    return X, Y, MostLikelyHeteroscedasticGP(X, Y).fit(), HomoscedasticGP(X, Y).fit()


GRID = torch.linspace(0, 1, 101, dtype=torch.double).unsqueeze(-1)


# ------------------------------------------------------------ figures of merit
# Each threshold holds on several data sets (seeds), not on one.
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_1d_noise_std_error_and_coverage(one_d, seed):
    if seed == 0:
        _, _, mlh, homo = one_d
    else:
        X, Y = _sample(_f1, _sd1, 200, 1, seed=20 + seed)
        mlh, homo = MostLikelyHeteroscedasticGP(X, Y).fit(), HomoscedasticGP(X, Y).fit()
    err_mlh = _noise_std_error(mlh, _sd1, GRID)
    err_homo = _noise_std_error(homo, _sd1, GRID)
    cov = _coverage(mlh, _f1, _sd1, 1, seed=100 + seed)
    assert err_mlh < 0.35
    assert err_homo >= 2 * err_mlh
    assert 0.90 <= cov <= 0.985


def test_1d_convergence_is_recorded(one_d):
    _, _, mlh, _ = one_d
    assert mlh.converged_
    assert 1 <= mlh.n_iterations_ <= mlh.max_iter
    assert len(mlh.convergence_history_) == mlh.n_iterations_
    assert mlh.convergence_history_[-1] < mlh.tol <= min(mlh.convergence_history_[:-1])


def test_iteration_cap():
    X, Y = _sample(_f1, _sd1, 60, 1, seed=1)
    m = MostLikelyHeteroscedasticGP(X, Y, max_iter=1).fit()
    assert m.n_iterations_ == 1 and len(m.convergence_history_) == 1
    assert not m.converged_  # the first pass moves far from GP1's constant noise


@pytest.mark.parametrize("seed", [2, 30, 36])
def test_constant_noise_is_not_made_heteroscedastic(seed):
    # GP2 is fitted to log squared residuals (variance up to 4.9 each): on constant
    # noise its max/min std over the grid came out 1.00, 1.34 and 1.52 on these seeds
    # (the single seed 2 of an earlier version of this test hid that), against 51 for
    # the heteroscedastic truth of the 1-D test.
    X, Y = _sample(_f1, _const, 200, 1, seed=seed)
    m = MostLikelyHeteroscedasticGP(X, Y).fit()
    std = m.noise_variance(GRID).sqrt()
    assert (std.max() / std.min()).item() < 1.75
    assert _noise_std_error(m, _const, GRID) < 0.15


@pytest.mark.parametrize("seed", [3, 31])
def test_d4_heteroscedastic(seed):
    X, Y = _sample(_f4, _sd4, 200, 4, seed=seed)
    mlh = MostLikelyHeteroscedasticGP(X, Y).fit()
    homo = HomoscedasticGP(X, Y).fit()
    Xt = torch.rand(2000, 4, dtype=torch.double, generator=torch.Generator().manual_seed(4))
    err_mlh, err_homo = _noise_std_error(mlh, _sd4, Xt), _noise_std_error(homo, _sd4, Xt)
    cov = _coverage(mlh, _f4, _sd4, 4, seed=101)
    assert err_mlh < 0.5
    assert err_mlh < 0.6 * err_homo
    assert 0.85 <= cov <= 0.99


@pytest.mark.parametrize("seed", [5, 32])
def test_d4_constant_noise(seed):
    X, Y = _sample(_f4, _const, 200, 4, seed=seed)
    m = MostLikelyHeteroscedasticGP(X, Y).fit()
    Xt = torch.rand(2000, 4, dtype=torch.double, generator=torch.Generator().manual_seed(6))
    std = m.noise_variance(Xt).sqrt()
    assert (std.max() / std.min()).item() < 1.5
    assert _noise_std_error(m, _const, Xt) < 0.2


@pytest.mark.parametrize("seed", [7])
def test_d11_more_data(seed):
    X, Y = _sample(_f4, _sd4, 200, 11, seed=seed)
    mlh = MostLikelyHeteroscedasticGP(X, Y).fit()
    homo = HomoscedasticGP(X, Y).fit()
    Xt = torch.rand(2000, 11, dtype=torch.double, generator=torch.Generator().manual_seed(8))
    err_mlh, err_homo = _noise_std_error(mlh, _sd4, Xt), _noise_std_error(homo, _sd4, Xt)
    cov = _coverage(mlh, _f4, _sd4, 11, seed=102)
    assert err_mlh < 0.6
    assert err_mlh < 0.75 * err_homo
    assert 0.80 <= cov <= 0.99


def test_d11_bo_budget_with_qlognei():
    # n = 30 in d = 11, the epsilon scenario's budget: fits, predicts, and drives qLogNEI.
    X, Y = _sample(_f4, _sd4, 30, 11, seed=9)
    m = MostLikelyHeteroscedasticGP(X, Y).fit()
    assert 1 <= m.n_iterations_ <= m.max_iter
    nv = m.noise_variance(X)
    assert nv.shape == (30, 1) and torch.all(torch.isfinite(nv)) and torch.all(nv > 0)
    bounds = torch.stack([torch.zeros(11), torch.ones(11)]).double()
    cand, value = optimize_acqf(
        qLogNoisyExpectedImprovement(m, X), bounds=bounds, q=2, num_restarts=2,
        raw_samples=16, options={"seed": 0, "maxiter": 20},
    )
    assert cand.shape == (2, 11) and torch.isfinite(value)


# -------------------------------------------------------- posterior contract
def test_posterior_equals_the_exact_gp_by_hand(one_d, by_hand):
    # Oracle: the textbook formulas (conftest) for GP3 with R = diag(r(x_i)) and for the
    # mean of GP2 (the log noise), with the fitted hyperparameters; r(X) = exp(mu_GP2(X)).
    X, Y, m, _ = one_d
    Xt = torch.tensor([[0.05], [0.5], [0.97]], dtype=torch.double)
    gp2 = m.noise_model
    t = gp2.outcome_transform.untransform(gp2.train_targets.unsqueeze(-1))[0]
    log_r, _ = by_hand(gp2, X, t, gp2.likelihood.noise.detach().expand(X.shape[0]), Xt)
    r = log_r.exp()
    mean, cov = by_hand(m, X, Y, m.likelihood.noise.detach(), Xt)
    lat = m.posterior(Xt)
    obs = m.posterior(Xt, observation_noise=True)
    assert torch.allclose(m.noise_variance(Xt).reshape(-1), r, rtol=1e-6)
    assert torch.allclose(lat.mean.reshape(-1), mean, rtol=1e-8)
    assert torch.allclose(obs.mean, lat.mean)
    assert torch.allclose(obs.variance.reshape(-1), cov.diagonal() + r, rtol=1e-6)
    # Input-dependent, unlike BoTorch's fixed-noise SingleTaskGP (mean training noise).
    assert r[-1] > 100 * r[0]
    batched = m.posterior(torch.rand(5, 3, 1, dtype=torch.double), observation_noise=True)
    assert batched.mean.shape == batched.variance.shape == (5, 3, 1)


def test_noise_variance_in_original_units(one_d):
    X, Y, m, _ = one_d
    scaled = MostLikelyHeteroscedasticGP(X, 1000.0 * Y - 3e4).fit()
    assert scaled.n_iterations_ == m.n_iterations_
    nv, nv_scaled = m.noise_variance(GRID), scaled.noise_variance(GRID)
    assert torch.allclose(nv_scaled, 1e6 * nv, rtol=1e-4)
    err = ((nv_scaled.sqrt() / 1000.0 - _sd1(GRID)).abs() / _sd1(GRID)).mean().item()
    assert err < 0.35


def test_structure(one_d):
    X, _, m, _ = one_d
    assert m.num_outputs == 1 and m.batch_shape == torch.Size([])
    assert isinstance(m.noise_model, HomoscedasticGP)
    assert all(p.dtype == torch.double for p in m.parameters())
    # GP2's parameters are frozen while GP3's kernel is fitted.
    assert not any(p.requires_grad for p in m.noise_model.parameters())
    assert m.posterior(X[:3].float()).mean.dtype == torch.double


def test_noiseless_data_fit_is_quiet():
    # Noiseless data in small units: latent variances at the training points fall below
    # gpytorch's 1e-10, where ``posterior(X).variance`` would warn.
    X = torch.linspace(0, 1, 30, dtype=torch.double).unsqueeze(-1)
    Y = 1e-3 * torch.sin(6 * X)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = MostLikelyHeteroscedasticGP(X, Y).fit()
    nv = m.noise_variance(X)
    assert torch.all(nv < 1e-3 * Y.var())


def test_not_fitted_raises():
    X, Y = _sample(_f1, _sd1, 10, 1, seed=10)
    m = MostLikelyHeteroscedasticGP(X, Y)
    with pytest.raises(RuntimeError, match=r"not fitted: call \.fit\(\) first"):
        m.noise_variance(X)
    with pytest.raises(RuntimeError, match="not fitted"):
        m.posterior(X, observation_noise=True)


# ----------------------------------------------------------- reproducibility
def test_same_seed_same_model_different_seed_differs():
    X, Y = _sample(_f1, _sd1, 80, 1, seed=11)
    a = MostLikelyHeteroscedasticGP(X, Y, seed=3).fit()
    b = MostLikelyHeteroscedasticGP(X, Y, seed=3).fit()
    c = MostLikelyHeteroscedasticGP(X, Y, seed=4).fit()
    pa, pb = a.posterior(GRID, observation_noise=True), b.posterior(GRID, observation_noise=True)
    assert torch.equal(pa.mean, pb.mean) and torch.equal(pa.variance, pb.variance)
    assert torch.equal(a.noise_variance(GRID), b.noise_variance(GRID))
    assert a.convergence_history_ == b.convergence_history_
    assert not torch.equal(a.noise_variance(GRID), c.noise_variance(GRID))


# ----------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"train_Y": torch.tensor([[0.0], [float("nan")], [1.0]])}, "train_Y contains NaN"),
        ({"train_Y": torch.rand(4, 1)}, "train_X has 3 rows but train_Y has 4"),
        ({"train_X": torch.rand(1, 2), "train_Y": torch.rand(1, 1)}, "At least 2"),
        ({"train_X": torch.rand(3, 2, 1)}, "train_X must be a 2-D n x d"),
        ({"n_samples": 0}, "n_samples must be a positive integer, got 0"),
        ({"max_iter": 0}, "max_iter must be a positive integer, got 0"),
        ({"tol": 0.0}, "tol must be a number > 0, got 0.0"),
    ],
)
def test_bad_input_raises_value_error(kwargs, match):
    args = {"train_X": torch.rand(3, 2), "train_Y": torch.rand(3, 1), **kwargs}
    with pytest.raises(ValueError, match=match):
        MostLikelyHeteroscedasticGP(**args)


# --------------------------------------------------------------- log bias
def test_log_variance_bias():
    rho = torch.tensor([0.0, 0.3, 1.0], dtype=torch.double)
    b = log_variance_bias(rho)
    assert abs(b[0].item() - (-math.log(2) - 0.5772156649)) < 2e-3  # E[log chi2_1]
    assert b[2].item() == 0.0
    a = torch.randn(1_000_000, dtype=torch.double, generator=torch.Generator().manual_seed(0))
    mc = torch.log(0.7 * a**2 + 0.3).mean().item()
    assert abs(b[1].item() - mc) < 5e-3
    assert torch.all(torch.diff(log_variance_bias(torch.linspace(0, 1, 11))) > 0)


# --------------------------------------------------------- with acquisitions
@pytest.fixture(scope="module")
def small_4d():
    X, Y = _sample(_f4, _sd4, 40, 4, seed=12)
    return X, Y, MostLikelyHeteroscedasticGP(X, Y).fit()


@pytest.mark.parametrize(
    ("acqf_cls", "q", "legacy"),
    [
        (LogExpectedImprovement, 1, False),
        (ExpectedImprovement, 1, True),
        (qLogExpectedImprovement, 3, False),
        (qExpectedImprovement, 2, True),
        (qLogNoisyExpectedImprovement, 3, False),
        (qNoisyExpectedImprovement, 2, True),
    ],
)
def test_every_acquisition_optimizes(small_4d, acqf_cls, q, legacy):
    X, Y, m = small_4d
    bounds = torch.stack([torch.zeros(4), torch.ones(4)]).double()
    noisy = acqf_cls in (qLogNoisyExpectedImprovement, qNoisyExpectedImprovement)
    arg = X if noisy else Y.max()
    if legacy:  # BoTorch's own advice to use the Log variants
        with pytest.warns(NumericsWarning):
            acqf = acqf_cls(m, arg)
    else:
        acqf = acqf_cls(m, arg)
    cand, value = optimize_acqf(
        acqf, bounds=bounds, q=q, num_restarts=2, raw_samples=16,
        options={"seed": 0, "maxiter": 30},
    )
    assert cand.shape == (q, 4)
    assert torch.all((cand >= 0) & (cand <= 1)) and torch.isfinite(value)


def _f_steep(X):  # falls from 2.4 to 1 over the first 5% of the range, flat after it
    return 1.0 + 1.4 * torch.exp(-X[:, :1] / 0.015)


def _sd_steep(X):  # 0.2 at 0, 0.002 near 0.15, then 0.02: like the valve of UncertainTheta
    return 0.002 + 0.2 * torch.exp(-X[:, :1] / 0.04) + 0.02 * (1 - torch.exp(-X[:, :1] / 0.15))


@pytest.mark.parametrize("seed", [11, 34, 35])
def test_input_warping_keeps_a_steep_mean_out_of_the_noise(seed):
    # The UQ experiment's shape: a stationary kernel explains the steep drop as noise.
    X, Y = _sample(_f_steep, _sd_steep, 200, 1, seed=seed)
    plain = MostLikelyHeteroscedasticGP(X, Y, bounds=torch.tensor([[0.0], [1.0]])).fit()
    warped = MostLikelyHeteroscedasticGP(X, Y, bounds=torch.tensor([[0.0], [1.0]]), input_warping=True).fit()
    err_plain, err_warped = _noise_std_error(plain, _sd_steep, GRID), _noise_std_error(warped, _sd_steep, GRID)
    cov = _coverage(warped, _f_steep, _sd_steep, 1, seed=103)
    # Measured: warped 0.16, 0.12, 0.11 against plain 0.38, 0.13, 0.32 on these seeds
    # (the warp is not always far better: on seed 34 the plain fit was good too).
    assert err_warped < 0.2 and err_warped <= err_plain
    assert 0.85 <= cov <= 0.99
    assert warped.noise_model.input_warping and warped.input_warping
    # The warp was learned, not left at its prior median (the identity).
    c0 = warped.input_transform.concentration0.detach()
    c1 = warped.input_transform.concentration1.detach()
    assert (c0 - 1).abs().max() > 0.05 or (c1 - 1).abs().max() > 0.05


# ------------------------------------------------------ BoTorch conventions
def test_botorch_keyword_conventions_and_fit_gpytorch_mll():
    X, Y = _sample(_f1, _sd1, 40, 1, seed=13)
    with pytest.raises(TypeError):  # bounds is keyword-only, not in train_Yvar's place
        MostLikelyHeteroscedasticGP(X, Y, torch.tensor([[0.0], [1.0]]))
    a = MostLikelyHeteroscedasticGP(X, Y, max_iter=2).fit()
    b = MostLikelyHeteroscedasticGP(X, Y, max_iter=2)
    # BoTorch's entry point runs Algorithm 2 (the custom_fit protocol), as .fit() does.
    mll = fit_gpytorch_mll(b.mll)
    assert mll.model is b and not b.training and b.n_iterations_ == a.n_iterations_
    assert a.convergence_history_ == b.convergence_history_
    assert torch.equal(a.noise_variance(GRID), b.noise_variance(GRID))
    assert torch.equal(a.posterior(GRID).mean, b.posterior(GRID).mean)


# ------------------------------------------------------ fantasies, conditioning
@pytest.fixture(scope="module")
def small_1d():
    X, Y = _sample(_f1, _sd1, 40, 1, seed=14)
    return X, Y, MostLikelyHeteroscedasticGP(X, Y, bounds=torch.tensor([[0.0], [1.0]])).fit()


X_NEW = torch.tensor([[0.1], [0.9]], dtype=torch.double)


def test_fantasy_noise_is_r_of_x(small_1d):
    # Oracles: the fantasy model's likelihood noise at the new points, and the
    # information identity of Gaussian conditioning, Sigma_1^-1 = Sigma_0^-1 + R^-1,
    # from the latent covariances at the two points before and after.
    _, _, m = small_1d
    r = m.noise_variance(X_NEW).reshape(-1)
    assert r[1] > 10 * r[0]  # far from the mean training noise at one point at least
    f = m.fantasize(X_NEW, SobolQMCNormalSampler(torch.Size([3]), seed=0))
    scale = m.outcome_transform.stdvs.reshape(()) ** 2
    noise = f.likelihood.noise.detach()
    assert torch.allclose((noise[..., -2:] * scale).expand(3, 2), r.expand(3, 2), rtol=1e-9)
    S0 = m.posterior(X_NEW).distribution.covariance_matrix
    S1 = f.posterior(X_NEW).distribution.covariance_matrix[0]
    R = torch.linalg.inv(torch.linalg.inv(S1) - torch.linalg.inv(S0))
    assert torch.allclose(R, torch.diag(r), rtol=1e-4, atol=1e-6 * r.max().item())


@pytest.mark.parametrize("shape", [(2, 1), (4, 2, 1)])
def test_fantasy_posterior_with_observation_noise(small_1d, shape):
    _, _, m = small_1d
    Xf = torch.rand(*shape, dtype=torch.double, generator=torch.Generator().manual_seed(1))
    f = m.fantasize(Xf, SobolQMCNormalSampler(torch.Size([3]), seed=0))
    Xt = torch.rand(*shape[:-2], 5, 1, dtype=torch.double)
    lat, obs = f.posterior(Xt), f.posterior(Xt, observation_noise=True)
    assert obs.variance.shape == (3, *shape[:-2], 5, 1)
    assert torch.allclose(obs.variance - lat.variance, m.noise_variance(Xt).expand_as(lat.variance), rtol=1e-9)


def test_conditioning_keeps_every_copy_of_the_data(small_1d):
    X, Y, m = small_1d
    Y_new = torch.tensor([[0.5], [-0.2]], dtype=torch.double)
    c = m.condition_on_observations(X_NEW, Y_new)
    assert torch.equal(c._train_X, torch.cat([X, X_NEW]))
    assert torch.equal(c._train_Y, torch.cat([Y, Y_new]))
    tf = c.outcome_transform
    assert torch.allclose(c.train_targets, ((c._train_Y - tf.means) / tf.stdvs).reshape(-1), rtol=1e-12)
    assert torch.allclose(c.train_inputs[0], c.input_transform(c._train_X), rtol=1e-12)
    scale = tf.stdvs.reshape(()) ** 2
    assert torch.allclose(c.likelihood.noise[-2:] * scale, m.noise_variance(X_NEW).reshape(-1), rtol=1e-9)
    # A fantasy batch: the copies in original units are batched like train_targets.
    f = m.fantasize(X_NEW, SobolQMCNormalSampler(torch.Size([4]), seed=0))
    assert f._train_Y.shape == (4, 42, 1) and f._train_X.shape[-2:] == (42, 1)
    assert torch.allclose(f.train_targets, ((f._train_Y - tf.means) / tf.stdvs).squeeze(-1), rtol=1e-12)


def test_qnipv_q2_equals_the_integrated_variance_by_hand(small_1d, by_hand):
    # Oracle: the latent variance on the grid after adding X with noise r(X), by hand.
    X, Y, m = small_1d
    grid = torch.linspace(0, 1, 25, dtype=torch.double).unsqueeze(-1)
    acqf = qNegIntegratedPosteriorVariance(m, mc_points=grid)
    value = acqf(X_NEW.unsqueeze(0)).item()
    scale = m.outcome_transform.stdvs.reshape(()) ** 2
    noise = torch.cat([m.likelihood.noise.detach(), m.noise_variance(X_NEW).reshape(-1) / scale])
    X_all = torch.cat([X, X_NEW])
    _, cov = by_hand(m, X_all, torch.zeros(42, 1, dtype=torch.double), noise, grid)
    assert math.isclose(value, -cov.diagonal().mean().item(), rel_tol=1e-6)
    with warnings.catch_warnings():  # BoTorch's restart notice on an ABNORMAL line search
        warnings.filterwarnings("ignore", "Optimization failed", RuntimeWarning)
        cand, best = optimize_acqf(acqf, bounds=torch.tensor([[0.0], [1.0]], dtype=torch.double), q=2,
                                   num_restarts=2, raw_samples=16, options={"seed": 0, "maxiter": 20})
    assert cand.shape == (2, 1) and best.item() >= value - 1e-9  # at least as good as X_NEW


def test_qkg_q2_runs_on_the_fantasy_models(small_1d, by_hand):
    # Oracle: qKG at a point is the mean, over the fantasies, of the fantasy posterior
    # means at the fantasy points, computed here by hand from the same fantasy draws.
    X, Y, m = small_1d
    acqf = qKnowledgeGradient(m, num_fantasies=4)
    X_full = torch.cat([X_NEW, torch.tensor([[0.3], [0.4], [0.5], [0.6]], dtype=torch.double)])
    value = acqf(X_full.unsqueeze(0)).item()
    scale = m.outcome_transform.stdvs.reshape(()) ** 2
    r_std = m.noise_variance(X_NEW) / scale
    Y_f = acqf.sampler(m.posterior(X_NEW, observation_noise=r_std)).reshape(4, 2, 1)
    noise = torch.cat([m.likelihood.noise.detach(), r_std.reshape(-1)])
    means = [by_hand(m, torch.cat([X, X_NEW]), torch.cat([Y, Y_f[i]]), noise, X_full[2 + i:3 + i])[0]
             for i in range(4)]
    assert math.isclose(value, torch.cat(means).mean().item(), rel_tol=1e-6)
    cand, best = optimize_acqf(acqf, bounds=torch.tensor([[0.0], [1.0]], dtype=torch.double), q=2,
                               num_restarts=2, raw_samples=16, options={"seed": 0, "maxiter": 20})
    assert cand.shape == (2, 1) and torch.isfinite(best)
