"""Shared by the model tests: an exact GP computed by hand (one torch thread: tests/conftest.py)."""

import pytest
import torch


def exact_gp(model, train_X, train_Y, noise, X):
    r"""Latent mean (``q``) and covariance (``q x q``) at ``X`` of an exact GP, by hand.

    The textbook formulas with ``torch.linalg.solve``: ``m + k(X, T) (K + R)^-1 (y - m)``
    and ``k(X, X) - k(X, T) (K + R)^-1 k(T, X)``, with the squared-exponential kernel
    written out, the inputs scaled by ``model.bounds`` and the outputs standardized by the
    means and standard deviations of ``model.outcome_transform``. Only the fitted numbers
    (lengthscales, outputscale, constant mean) are read from ``model``.

    Args:
        model: A fitted ``HomoscedasticGP`` or ``MostLikelyHeteroscedasticGP`` (no warp).
        train_X: ``n x d`` training inputs, train_Y ``n x 1`` observations (original units).
        noise: ``n`` noise variances in standardized units.
        X: ``q x d`` test inputs.

    Returns:
        Mean (``q``) and covariance (``q x q``) in the original units of Y.
    """
    lower, upper = model.bounds
    ls = model.covar_module.base_kernel.lengthscale.detach().reshape(-1)
    s2 = model.covar_module.outputscale.detach()
    c = model.mean_module.constant.detach()

    def k(A, B):
        a, b = (A - lower) / (upper - lower) / ls, (B - lower) / (upper - lower) / ls
        return s2 * torch.exp(-0.5 * ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1))

    mu_y = model.outcome_transform.means.detach().reshape(())
    sd_y = model.outcome_transform.stdvs.detach().reshape(())
    y = (train_Y.reshape(-1) - mu_y) / sd_y
    K = k(train_X, train_X) + torch.diag(noise)
    Ks = k(X, train_X)
    mean = c + Ks @ torch.linalg.solve(K, y - c)
    cov = k(X, X) - Ks @ torch.linalg.solve(K, Ks.T)
    return mu_y + sd_y * mean, sd_y**2 * cov


@pytest.fixture(scope="session")
def by_hand():
    """``exact_gp``, the independent oracle of the posterior tests."""
    return exact_gp


@pytest.fixture
def branin():
    """A cheap plain-function objective (:class:`tests.optim.conftest.Branin`)."""
    from tests.optim.conftest import Branin

    return Branin()
