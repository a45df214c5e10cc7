r"""The base class of both GPs of stormbo, :class:`SquaredExponentialGP`, and the posterior
they return, :class:`JitteredPosterior` (it samples with the Cholesky jitter the fit needed).

``SquaredExponentialGP`` holds the one constructor of :class:`~stormbo.models.HomoscedasticGP`
and :class:`~stormbo.models.MostLikelyHeteroscedasticGP`: the paper's squared-exponential
kernel, a constant mean, ``Normalize`` (or a learned ``Warp``) inputs and ``Standardize``
outcomes, with BoTorch's keyword conventions (data positional, the rest keyword-only).
"""

from __future__ import annotations

from typing import Any

import torch
from botorch.models import SingleTaskGP
from botorch.models.transforms.outcome import Standardize
from botorch.posteriors import GPyTorchPosterior, Posterior
from gpytorch.likelihoods import Likelihood
from gpytorch.means import ConstantMean
from gpytorch.mlls import ExactMarginalLogLikelihood, MarginalLogLikelihood
from torch import Tensor

from stormbo.models.utils import (
    jitter_context,
    make_covar_module,
    make_input_transform,
    validate_test_X,
    validate_train_data,
)

__all__ = ["JitteredPosterior", "SquaredExponentialGP"]


class JitteredPosterior(GPyTorchPosterior):
    r"""``GPyTorchPosterior`` whose draws factorize the covariance with a given jitter.

    The Cholesky factor of a posterior covariance is computed lazily, when the posterior
    is sampled (by an MC acquisition's sampler, ``fantasize`` or Thompson sampling), i.e.
    after ``model.posterior`` has returned. ``rsample`` and ``rsample_from_base_samples``
    therefore run under ``linear_operator.settings.cholesky_jitter(jitter)`` themselves.
    (A root that an acquisition computes from ``.distribution`` directly, such as the
    cached baseline root of qNEI, uses GPyTorch's default jitter.)

    Args:
        distribution: The multivariate normal of the posterior.
        jitter: Double-precision Cholesky jitter; ``None``: GPyTorch's default.
    """

    def __init__(self, distribution: Any, jitter: float | None) -> None:
        super().__init__(distribution=distribution)
        self.jitter = jitter

    def rsample(self, sample_shape: torch.Size | None = None) -> Tensor:
        with jitter_context(self.jitter):
            return super().rsample(sample_shape=sample_shape)

    def rsample_from_base_samples(self, sample_shape: torch.Size, base_samples: Tensor) -> Tensor:
        with jitter_context(self.jitter):
            return super().rsample_from_base_samples(sample_shape, base_samples)


class SquaredExponentialGP(SingleTaskGP):
    r"""The exact GP both models of stormbo are: squared-exponential kernel (Eq.
    kenel-sqexp, ``make_covar_module``), constant mean, ``Normalize`` (or a learned
    ``Warp``) inputs with ``bounds``, ``Standardize(m=1)`` outcomes, double precision.

    Subclasses set the likelihood (through ``train_Yvar`` or ``likelihood``) and
    implement ``fit``. ``posterior`` checks its inputs and runs under the Cholesky
    jitter the fit needed (``fit_jitter_``), sampling included (``JitteredPosterior``).
    ``fit_gpytorch_mll(model.mll)`` runs ``model.fit()`` (BoTorch's ``custom_fit``).

    Args:
        train_X: ``n x d`` training inputs (converted to ``torch.double``).
        train_Y: ``n x 1`` training observations.
        train_Yvar: Optional ``n x 1`` fixed noise variances (as in ``SingleTaskGP``).
        likelihood: Optional GPyTorch likelihood (as in ``SingleTaskGP``).
        bounds: Optional ``2 x d`` bounds of the design space used by the input
            transform. Default: the range of ``train_X``.
        ard: One lengthscale per input dimension (default) or a single shared one.
        input_warping: Learn a Kumaraswamy warp of each input (``make_input_transform``).
        priors: None (maximum likelihood) or ``"dim-scaled"`` (see ``make_covar_module``).
        seed: Seed of torch's RNG during ``fit`` (``botorch.utils.sampling.manual_seed``,
            restored afterwards), so that the same seed gives the same model.

    Attributes:
        bounds: ``2 x d`` input bounds.
        fit_jitter_: Cholesky jitter that the fit needed (``None``: GPyTorch's default).
    """

    def __init__(
        self,
        train_X: Tensor,
        train_Y: Tensor,
        train_Yvar: Tensor | None = None,
        *,
        likelihood: Likelihood | None = None,
        bounds: Tensor | None = None,
        ard: bool = True,
        input_warping: bool = False,
        priors: str | None = None,
        seed: int = 0,
    ) -> None:
        train_X, train_Y, bounds = validate_train_data(train_X, train_Y, bounds)
        d = train_X.shape[-1]
        super().__init__(
            train_X=train_X,
            train_Y=train_Y,
            train_Yvar=train_Yvar,
            likelihood=likelihood,
            covar_module=make_covar_module(d, ard, priors),
            mean_module=ConstantMean(),
            outcome_transform=Standardize(m=1),
            input_transform=make_input_transform(d, bounds, input_warping),
        )
        self.bounds = bounds
        self.ard = bool(ard)
        self.input_warping = bool(input_warping)
        self.priors = priors
        self.seed = int(seed)
        self.fit_jitter_: float | None = None

    def fit(self) -> SquaredExponentialGP:
        r"""Fit the model in place and return it in eval mode (implemented by subclasses)."""
        raise NotImplementedError

    @property
    def mll(self) -> ExactMarginalLogLikelihood:
        r"""The exact marginal log likelihood of the model (a new object at each access).

        ``botorch.fit.fit_gpytorch_mll(model.mll)`` fits the model as ``model.fit()``
        does, through BoTorch's ``custom_fit`` protocol.
        """
        return ExactMarginalLogLikelihood(self.likelihood, self)

    def custom_fit(self, mll: MarginalLogLikelihood, **kwargs: Any) -> MarginalLogLikelihood:
        r"""``fit_gpytorch_mll(model.mll)``: run ``self.fit()`` and return ``mll``.

        Raises:
            ValueError: for the ``mll`` of another model, or fitting options (a closure,
                optimizer settings): ``fit`` takes none.
        """
        if mll.model is not self:
            raise ValueError(f"custom_fit: mll is not the marginal likelihood of this {type(self).__name__}.")
        given = sorted(k for k, v in kwargs.items() if v is not None)
        if given:
            raise ValueError(f"{type(self).__name__}.fit takes no fitting options, got {given}.")
        self.fit()
        return mll.eval()

    def _y_scale(self) -> Tensor:
        """``Var`` of the ``Standardize`` transform: standardized -> original units of Y^2."""
        return self.outcome_transform.stdvs.detach().reshape(()) ** 2

    def posterior(
        self,
        X: Tensor,
        output_indices: list[int] | None = None,
        observation_noise: bool | Tensor = False,
        posterior_transform: Any = None,
        **kwargs: Any,
    ) -> Posterior:
        r"""Posterior at ``X`` (``batch_shape x q x d``) in the original units of Y.

        Same arguments as ``SingleTaskGP.posterior``; the result is a
        ``JitteredPosterior`` (a ``GPyTorchPosterior``) over ``batch_shape x q x 1``.
        """
        X = validate_test_X(X, self.bounds.shape[-1])
        with jitter_context(self.fit_jitter_):
            post = super().posterior(
                X,
                output_indices=output_indices,
                observation_noise=observation_noise,
                posterior_transform=posterior_transform,
                **kwargs,
            )
        if type(post) is GPyTorchPosterior:
            post = JitteredPosterior(post.distribution, self.fit_jitter_)
        return post
