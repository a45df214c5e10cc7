r"""What the GPs of stormbo share: data checks, kernel, input transform, Cholesky jitter, the
jitter-retrying fit, torch's threads. The base class of both models, and the posterior that
samples with the fit's jitter, are :mod:`stormbo.models.base`'s.
"""

from __future__ import annotations

import contextlib
import copy
import logging
import math
import warnings
from collections.abc import Iterator
from typing import Any

import torch
from botorch.exceptions.errors import ModelFittingError
from botorch.exceptions.warnings import OptimizationWarning
from botorch.models import SingleTaskGP
from botorch.models.transforms.input import InputTransform, Normalize, Warp
from botorch.models.utils.gpytorch_modules import get_covar_module_with_dim_scaled_prior
from botorch.optim.fit import fit_gpytorch_mll_scipy
from gpytorch.constraints import GreaterThan
from gpytorch.kernels import Kernel, RBFKernel, ScaleKernel
from gpytorch.mlls import ExactMarginalLogLikelihood
from gpytorch.priors import LogNormalPrior
from linear_operator.settings import cholesky_jitter
from linear_operator.utils.errors import NotPSDError
from linear_operator.utils.warnings import NumericalWarning
from torch import Tensor

from stormbo.validation import choice

__all__ = [
    "JITTER_SCHEDULE",
    "MIN_LENGTHSCALE",
    "MIN_NOISE",
    "PRIORS",
    "ModelFitError",
    "copy_hyperparameters",
    "fit_mll_with_jitter",
    "jitter_context",
    "make_covar_module",
    "make_input_transform",
    "validate_test_X",
    "validate_train_data",
]

logger = logging.getLogger(__name__)

#: Smallest noise variance a homoscedastic fit may reach, in standardized units of Y.
MIN_NOISE = 1e-6

#: Hyperparameter priors of the models (``priors`` option): None (maximum likelihood, the
#: paper's fit) or ``"dim-scaled"`` (MAP with BoTorch's priors of Hvarfner et al. 2024).
PRIORS = (None, "dim-scaled")

#: Smallest lengthscale, in the unit cube (see ``make_covar_module``).
MIN_LENGTHSCALE = 1e-2

#: Cholesky jitter (double precision) of the successive fit attempts. ``None`` is
#: GPyTorch's default (1e-8, raised by itself up to 1e-6 before giving up).
JITTER_SCHEDULE: tuple[float | None, ...] = (None, 1e-6, 1e-4)


class ModelFitError(RuntimeError):
    """A GP could not be fitted, even with the largest Cholesky jitter."""


def validate_train_data(
    train_X: Any, train_Y: Any, bounds: Any = None
) -> tuple[Tensor, Tensor, Tensor]:
    r"""Check and convert training data to double precision.

    Args:
        train_X: ``n x d`` inputs (tensor or array-like).
        train_Y: ``n x 1`` observations.
        bounds: Optional ``2 x d`` lower and upper bounds of the inputs. Default: the
            range of ``train_X`` per dimension (a unit-wide range around a constant
            column).

    Returns:
        ``train_X`` (``n x d``), ``train_Y`` (``n x 1``) and ``bounds`` (``2 x d``),
        all ``torch.double``.

    Raises:
        ValueError: on a shape that is not 2-D, row counts that disagree, more than one
            output, fewer than 2 points, NaN or infinite values, or bad bounds.
    """
    X = torch.as_tensor(train_X).to(torch.double)
    Y = torch.as_tensor(train_Y).to(torch.double)
    if X.dim() != 2:
        raise ValueError(f"train_X must be a 2-D n x d tensor, got shape {tuple(X.shape)}.")
    if Y.dim() != 2:
        raise ValueError(f"train_Y must be a 2-D n x 1 tensor, got shape {tuple(Y.shape)}.")
    if Y.shape[-1] != 1:
        raise ValueError(
            f"train_Y must have exactly one column (n x 1), got shape {tuple(Y.shape)}."
        )
    if X.shape[0] != Y.shape[0]:
        raise ValueError(
            f"train_X has {X.shape[0]} rows but train_Y has {Y.shape[0]}; they must agree."
        )
    if X.shape[0] < 2:
        raise ValueError(f"At least 2 training points are needed, got {X.shape[0]}.")
    if X.shape[-1] < 1:
        raise ValueError("train_X must have at least one column.")
    for name, t in (("train_X", X), ("train_Y", Y)):
        if torch.isnan(t).any():
            raise ValueError(f"{name} contains NaN.")
        if not torch.isfinite(t).all():
            raise ValueError(f"{name} contains infinite values.")
    d = X.shape[-1]
    if bounds is None:
        lower, upper = X.min(dim=0).values, X.max(dim=0).values
        flat = (upper - lower) <= 1e-12 * (1.0 + upper.abs())
        lower = torch.where(flat, lower - 0.5, lower)
        upper = torch.where(flat, upper + 0.5, upper)
        B = torch.stack([lower, upper])
    else:
        B = torch.as_tensor(bounds).to(torch.double)
        if B.shape != (2, d):
            raise ValueError(
                f"bounds must be a 2 x d = 2 x {d} tensor, got shape {tuple(B.shape)}."
            )
        if not torch.isfinite(B).all():
            raise ValueError("bounds contains NaN or infinite values.")
        if not (B[1] > B[0]).all():
            raise ValueError("bounds: every upper bound must exceed its lower bound.")
    return X, Y, B


def validate_test_X(X: Any, d: int) -> Tensor:
    r"""Convert test inputs of shape ``batch_shape x q x d`` to double and check ``d``."""
    X = torch.as_tensor(X).to(torch.double)
    if X.dim() < 2 or X.shape[-1] != d:
        raise ValueError(f"X must have shape batch_shape x q x {d}, got {tuple(X.shape)}.")
    return X


def make_covar_module(d: int, ard: bool, priors: str | None = None) -> Kernel:
    r"""Squared-exponential kernel of Eq. kenel-sqexp: ``ScaleKernel(RBFKernel)``.

    ``priors="dim-scaled"``: BoTorch's own kernel of ``SingleTaskGP`` since 0.12
    (``get_covar_module_with_dim_scaled_prior``, Hvarfner et al. 2024): an ``RBFKernel``
    without outputscale whose lengthscales carry ``LogNormal(sqrt(2) + log(d) / 2,
    sqrt(3))`` priors (started at the prior's mode, kept above 0.025), fitted by MAP.

    The lengthscales start at ``0.5 * sqrt(d)`` in the unit cube (the typical distance
    between random points grows like ``sqrt(d)``) and the outputscale at 1 (Y is
    standardized). They are kept above ``MIN_LENGTHSCALE`` (0.01 of the unit cube): on a
    plateau with a narrow valley and repeated decisions, pure maximum likelihood otherwise
    drives a lengthscale to ~1e-28 and the model to a constant.
    """
    choice(priors, "priors", PRIORS)
    if priors == "dim-scaled":
        return get_covar_module_with_dim_scaled_prior(ard_num_dims=d if ard else 1)
    base = RBFKernel(
        ard_num_dims=d if ard else None, lengthscale_constraint=GreaterThan(MIN_LENGTHSCALE)
    )
    base.lengthscale = 0.5 * math.sqrt(d)
    covar = ScaleKernel(base)
    covar.outputscale = 1.0
    return covar


def make_input_transform(d: int, bounds: Tensor, warping: bool) -> InputTransform:
    r"""``Normalize`` to the unit cube with ``bounds``; with ``warping``, BoTorch's learned
    Kumaraswamy-CDF ``Warp`` of every input instead (it normalizes with ``bounds`` first).

    The warp makes a stationary kernel non-stationary: ``x -> 1 - (1 - x^a)^b`` stretches
    the part of the range where the function changes fast. Its concentrations ``a, b``
    have BoTorch's ``LogNormal(0, 0.75^0.5)`` priors (median 1: no warp), and are fitted
    with the other hyperparameters. Used by the UQ experiment, where the performance
    falls from 2.4 to 1.0 over the first 16% of the valve range and is flat after it.
    """
    if not warping:
        return Normalize(d=d, bounds=bounds)
    return Warp(
        d=d,
        indices=list(range(d)),
        bounds=bounds,
        concentration1_prior=LogNormalPrior(0.0, 0.75**0.5),
        concentration0_prior=LogNormalPrior(0.0, 0.75**0.5),
    )


@contextlib.contextmanager
def jitter_context(value: float | None) -> Iterator[None]:
    """Cholesky jitter ``value`` for double precision in a block (``None``: unchanged)."""
    if value is None:
        yield
    else:
        with cholesky_jitter(double_value=value):
            yield


@contextlib.contextmanager
def torch_threads(n: int = 1) -> Iterator[None]:
    r"""Run the block on ``n`` torch intra-op threads, restoring the caller's number after.

    The batched multi-output GP of composite BO (:mod:`stormbo.models.composite`) is 3-4x
    slower per BO iteration on 2 threads than on 1 for its small matrices (gamma 2.2 s
    against 0.71 s, epsilon 11.0 against 2.5 s, quiet 2-core machine, ``benchmarks/optim.py
    --threads``); the CLI and the harness's workers already fit on one.
    """
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def fit_mll_with_jitter(model: SingleTaskGP, name: str, max_steps: int | None = None) -> float | None:
    r"""Maximize the exact marginal log likelihood of ``model``, retrying with jitter.

    Each attempt is one L-BFGS-B run of BoTorch's ``fit_gpytorch_mll_scipy`` (the
    optimizer of ``fit_gpytorch_mll``) from the model's current hyperparameters,
    followed by a factorization of the fitted training covariance for prediction. If
    either meets a matrix that is not positive definite (``NotPSDError``; GPyTorch has
    by then already raised its jitter 100-fold), the hyperparameters are rolled back and
    the attempt is repeated with the next, larger, Cholesky jitter of
    ``JITTER_SCHEDULE``. An L-BFGS-B run that stops on ``ABNORMAL`` line search or at
    its iteration cap keeps the best hyperparameters found (with no priors a retry
    would restart from the same point). Warnings of failed attempts are discarded (the
    error or the retry supersedes them); optimizer and jitter warnings of the
    successful attempt are logged at DEBUG level, any other warning is re-emitted.

    Args:
        model: The model to fit in place; it needs a ``bounds`` attribute (``2 x d``).
        name: Name of the model for the error message.
        max_steps: L-BFGS-B iterations of each attempt (None: scipy's default, to convergence).

    Returns:
        The jitter used by the successful attempt (``None``: GPyTorch's default).

    Raises:
        ModelFitError: if every jitter of ``JITTER_SCHEDULE`` failed.
    """
    mll = ExactMarginalLogLikelihood(model.likelihood, model)
    initial_state = copy.deepcopy(model.state_dict())
    failures = []
    for jitter in JITTER_SCHEDULE:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                with jitter_context(jitter):
                    mll.train()
                    fit_gpytorch_mll_scipy(mll, options=None if max_steps is None else {"maxiter": max_steps})
                    # The fitted model must also factorize for prediction.
                    mll.eval()
                    with torch.no_grad():
                        mean = SingleTaskGP.posterior(model, model.bounds[:1]).mean
                    if not torch.isfinite(mean).all():
                        raise ModelFittingError("non-finite posterior mean")
            except (NotPSDError, ModelFittingError) as err:
                failures.append(f"{jitter or 'default'} ({err})")
                model.train()
                model.load_state_dict(initial_state)
                continue
        for w in caught:
            if issubclass(w.category, (OptimizationWarning, NumericalWarning)):
                logger.debug("%s fit (jitter %s): %s", name, jitter, w.message)
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return jitter
    raise ModelFitError(
        f"{name}: the covariance matrix is not positive definite even with a Cholesky "
        f"jitter of {JITTER_SCHEDULE[-1]:g}; check for duplicated inputs with "
        "conflicting outputs or degenerate data. Jitters tried: " + ", ".join(failures)
    )


def copy_hyperparameters(source: torch.nn.Module, target: torch.nn.Module) -> None:
    """Copy the values of the parameters that ``source`` and ``target`` share by name (a warm start)."""
    src = dict(source.named_parameters())
    with torch.no_grad():
        for name, param in target.named_parameters():
            if name in src and src[name].shape == param.shape:
                param.copy_(src[name])
