r"""Homoscedastic Gaussian process: the paper's surrogate (Section 3.1).

``HomoscedasticGP`` is a BoTorch ``SingleTaskGP`` with the paper's squared-exponential
kernel (Eq. kenel-sqexp, :math:`k(x, x') = \sigma^2 \exp(-(x - x')^2 / 2 l^2)`, here with
one lengthscale per input by default), a constant mean, one noise variance shared by all
points, ``Normalize`` inputs and ``Standardize`` outcomes. Its hyperparameters maximize the
log marginal likelihood (Eq. log-like); no priors are placed on them.

The module also holds the input checks and the jitter-retrying fit shared with
:mod:`stormbo.models.heteroscedastic`.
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
from botorch.fit import fit_gpytorch_mll
from botorch.models import SingleTaskGP
from botorch.models.transforms.input import InputTransform, Normalize, Warp
from botorch.models.transforms.outcome import Standardize
from botorch.posteriors import Posterior
from gpytorch.constraints import GreaterThan
from gpytorch.kernels import RBFKernel, ScaleKernel
from gpytorch.likelihoods import GaussianLikelihood
from gpytorch.means import ConstantMean
from gpytorch.mlls import ExactMarginalLogLikelihood
from gpytorch.priors import LogNormalPrior
from gpytorch.settings import cholesky_jitter
from linear_operator.utils.errors import NotPSDError
from linear_operator.utils.warnings import NumericalWarning
from torch import Tensor

__all__ = ["HomoscedasticGP", "ModelFitError"]

logger = logging.getLogger(__name__)

#: Smallest noise variance a homoscedastic fit may reach, in standardized units of Y.
MIN_NOISE = 1e-6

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
        raise ValueError(
            f"train_Y must be a 2-D n x 1 tensor, got shape {tuple(Y.shape)}."
        )
    if Y.shape[-1] != 1:
        raise ValueError(
            f"train_Y must have exactly one column (n x 1), got shape {tuple(Y.shape)}."
        )
    if X.shape[0] != Y.shape[0]:
        raise ValueError(
            f"train_X has {X.shape[0]} rows but train_Y has {Y.shape[0]}; "
            "they must agree."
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
        raise ValueError(
            f"X must have shape batch_shape x q x {d}, got {tuple(X.shape)}."
        )
    return X


MIN_LENGTHSCALE = 1e-2


def make_covar_module(d: int, ard: bool) -> ScaleKernel:
    r"""Squared-exponential kernel of Eq. kenel-sqexp: ``ScaleKernel(RBFKernel)``.

    The lengthscales start at ``0.5 * sqrt(d)`` in the unit cube (the typical distance
    between random points grows like ``sqrt(d)``) and the outputscale at 1 (Y is
    standardized). They are kept above ``MIN_LENGTHSCALE`` (0.01 of the unit cube): on a
    plateau with a narrow valley and repeated decisions, pure maximum likelihood otherwise
    drives a lengthscale to ~1e-28 and the model to a constant.
    """
    base = RBFKernel(ard_num_dims=d if ard else None, lengthscale_constraint=GreaterThan(MIN_LENGTHSCALE))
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
def seeded(seed: int) -> Iterator[None]:
    """Run a block with torch's global RNG seeded, restoring the RNG state afterwards."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield


@contextlib.contextmanager
def fitting_context(seed: int) -> Iterator[None]:
    """Context of every ``fit``: seeded RNG (restored after) and one torch thread.

    The GP matrices here are small (n of a few hundred at most), where a second
    intra-op thread gains about 20%; but on a machine whose cores are busy with SWMM
    simulations, OpenMP threads that wait for a core made a 1-D MLH-GP fit 5 to 30 times
    slower (measured: 1 s with one thread, 5-32 s with two). The thread count is
    restored afterwards.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with seeded(seed):
            yield
    finally:
        torch.set_num_threads(threads)


def _accept_optimizer_warnings(w: warnings.WarningMessage) -> bool:
    """``fit_gpytorch_mll`` warning policy: optimizer warnings do not fail a fit.

    An L-BFGS-B run that stops on ``ABNORMAL`` line search or at its iteration cap keeps
    the best hyperparameters found; with no priors a retry would restart from the same
    point. Whether the result is usable is decided by the factorization check of
    ``fit_mll_with_jitter`` instead.
    """
    return True


def fit_mll_with_jitter(model: SingleTaskGP, name: str) -> float | None:
    r"""Maximize the exact marginal log likelihood of ``model``, retrying with jitter.

    Each attempt is one L-BFGS-B run of ``botorch.fit.fit_gpytorch_mll`` from the
    model's current hyperparameters, followed by a factorization of the fitted
    training covariance for prediction. If either meets a matrix that is not positive
    definite (``NotPSDError``; GPyTorch has by then already raised its jitter 100-fold),
    the hyperparameters are rolled back and the attempt is repeated with the next,
    larger, Cholesky jitter of ``JITTER_SCHEDULE``. Warnings of failed attempts are
    discarded (the error or the retry supersedes them); optimizer and jitter warnings of
    the successful attempt are logged at DEBUG level, any other warning is re-emitted.

    Args:
        model: The model to fit in place; it needs a ``bounds`` attribute (``2 x d``).
        name: Name of the model for the error message.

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
                    fit_gpytorch_mll(
                        mll, max_attempts=1, warning_handler=_accept_optimizer_warnings
                    )
                    # The fitted model must also factorize for prediction.
                    model.eval()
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


class HomoscedasticGP(SingleTaskGP):
    r"""Exact GP with the squared-exponential kernel and one noise level (Section 3.1).

    ``y = f(x) + e``, ``e ~ N(0, sigma_n^2)``, ``f ~ GP(c, s^2 exp(-|x - x'|^2 / 2 l^2))``
    with a constant mean ``c``. Inputs are scaled to the unit cube by ``Normalize`` with
    ``bounds``; outputs are standardized by ``Standardize(m=1)``; the posterior is
    returned in the original units of Y. Hyperparameters (``c``, ``s^2``, ``l``,
    ``sigma_n^2``) maximize the exact log marginal likelihood (L-BFGS-B, no priors); the
    noise variance is kept above ``1e-6`` in standardized units. ARD (one lengthscale
    per input) is on by default: the design spaces of stormbo have up to 11 valves of
    unequal influence. ``input_warping=True`` replaces ``Normalize`` by a learned
    Kumaraswamy warp of the inputs (``make_input_transform``; its two concentrations per
    input then carry BoTorch's log-normal priors).

    Example:
        >>> gp = HomoscedasticGP(train_X, train_Y).fit()
        >>> gp.posterior(test_X, observation_noise=True).variance

    Args:
        train_X: ``n x d`` training inputs (converted to ``torch.double``).
        train_Y: ``n x 1`` training observations.
        bounds: Optional ``2 x d`` bounds of the design space used by ``Normalize``.
            Default: the range of ``train_X``.
        ard: One lengthscale per input dimension (default) or a single shared one.
        input_warping: Learn a Kumaraswamy warp of each input (default: off).
        seed: Seed of torch's RNG during ``fit`` (restored afterwards), so that the same
            seed gives the same model. ``fit`` runs on one torch thread (see
            ``fitting_context``).

    Attributes:
        bounds: ``2 x d`` input bounds.
        seed: The fit seed.
        fit_jitter_: Cholesky jitter that the fit needed (``None``: GPyTorch's default),
            also used by ``posterior``; set by ``fit``.
    """

    def __init__(
        self,
        train_X: Tensor,
        train_Y: Tensor,
        bounds: Tensor | None = None,
        ard: bool = True,
        input_warping: bool = False,
        seed: int = 0,
    ) -> None:
        train_X, train_Y, bounds = validate_train_data(train_X, train_Y, bounds)
        d = train_X.shape[-1]
        likelihood = GaussianLikelihood(noise_constraint=GreaterThan(MIN_NOISE))
        likelihood.noise = 0.1
        super().__init__(
            train_X=train_X,
            train_Y=train_Y,
            likelihood=likelihood,
            covar_module=make_covar_module(d, ard),
            mean_module=ConstantMean(),
            outcome_transform=Standardize(m=1),
            input_transform=make_input_transform(d, bounds, input_warping),
        )
        self.bounds = bounds
        self.ard = ard
        self.input_warping = bool(input_warping)
        self.seed = int(seed)
        self.fit_jitter_: float | None = None

    def fit(self) -> HomoscedasticGP:
        r"""Fit the hyperparameters by maximizing the log marginal likelihood.

        Returns:
            The fitted model itself, in eval mode.

        Raises:
            ModelFitError: if the covariance matrix stays non positive definite with
                the largest jitter.
        """
        with fitting_context(self.seed):
            self.fit_jitter_ = fit_mll_with_jitter(self, type(self).__name__)
        self.eval()
        return self

    def posterior(self, X: Tensor, *args: Any, **kwargs: Any) -> Posterior:
        r"""Posterior at ``X`` (``batch_shape x q x d``) in the original units of Y.

        Same arguments as ``SingleTaskGP.posterior``; ``observation_noise=True`` adds
        the constant noise variance.
        """
        X = validate_test_X(X, self.bounds.shape[-1])
        with jitter_context(self.fit_jitter_):
            return super().posterior(X, *args, **kwargs)

    def noise_variance(self, X: Tensor) -> Tensor:
        r"""Observation-noise variance at ``X`` in the original units of Y.

        Args:
            X: ``batch_shape x q x d`` (e.g. ``n x d``) inputs.

        Returns:
            ``batch_shape x q x 1`` noise variances, all equal for this model.
        """
        X = validate_test_X(X, self.bounds.shape[-1])
        noise = self.likelihood.noise.detach().reshape(())
        scale = self.outcome_transform.stdvs.detach().reshape(()) ** 2
        return (noise * scale).expand(*X.shape[:-1], 1).clone()
