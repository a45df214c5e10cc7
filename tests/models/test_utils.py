"""Tests of stormbo.models.utils: data checks, kernel, transforms, jitter, the fit, threads."""

import math
import warnings

import pytest
import torch
from botorch.models.transforms.input import Normalize, Warp
from gpytorch.kernels import RBFKernel, ScaleKernel
from linear_operator.settings import cholesky_jitter

from stormbo.models import HomoscedasticGP, ModelFitError
from stormbo.models.utils import (
    MIN_LENGTHSCALE,
    fit_mll_with_jitter,
    jitter_context,
    make_covar_module,
    make_input_transform,
    torch_threads,
    validate_test_X,
    validate_train_data,
)


def _data(n=20, d=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(n, d, dtype=torch.double, generator=g)
    return X, torch.sin(6 * X[:, :1]) + 0.1 * torch.randn(n, 1, dtype=torch.double, generator=g)


# ------------------------------------------------------------------ data checks
@pytest.mark.parametrize(
    ("X", "Y", "match"),
    [
        (torch.rand(5, 2), torch.tensor([[0.0], [1.0], [float("nan")], [1.0], [2.0]]),
         "train_Y contains NaN"),
        (torch.tensor([[0.0], [float("inf")]]), torch.rand(2, 1), "train_X contains infinite"),
        (torch.rand(5, 2), torch.rand(4, 1), "train_X has 5 rows but train_Y has 4"),
        (torch.rand(5, 2), torch.rand(5), "train_Y must be a 2-D n x 1"),
        (torch.rand(5), torch.rand(5, 1), "train_X must be a 2-D n x d"),
        (torch.rand(3, 5, 2), torch.rand(3, 5, 1), "train_X must be a 2-D n x d"),
        (torch.rand(5, 2), torch.rand(5, 2), "exactly one column"),
        (torch.rand(1, 2), torch.rand(1, 1), "At least 2 training points"),
    ],
)
def test_bad_train_data_raises_value_error(X, Y, match):
    with pytest.raises(ValueError, match=match):
        validate_train_data(X, Y)


@pytest.mark.parametrize(
    ("bounds", "match"),
    [
        (torch.tensor([0.0, 1.0]), "bounds must be a 2 x d"),
        (torch.tensor([[0.0, 1.0], [1.0, 1.0]]), "upper bound must exceed"),
        (torch.tensor([[0.0, float("nan")], [1.0, 1.0]]), "NaN or infinite"),
    ],
)
def test_bad_bounds_raise_value_error(bounds, match):
    X, Y = _data(n=10)
    with pytest.raises(ValueError, match=match):
        validate_train_data(X, Y, bounds)


def test_default_bounds_are_data_range_and_double():
    X = torch.tensor([[0.2, 5.0], [0.6, 5.0], [0.4, 5.0]], dtype=torch.float32)
    Xd, Yd, B = validate_train_data(X, [[1.0], [2.0], [3.0]])
    assert Xd.dtype == Yd.dtype == B.dtype == torch.double
    # The range per column; a constant column gets a unit-wide range around it.
    assert torch.allclose(B, torch.tensor([[0.2, 4.5], [0.6, 5.5]], dtype=torch.double))


def test_validate_test_X():
    assert validate_test_X(torch.rand(4, 3, 2), 2).dtype == torch.double
    for bad in (torch.rand(4, 3), torch.rand(4)):
        with pytest.raises(ValueError, match="X must have shape batch_shape x q x 2"):
            validate_test_X(bad, 2)


# ----------------------------------------------------------- kernel, transforms
def test_make_covar_module():
    for d, ard in ((4, True), (4, False)):
        covar = make_covar_module(d, ard)
        assert isinstance(covar, ScaleKernel) and isinstance(covar.base_kernel, RBFKernel)
        ls = covar.base_kernel.lengthscale.detach()
        assert ls.shape == ((1, d) if ard else (1, 1))
        assert torch.allclose(ls, torch.full_like(ls, 0.5 * math.sqrt(d)))
        assert math.isclose(covar.outputscale.item(), 1.0)
        covar.base_kernel.raw_lengthscale.data.fill_(-50.0)  # as far down as L-BFGS-B may go
        assert torch.all(covar.base_kernel.lengthscale >= MIN_LENGTHSCALE * (1 - 1e-6))
    # The squared-exponential formula of the paper, written out.
    covar = make_covar_module(2, True)
    x, y = torch.tensor([[0.1, 0.4]]), torch.tensor([[0.5, 0.2]])
    expected = math.exp(-0.5 * ((0.4 / math.sqrt(2) * 2) ** 2 + (0.2 / math.sqrt(2) * 2) ** 2))
    assert math.isclose(covar(x, y).to_dense().item(), expected, rel_tol=1e-6)


def test_make_input_transform():
    bounds = torch.tensor([[0.0, -1.0], [2.0, 1.0]], dtype=torch.double)
    norm = make_input_transform(2, bounds, warping=False)
    assert isinstance(norm, Normalize)
    X = torch.tensor([[1.0, 0.0], [2.0, -1.0]], dtype=torch.double)
    assert torch.allclose(norm(X), torch.tensor([[0.5, 0.5], [1.0, 0.0]], dtype=torch.double))
    warp = make_input_transform(2, bounds, warping=True)
    assert isinstance(warp, Warp)
    # Concentrations at their prior median 1: the Kumaraswamy CDF is the identity.
    warp.eval()
    assert torch.allclose(warp(X), torch.tensor([[0.5, 0.5], [1.0, 0.0]], dtype=torch.double), atol=1e-6)


# ------------------------------------------------------------------------ jitter
def test_jitter_context_sets_and_restores():
    default = cholesky_jitter.value(torch.double)
    with jitter_context(1e-4):
        assert cholesky_jitter.value(torch.double) == 1e-4
    assert cholesky_jitter.value(torch.double) == default
    with jitter_context(None):
        assert cholesky_jitter.value(torch.double) == default


def test_non_positive_definite_fit_fails_clearly():
    class IndefiniteRBF(RBFKernel):
        """RBF minus 10 on the diagonal: an indefinite covariance matrix."""

        def forward(self, x1, x2, diag=False, **params):
            k = super().forward(x1, x2, diag=diag, **params)
            if x1.shape == x2.shape and torch.equal(x1, x2):
                k = k - 10.0 * (torch.ones_like(k) if diag else torch.eye(k.shape[-1]).to(k))
            return k

    X, Y = _data(seed=6)
    gp = HomoscedasticGP(X, Y)
    gp.covar_module = ScaleKernel(IndefiniteRBF())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(ModelFitError, match="not positive definite even with a Cholesky "
                           "jitter of 0.0001.*Jitters tried: default.*1e-06.*0.0001"):
            fit_mll_with_jitter(gp, "HomoscedasticGP")
    # The failed attempts are summarized by the error, not spilled as warnings.
    assert [str(w.message) for w in caught] == []


def test_torch_threads_sets_them_inside_and_restores_the_callers_after_an_error_too():
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        with torch_threads(1):
            assert torch.get_num_threads() == 1
        assert torch.get_num_threads() == 2
        with pytest.raises(RuntimeError, match="inside"), torch_threads(1):
            raise RuntimeError("inside")
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
