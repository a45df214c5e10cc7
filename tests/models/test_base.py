"""Tests of stormbo.models.base: the posterior that samples with the fit's jitter."""

import warnings

import torch
from gpytorch.distributions import MultivariateNormal
from linear_operator.operators import DenseLinearOperator
from linear_operator.settings import cholesky_jitter

from stormbo.models import HomoscedasticGP
from stormbo.models.base import JitteredPosterior
from tests.models.test_utils import _data


def test_jittered_posterior_samples_with_its_jitter():
    # A singular covariance: its Cholesky fails without jitter, so the draw depends on
    # the jitter; the oracle is the factor of (S + jitter I) computed here.
    default = cholesky_jitter.value(torch.double)
    S = torch.tensor([[1.0, 1.0], [1.0, 1.0]], dtype=torch.double)
    z = torch.tensor([[0.3, -1.2]], dtype=torch.double)  # 1 x 2 base samples
    for jitter in (1e-4, 1e-2):
        mvn = MultivariateNormal(torch.zeros(2, dtype=torch.double), DenseLinearOperator(S))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # GPyTorch's NumericalWarning of the jitter
            draw = JitteredPosterior(mvn, jitter).rsample_from_base_samples(torch.Size([1]), z)
        L = torch.linalg.cholesky(S + jitter * torch.eye(2, dtype=torch.double))
        assert torch.allclose(draw.reshape(2), L @ z.reshape(2), atol=1e-7)
    assert cholesky_jitter.value(torch.double) == default  # nothing left changed


def test_posterior_carries_the_fit_jitter_to_its_draws():
    X, Y = _data(n=30, d=1, seed=1)
    gp = HomoscedasticGP(X, Y).fit()
    assert gp.fit_jitter_ is None  # GPyTorch's default sufficed
    assert gp.posterior(X[:3]).jitter is None
    gp.fit_jitter_ = 1e-4  # as after a fit that needed it
    post = gp.posterior(X[:3])
    assert isinstance(post, JitteredPosterior) and post.jitter == 1e-4
