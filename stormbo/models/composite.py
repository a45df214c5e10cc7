r"""The model of grey-box (composite) BO: one GP per term of a known sum.

An objective of stormbo is a sum of public terms (``Objective.terms``: per basin a flow
exceedance, a flooding penalty, the water left at the end), each depending mostly on a few
controls. Instead of one GP of the scalar performance, :func:`fit_terms` fits one GP per
term, and :func:`stormbo.acquisition.composite.composite_acquisition` maximizes the expected improvement of their known
sum through an MC objective (Astudillo & Frazier 2019, "Bayesian optimization of composite
functions"): posterior samples of the terms are taken back to their units, summed, and
the improvement is measured on ``-Bilog(sum)``, the scalar that BoTorch maximizes.

- Each term goes through ``Bilog`` (``sign(t) log(|t| + 1)``: the terms are >= 0 and span
  orders of magnitude, 0 to ~1e9 on gamma), then ``Standardize``. A term constant over the
  data (e.g. a basin that never flooded) is not modelled: its value enters the sum as a
  constant. A term never negative in the data is held at >= 0 in the samples.
- The GPs are one batched multi-output BoTorch ``SingleTaskGP`` (an independent GP per
  term, each with its own hyperparameters: batch shape ``m``), with BoTorch's default
  dimension-scaled priors (Hvarfner et al. 2024), the same MAP fit as
  ``HomoscedasticGP(priors="dim-scaled")``, BO's scalar default: RBF lengthscales
  ``LogNormal(sqrt(2) + log(d) / 2, sqrt(3))``, noise ``LogNormal(-4, 1)``, ``Normalize``
  inputs, ``Standardize`` per term. The terms' hyperparameters are separable, so one
  L-BFGS-B run on the sum of their marginal log likelihoods
  (:func:`stormbo.models.utils.fit_mll_with_jitter`, seeded) reaches each term's own
  optimum: fitted one by one instead, the per-term MLLs agree to 3e-4, at 3.3x the time
  on gamma (10 varying terms, n = 25: 602 L-BFGS-B steps of one term against 159 joint
  ones, each costing about the same) and 2.8x on epsilon (6 terms, n = 29), measured
  side by side on one torch thread (on two the batched GP is the slower one, hence
  ``BayesianOptimization`` runs it on one: :func:`stormbo.models.utils.torch_threads`).
  The acquisition's posterior is one batched computation, not ``m``.
- The acquisition is BoTorch's ``qLogExpectedImprovement`` (or ``qLogNoisyExpectedImprovement``)
  with a ``GenericMCObjective`` and ``best_f = max(-Bilog(y))`` over the evaluations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from botorch.acquisition.objective import GenericMCObjective
from botorch.models import SingleTaskGP
from botorch.models.transforms.input import Normalize
from botorch.models.transforms.outcome import Standardize
from botorch.utils.sampling import manual_seed
from torch import Tensor

from stormbo.models.utils import fit_mll_with_jitter

__all__ = ["TermModel", "bilog", "fit_terms"]

def bilog(t: Tensor) -> Tensor:
    """``sign(t) log(|t| + 1)`` (BoTorch's ``Bilog``), elementwise."""
    return torch.sign(t) * torch.log1p(t.abs())


def _unbilog(z: Tensor) -> Tensor:
    """The inverse of :func:`bilog`: ``sign(z) (exp(|z|) - 1)``."""
    return torch.sign(z) * torch.expm1(z.abs())


@dataclass
class TermModel:
    r"""The fitted GPs of the varying terms and how they add up to the objective.

    Attributes:
        model: A ``SingleTaskGP`` of ``m`` outputs, one per modelled term, fitted to
            ``Bilog(term)`` (its posterior is over ``... x q x m``); None when nothing varies
            over the data.
        kept: ``m`` indices (into the ``n_terms`` columns) of the modelled terms.
        nonnegative: ``m`` booleans: the term was never negative in the data (its samples
            are held at >= 0).
        constant: Sum of the terms left out (constant over the data).
        jitter: The largest Cholesky jitter a fit needed (``None``: GPyTorch's default).
    """

    model: SingleTaskGP | None
    kept: np.ndarray
    nonnegative: Tensor
    constant: float
    jitter: float | None

    def objective(self) -> GenericMCObjective:
        r"""``samples (sample_shape x batch x q x m) -> -Bilog(sum of the m terms in their
        units + constant)`` (``sample_shape x batch x q``): higher is better."""
        nonnegative, constant = self.nonnegative, self.constant

        def negated_bilog_sum(samples: Tensor, X: Tensor | None = None) -> Tensor:
            terms = _unbilog(samples)
            terms = torch.where(nonnegative, terms.clamp_min(0.0), terms)
            return -bilog(terms.sum(dim=-1) + constant)

        return GenericMCObjective(negated_bilog_sum)


def fit_terms(X: np.ndarray, T: np.ndarray, bounds: np.ndarray, seed: int, max_steps: int | None = None
              ) -> TermModel:
    r"""One GP per term that varies over the data, fitted by MAP.

    Args:
        X: ``n x d`` evaluated decisions.
        T: ``n x n_terms`` term values of each evaluation (finite).
        bounds: ``2 x d`` bounds of the decisions (``Normalize``).
        seed: Seed of torch's RNG during the fit (restored afterwards).
        max_steps: L-BFGS-B steps of the joint fit (None: to convergence).

    Returns:
        The :class:`TermModel`.

    Raises:
        ValueError: ``T`` has NaN or infinite values, or shapes that disagree with ``X``.
    """
    X, T = np.asarray(X, dtype=np.float64), np.asarray(T, dtype=np.float64)
    if T.ndim != 2 or len(T) != len(X) or T.shape[1] < 1:
        raise ValueError(f"terms must be n x n_terms with n = {len(X)} rows, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        rows = sorted(set(np.nonzero(~np.isfinite(T))[0].tolist()))
        raise ValueError(f"the terms of evaluations {[r + 1 for r in rows]} are unknown (NaN) or infinite: "
                         "composite BO needs every evaluation's terms")
    varying = np.ptp(T, axis=0) > 0.0
    kept = np.nonzero(varying)[0]
    constant = float(T[0, ~varying].sum())
    nonnegative = torch.as_tensor(T[:, kept].min(axis=0) >= 0.0)
    if not len(kept):
        return TermModel(None, kept, nonnegative, constant, None)
    train_X = torch.tensor(X)  # copies (torch.tensor): X may be a read-only view of a pandas frame
    train_Y = bilog(torch.tensor(np.ascontiguousarray(T[:, kept])))  # row-major: the fit's float order
    B = torch.as_tensor(bounds, dtype=torch.double)
    with manual_seed(seed):
        model = SingleTaskGP(train_X, train_Y, input_transform=Normalize(d=X.shape[1], bounds=B),
                             outcome_transform=Standardize(m=train_Y.shape[-1]))
        model.bounds = B  # where fit_mll_with_jitter checks the fitted posterior
        jitter = fit_mll_with_jitter(model, f"composite SingleTaskGP of the terms {kept.tolist()}", max_steps)
    return TermModel(model.eval(), kept, nonnegative, constant, jitter)
