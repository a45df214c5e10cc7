r"""Most likely heteroscedastic Gaussian process (Section 3.3, Algorithm 2).

After Kersting, Plagemann, Pfaff and Burgard (2007), "Most likely heteroscedastic
Gaussian process regression". The model is ``y = f(x) + e``, ``e ~ N(0, r(x))``, with
``log r`` itself a GP. BoTorch removed its ``HeteroskedasticSingleTaskGP`` in v0.13, and
its fixed-noise ``SingleTaskGP`` adds the *mean* training noise at new points; this
model adds ``r(X)`` at ``X`` itself.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from botorch.models import SingleTaskGP
from botorch.posteriors import Posterior
from botorch.sampling import MCSampler
from botorch.utils.sampling import manual_seed
from torch import Tensor

from stormbo.models.base import SquaredExponentialGP
from stormbo.models.homoscedastic import HomoscedasticGP
from stormbo.models.utils import (
    MIN_NOISE,
    copy_hyperparameters,
    fit_mll_with_jitter,
    validate_test_X,
    validate_train_data,
)
from stormbo.validation import integer, number

__all__ = ["MostLikelyHeteroscedasticGP", "log_variance_bias"]

#: Number of equal-probability nodes of the standard normal used by
#: ``log_variance_bias``.
_N_NODES = 4096


def _normal_nodes(n_nodes: int = _N_NODES) -> Tensor:
    u = (torch.arange(n_nodes, dtype=torch.double) + 0.5) / n_nodes
    return math.sqrt(2.0) * torch.erfinv(2.0 * u - 1.0)


def log_variance_bias(rho: Tensor) -> Tensor:
    r"""``E[log((1 - rho) a^2 + rho)]`` for ``a ~ N(0, 1)``, elementwise in ``rho``.

    This is the mean of ``log(v / r)`` for the variance estimate ``v`` of
    ``MostLikelyHeteroscedasticGP`` at a training point whose latent posterior variance
    is ``rho`` times its noise variance ``r``. At ``rho = 0`` it is ``E[log chi2_1] =
    -log(2) - gamma = -1.2704``; at ``rho = 1`` it is 0. Computed by the midpoint rule
    over 4096 equal-probability nodes of ``N(0, 1)`` (error below 2e-3).

    Args:
        rho: Tensor of ratios in ``[0, 1]`` (clamped), any shape.

    Returns:
        Tensor of the same shape, ``<= 0``.
    """
    rho = rho.clamp(0.0, 1.0).unsqueeze(-1)
    a2 = _normal_nodes().to(rho) ** 2
    return torch.log((1.0 - rho) * a2 + rho).mean(dim=-1)


class MostLikelyHeteroscedasticGP(SquaredExponentialGP):
    r"""Most likely heteroscedastic GP: Algorithm 2 of the paper (Kersting et al. 2007).

    The model itself is GP3 of Eq. gp3-cov: an exact GP with the squared-exponential
    kernel of ``HomoscedasticGP`` and a fixed diagonal noise ``R = diag(r(x_i))``,
    ``r(x) = exp(mu_GP2(x))`` (Eq. hgp-gp3), where GP2 (``noise_model``, a
    ``HomoscedasticGP``) models the log noise variance in the original units of Y.
    ``posterior(X, observation_noise=True)`` adds ``r(X)`` at ``X`` itself, so its
    variance is the latent variance plus ``noise_variance(X)``.

    ``fit`` runs Algorithm 2:

    1. GP1 = ``HomoscedasticGP`` fitted to the data (the current model ``G``).
    2. Empirical noise at each training point (Eq. hgp-var), with ``s = n_samples``
       draws ``z_i^j = mu_G(x_i) + sqrt(K_G(x_i)) e_ij`` from the *latent* posterior of
       ``G`` (``K`` of Eq. me-cov, without noise) and fixed standard normal ``e_ij``:
       ``v_i = s^-1 sum_j (y_i - z_i^j)^2``.
    3. GP2 = ``HomoscedasticGP`` fitted to ``t_i = log v_i - log_variance_bias(rho_i)``.
    4. GP3 = this model, noise ``R = exp(mu_GP2(x_i))``, kernel hyperparameters refitted
       by maximizing the log marginal likelihood; ``G`` = GP3.
    5. Converged when ``max_i |log r_new(x_i) - log r_old(x_i)| < tol`` (``r_old`` is
       GP1's constant noise at the first pass); otherwise back to 2, at most
       ``max_iter`` passes. ``n_iterations_`` and ``converged_`` record the outcome and
       ``convergence_history_`` the successive changes.

    Choices, and why:

    * No factor 0.5 in Eq. hgp-var. Kersting draws ``z_i^j`` from the *predictive*
      distribution, noise included, so ``E (y_i - z_i^j)^2 = r_i + r_G(x_i)`` and 0.5
      averages the truth with the current estimate: right at the fixed point, but each
      pass closes only half of the gap (on the 1-D test of ``tests/models``, noise std
      ``0.02 + x^2``, n = 200, that version took 16-20 passes, this one 6-7, for a
      similar error). With latent draws, ``E (y_i - z_i^j)^2 = E(y_i - mu_i)^2 + K_i =
      (r_i - K_i) + K_i = r_i`` exactly under the model (the in-sample residual
      covariance of an exact GP is ``R - Sigma_f``), so the estimate is unbiased at
      every pass, and a factor 0.5 would halve it.
    * Log bias. GP2 is fitted to logs, and ``E[log v] != log E[v]``: with ``rho_i =
      K_i / r_G(x_i)`` (latent over noise variance of ``G`` at ``x_i``, in ``[0, 1)``),
      ``v_i / r_i`` is distributed as ``(1 - rho_i) a^2 + rho_i``, ``a ~ N(0, 1)``,
      whose log has mean ``log_variance_bias(rho_i)``: ``E[log chi2_1] = -1.27`` where
      the GP barely knows ``f`` (``rho -> 0``), 0 where it knows ``f`` as well as the
      noise allows. Subtracting it per point makes ``E[t_i] = log r_i``; a single
      +1.27 would overstate the noise where ``rho`` is large. (The ``s`` draws add a
      further O(``rho / s``) spread to ``v_i``, neglected; ``v_i`` is floored at
      ``1e-12`` of Var(Y) before the log.)
    * ``r(x) = exp(mu_GP2(x))`` as in Eq. nos-esti, i.e. the median, not the mean, of
      the log-normal noise predicted by GP2; its values, like GP1's noise, are kept
      above ``1e-6`` Var(Y).
    * GP2 has one lengthscale (``noise_ard=False``): its targets carry the large
      noise of log squared residuals (variance up to ``pi^2 / 2 = 4.9``), from which
      ARD learns spurious per-input structure, e.g. a 1.9-fold spread of the noise std
      on constant-noise data in d = 4 (1.00 without ARD).
    * Warm starts: GP3 starts from GP1's kernel hyperparameters and each later GP2 or
      GP3 fit from the previous one, and the ``e_ij`` are drawn once (from a
      ``torch.Generator`` seeded with ``seed``), so that each pass is a deterministic
      map of the previous one.

    Example:
        >>> model = MostLikelyHeteroscedasticGP(train_X, train_Y).fit()
        >>> model.noise_variance(test_X)  # n x 1, units of Y squared
        >>> model.posterior(test_X, observation_noise=True).variance

    Args:
        train_X: ``n x d`` training inputs (converted to ``torch.double``).
        train_Y: ``n x 1`` training observations.
        bounds: Optional ``2 x d`` bounds of the design space used by the ``Normalize``
            input transform of GP1, GP2 and GP3. Default: the range of ``train_X``.
        ard: One lengthscale per input for GP1 and GP3 (default) or a shared one.
        noise_ard: One lengthscale per input for GP2 (default: a shared one).
        input_warping: A learned Kumaraswamy warp of the inputs of GP1, GP2 and GP3
            (``make_input_transform``; default: off). Without it a stationary kernel
            explains a steep part of the mean as noise: on the UQ scenario Algorithm 2
            then oscillated (largest change of ``log r`` 1.4, 1.2, 1.3, 1.4, 1.4 over
            five passes) and the noise std at the closed valve came out 2x too large;
            with it, it converged in 10 passes (2.44, 1.95, ..., 0.05, 0.03).
        n_samples: ``s`` of Eq. hgp-var, draws per training point.
        max_iter: Cap on the passes of steps 2-4.
        tol: Convergence tolerance on the log noise variance at the training points.
        seed: Seed of the draws and of torch's RNG during ``fit`` (restored afterwards);
            the same seed and the same torch thread count give a bit-identical model
            (the thread count is the caller's: a process per core sets one).

    Attributes:
        noise_model: GP2, a fitted ``HomoscedasticGP`` of the log noise variance
            (``None`` before ``fit``).
        n_iterations_: Passes of steps 2-4 run by ``fit``.
        converged_: Whether the criterion was met within ``max_iter`` passes.
        convergence_history_: ``max |change in log r|`` at the training points, one
            float per pass.
        fit_jitter_: Cholesky jitter GP3 needed (``None``: GPyTorch's default).
    """

    def __init__(
        self,
        train_X: Tensor,
        train_Y: Tensor,
        *,
        bounds: Tensor | None = None,
        ard: bool = True,
        noise_ard: bool = False,
        input_warping: bool = False,
        n_samples: int = 200,
        max_iter: int = 10,
        tol: float = 0.05,
        seed: int = 0,
    ) -> None:
        train_X, train_Y, bounds = validate_train_data(train_X, train_Y, bounds)
        n_samples, max_iter = integer(n_samples, "n_samples"), integer(max_iter, "max_iter")
        tol = number(tol, "tol", 0.0, closed=False)
        # Placeholder noise (10% of Var(Y)) until ``fit`` replaces it by R.
        y_var = train_Y.var()
        if y_var < 1e-16:  # constant Y: Standardize leaves it unscaled
            y_var = torch.ones_like(y_var)
        super().__init__(
            train_X, train_Y, torch.full_like(train_Y, 0.1) * y_var, bounds=bounds, ard=ard,
            input_warping=input_warping, seed=seed,
        )
        self.noise_ard = noise_ard
        self.n_samples = int(n_samples)
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        self._train_Y = train_Y  # original units (``train_targets`` are standardized)
        self.noise_model: HomoscedasticGP | None = None
        self.n_iterations_: int = 0
        self.converged_: bool = False
        self.convergence_history_: list[float] = []

    @property
    def _train_X(self) -> Tensor:
        """The training inputs in original units: BoTorch's own copy (one copy only)."""
        if self._has_transformed_inputs:
            return self._original_train_inputs
        return self.train_inputs[0]

    # ----------------------------------------------------------------- fitting
    def _noise_floor(self) -> Tensor:
        """Smallest noise variance, in original units: 1e-6 Var(Y)."""
        return MIN_NOISE * self._y_scale()

    def _empirical_log_variance(self, model: SingleTaskGP, eps: Tensor) -> Tensor:
        r"""Bias-corrected log variance targets ``t`` (``n x 1``) of Eq. hgp-var."""
        X, Y = self._train_X, self._train_Y
        with torch.no_grad():
            latent = model.posterior(X).distribution
            mu = latent.mean.unsqueeze(-1)  # n x 1
            # The diagonal itself: ``.variance`` warns below 1e-10, which the latent
            # variance of a near-interpolating GP reaches at its training points.
            K = latent.lazy_covariance_matrix.diagonal(dim1=-1, dim2=-2)
            K = K.clamp_min(0.0).unsqueeze(-1)
            r_G = model.noise_variance(X)
            z = mu + K.sqrt() * eps  # n x s draws from the latent posterior
            v = ((Y - z) ** 2).mean(dim=-1, keepdim=True)
            v = v.clamp_min(1e-6 * self._noise_floor())
            rho = (K / r_G).clamp(0.0, 1.0)
            return v.log() - log_variance_bias(rho)

    def fit(self) -> MostLikelyHeteroscedasticGP:
        r"""Run Algorithm 2 and fit GP1, GP2 and GP3.

        Returns:
            The fitted model itself (GP3), in eval mode.

        Raises:
            ModelFitError: if GP1, GP2 or GP3 stays non positive definite with the
                largest jitter.
        """
        with manual_seed(self.seed):
            self._run_algorithm_2()
        self.eval()
        return self

    def _run_algorithm_2(self) -> None:
        X = self._train_X
        n = X.shape[0]
        gen = torch.Generator().manual_seed(self.seed)
        eps = torch.randn(n, self.n_samples, generator=gen, dtype=torch.double)
        scale = self._y_scale()
        floor = self._noise_floor()

        gp1 = HomoscedasticGP(
            X, self._train_Y, bounds=self.bounds, ard=self.ard,
            input_warping=self.input_warping, seed=self.seed,
        ).fit()
        copy_hyperparameters(gp1, self)
        current: SingleTaskGP = gp1
        log_r_old = gp1.noise_variance(X).log()
        gp2_old: HomoscedasticGP | None = None
        self.convergence_history_ = []
        self.converged_ = False
        for it in range(1, self.max_iter + 1):
            targets = self._empirical_log_variance(current, eps)
            gp2 = HomoscedasticGP(
                X, targets, bounds=self.bounds, ard=self.noise_ard,
                input_warping=self.input_warping, seed=self.seed,
            )
            if gp2_old is not None:
                copy_hyperparameters(gp2_old, gp2)
            gp2.fit()
            for p in gp2.parameters():
                p.requires_grad_(False)
            self.train()
            self.noise_model = gp2
            with torch.no_grad():
                log_r = gp2.posterior(X).mean.clamp_min(floor.log())
            self.likelihood.noise = (log_r.exp() / scale).squeeze(-1)
            self.fit_jitter_ = fit_mll_with_jitter(self, type(self).__name__)
            self.eval()
            change = (log_r - log_r_old).abs().max().item()
            self.convergence_history_.append(change)
            self.n_iterations_ = it
            log_r_old, gp2_old, current = log_r, gp2, self
            if change < self.tol:
                self.converged_ = True
                break

    # --------------------------------------------------------------- prediction
    def noise_variance(self, X: Tensor) -> Tensor:
        r"""Input-dependent noise variance ``r(X) = exp(mu_GP2(X))`` (Eq. nos-esti).

        Args:
            X: ``batch_shape x q x d`` (e.g. ``n x d``) inputs.

        Returns:
            ``batch_shape x q x 1`` noise variances in the original units of Y
            (squared), floored at ``1e-6`` Var(Y).

        Raises:
            RuntimeError: before ``fit``.
        """
        if self.noise_model is None:
            raise RuntimeError(
                "MostLikelyHeteroscedasticGP is not fitted: call .fit() first."
            )
        X = validate_test_X(X, self.bounds.shape[-1])
        log_r = self.noise_model.posterior(X).mean
        return log_r.exp().clamp_min(self._noise_floor())

    def posterior(
        self,
        X: Tensor,
        output_indices: list[int] | None = None,
        observation_noise: bool | Tensor = False,
        posterior_transform: Any = None,
        **kwargs: Any,
    ) -> Posterior:
        r"""Posterior of GP3 at ``X`` in the original units of Y.

        Args:
            X: ``batch_shape x q x d`` inputs.
            output_indices: As in ``SingleTaskGP.posterior`` (one output here).
            observation_noise: ``False``: the latent ``f``. ``True``: ``y``, with the
                input-dependent noise ``noise_variance(X)`` added on the diagonal at
                ``X``. A tensor (``batch_shape x q x 1``, standardized units, as in
                BoTorch): that noise.
            posterior_transform: Optional BoTorch ``PosteriorTransform``.

        Returns:
            A ``JitteredPosterior`` (a ``GPyTorchPosterior``) over ``batch_shape x q x 1``.
        """
        if observation_noise is True:
            observation_noise = self._standardized_noise(X)
        return super().posterior(
            X,
            output_indices=output_indices,
            observation_noise=observation_noise,
            posterior_transform=posterior_transform,
            **kwargs,
        )

    def _standardized_noise(self, X: Tensor) -> Tensor:
        """``noise_variance(X)`` in the standardized units of ``train_targets``."""
        return self.noise_variance(X) / self._y_scale()

    # --------------------------------------------------------------- fantasies
    def condition_on_observations(
        self, X: Tensor, Y: Tensor, noise: Tensor | None = None, **kwargs: Any
    ) -> MostLikelyHeteroscedasticGP:
        r"""The model conditioned on observations ``Y`` at ``X``, with noise ``r(X)``.

        As ``SingleTaskGP.condition_on_observations``, except that the default noise
        at the new points is the model's own ``noise_variance(X)``, not the mean noise
        of the training data. GP2 (``noise_model``) and the hyperparameters are kept;
        the training data in original units (``_train_X``, ``_train_Y``) are extended
        like ``train_inputs`` and ``train_targets``.

        Args:
            X: ``batch_shape x n' x d`` new inputs.
            Y: ``batch_shape' x n' x 1`` observations in the original units of Y
                (``batch_shape'`` broadcastable to ``batch_shape``, e.g. fantasies).
            noise: Optional ``batch_shape x n' x 1`` noise variances in standardized
                units (BoTorch's convention). Default: ``noise_variance(X)``,
                standardized.

        Returns:
            A new ``MostLikelyHeteroscedasticGP`` with ``n + n'`` training points.
        """
        X = validate_test_X(X, self.bounds.shape[-1])
        Y = torch.as_tensor(Y).to(X)
        if noise is None:
            noise = self._standardized_noise(X)
        fantasy = super().condition_on_observations(X, Y, noise=noise, **kwargs)
        batch = fantasy.train_targets.shape[:-1]
        old = self._train_Y.expand(*batch, *self._train_Y.shape[-2:])
        fantasy._train_Y = torch.cat([old, Y.expand(*batch, *Y.shape[-2:])], dim=-2).detach()
        return fantasy

    def fantasize(
        self,
        X: Tensor,
        sampler: MCSampler,
        observation_noise: Tensor | None = None,
        **kwargs: Any,
    ) -> MostLikelyHeteroscedasticGP:
        r"""A fantasy model: draws of ``y`` at ``X``, conditioned on with noise ``r(X)``.

        As ``Model.fantasize``, except that the default ``observation_noise`` is the
        model's own ``noise_variance(X)`` (standardized), both for the draws and for
        the conditioning, not the mean noise of the training data.

        Args:
            X: ``batch_shape x n' x d`` inputs.
            sampler: The sampler of the fantasy observations.
            observation_noise: Optional ``batch_shape x n' x 1`` noise variances in
                standardized units; default ``noise_variance(X)``.
            kwargs: Passed to ``condition_on_observations``.

        Returns:
            The fantasy model, of batch shape ``sampler.sample_shape x batch_shape``.
        """
        X = validate_test_X(X, self.bounds.shape[-1])
        if observation_noise is None:
            observation_noise = self._standardized_noise(X)
        return super().fantasize(X, sampler, observation_noise=observation_noise, **kwargs)
