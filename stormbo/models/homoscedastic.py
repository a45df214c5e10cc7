r"""Homoscedastic Gaussian process: the paper's surrogate (Section 3.1).

``HomoscedasticGP`` is a BoTorch ``SingleTaskGP`` with the paper's squared-exponential
kernel (Eq. kenel-sqexp, :math:`k(x, x') = \sigma^2 \exp(-(x - x')^2 / 2 l^2)`, here with
one lengthscale per input by default), a constant mean, one noise variance shared by all
points, ``Normalize`` inputs and ``Standardize`` outcomes. Its hyperparameters maximize the
log marginal likelihood (Eq. log-like); no priors are placed on them (``priors="dim-scaled"``:
MAP with BoTorch's priors of Hvarfner et al. 2024 instead, for A/B). The shared parts
live in :mod:`stormbo.models.utils`.
"""

from __future__ import annotations

from botorch.models.utils.gpytorch_modules import get_gaussian_likelihood_with_lognormal_prior
from botorch.utils.sampling import manual_seed
from gpytorch.constraints import GreaterThan
from gpytorch.likelihoods import GaussianLikelihood
from torch import Tensor

from stormbo.models.base import SquaredExponentialGP
from stormbo.models.utils import (
    MIN_NOISE,
    PRIORS,
    fit_mll_with_jitter,
    validate_test_X,
)
from stormbo.validation import choice

__all__ = ["HomoscedasticGP"]


class HomoscedasticGP(SquaredExponentialGP):
    r"""Exact GP with the squared-exponential kernel and one noise level (Section 3.1).

    ``y = f(x) + e``, ``e ~ N(0, sigma_n^2)``, ``f ~ GP(c, s^2 exp(-|x - x'|^2 / 2 l^2))``
    with a constant mean ``c``. Inputs are scaled to the unit cube by ``Normalize`` with
    ``bounds``; outputs are standardized by ``Standardize(m=1)``; the posterior is
    returned in the original units of Y. Hyperparameters (``c``, ``s^2``, ``l``,
    ``sigma_n^2``) maximize the exact log marginal likelihood (L-BFGS-B, no priors by default); the
    noise variance is kept above ``1e-6`` in standardized units. ARD (one lengthscale
    per input) is on by default: the design spaces of stormbo have up to 11 valves of
    unequal influence. ``input_warping=True`` replaces ``Normalize`` by a learned
    Kumaraswamy warp of the inputs (``make_input_transform``; its two concentrations per
    input then carry BoTorch's log-normal priors).

    Example:
        >>> gp = HomoscedasticGP(train_X, train_Y, bounds=bounds).fit()
        >>> gp.posterior(test_X, observation_noise=True).variance
        >>> fit_gpytorch_mll(gp.mll)  # the same fit, through BoTorch

    Args:
        train_X: ``n x d`` training inputs (converted to ``torch.double``).
        train_Y: ``n x 1`` training observations.
        bounds: Optional ``2 x d`` bounds of the design space used by ``Normalize``.
            Default: the range of ``train_X``.
        ard: One lengthscale per input dimension (default) or a single shared one.
        input_warping: Learn a Kumaraswamy warp of each input (default: off).
        priors: None (default: maximum likelihood, no priors) or ``"dim-scaled"``: MAP
            with BoTorch's ``SingleTaskGP`` priors since 0.12 (Hvarfner et al. 2024): an
            RBF kernel without outputscale, ``LogNormal(sqrt(2) + log(d) / 2, sqrt(3))``
            lengthscales, ``LogNormal(-4, 1)`` noise kept above 1e-4.
        seed: Seed of torch's RNG during ``fit`` (restored afterwards), so that the same
            seed gives the same model.

    Attributes:
        bounds: ``2 x d`` input bounds.
        seed: The fit seed.
        fit_jitter_: Cholesky jitter that the fit needed (``None``: GPyTorch's default),
            also used by ``posterior`` and its samples; set by ``fit``.
    """

    def __init__(
        self,
        train_X: Tensor,
        train_Y: Tensor,
        *,
        bounds: Tensor | None = None,
        ard: bool = True,
        input_warping: bool = False,
        priors: str | None = None,
        seed: int = 0,
    ) -> None:
        choice(priors, "priors", PRIORS)
        if priors == "dim-scaled":
            likelihood = get_gaussian_likelihood_with_lognormal_prior()
        else:
            likelihood = GaussianLikelihood(noise_constraint=GreaterThan(MIN_NOISE))
            likelihood.noise = 0.1
        super().__init__(
            train_X, train_Y, likelihood=likelihood, bounds=bounds, ard=ard,
            input_warping=input_warping, priors=priors, seed=seed,
        )

    def fit(self) -> HomoscedasticGP:
        r"""Fit the hyperparameters by maximizing the log marginal likelihood.

        Returns:
            The fitted model itself, in eval mode.

        Raises:
            ModelFitError: if the covariance matrix stays non positive definite with
                the largest jitter.
        """
        with manual_seed(self.seed):
            self.fit_jitter_ = fit_mll_with_jitter(self, type(self).__name__)
        self.eval()
        return self

    def noise_variance(self, X: Tensor) -> Tensor:
        r"""Observation-noise variance at ``X`` in the original units of Y.

        Args:
            X: ``batch_shape x q x d`` (e.g. ``n x d``) inputs.

        Returns:
            ``batch_shape x q x 1`` noise variances, all equal for this model.
        """
        X = validate_test_X(X, self.bounds.shape[-1])
        noise = self.likelihood.noise.detach().reshape(())
        return (noise * self._y_scale()).expand(*X.shape[:-1], 1).clone()
