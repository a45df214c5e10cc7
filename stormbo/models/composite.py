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

Penalties as constraints (``constraints`` of :func:`fit_terms`): a term that is a fixed
penalty for breaking a limit (``Objective.constraint_terms``: "node 004 floods", 1e9 a step
on epsilon) is left out of the sum and modelled instead through its continuous proxy
(``<= 0``: the limit is kept; the fill of the node, then its flooded volume), one more
output of the same batched GP (on ``Bilog`` too, which keeps its sign: a flooded node's
``log(1 + volume)`` of 10-18 on epsilon would otherwise dwarf the fills of -1 to 0 of the
nodes that kept it, and place the modelled limit next to them). The acquisition is then BoTorch's
constrained qLogEI (Ament et al. 2023: the improvement of the sum of the other terms,
weighted by the fat-tailed smoothed probability that every proxy is ``<= 0``), with
``best_f`` the best such sum among the evaluations that kept every limit (the worst
evaluated sum if none did yet), as expected constrained improvement (Gardner et al. 2014;
trieste's, with which the pystorms authors tune their controllers).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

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
        model: A ``SingleTaskGP`` of ``m + c`` outputs, one per modelled term, fitted to
            ``Bilog(term)``, then one per modelled constraint proxy (``Bilog(proxy)``, of the
            same sign; its posterior is over
            ``... x q x (m + c)``); None when nothing varies over the data.
        kept: ``m`` indices (into the ``n_terms`` columns) of the modelled terms.
        nonnegative: ``m`` booleans: the term was never negative in the data (its samples
            are held at >= 0).
        constant: Sum of the terms left out (constant over the data).
        jitter: The largest Cholesky jitter a fit needed (``None``: GPyTorch's default).
        proxies: ``c`` indices (into the ``n_constraints`` proxies) of the modelled ones,
            outputs ``m .. m + c - 1`` of ``model``.
        in_sum: ``n_terms`` booleans: the term is in the objective's sum (not a constraint).
    """

    model: SingleTaskGP | None
    kept: np.ndarray
    nonnegative: Tensor
    constant: float
    jitter: float | None
    proxies: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    in_sum: np.ndarray | None = None

    def objective(self) -> GenericMCObjective:
        r"""``samples (sample_shape x batch x q x (m + c)) -> -Bilog(sum of the m terms in
        their units + constant)`` (``sample_shape x batch x q``): higher is better."""
        nonnegative, constant, m = self.nonnegative, self.constant, len(self.kept)

        def negated_bilog_sum(samples: Tensor, X: Tensor | None = None) -> Tensor:
            terms = _unbilog(samples[..., :m])
            terms = torch.where(nonnegative, terms.clamp_min(0.0), terms)
            return -bilog(terms.sum(dim=-1) + constant)

        return GenericMCObjective(negated_bilog_sum)

    def constraints(self) -> list:
        r"""One callable per modelled proxy, ``samples -> proxy`` (``<= 0``: feasible), as
        BoTorch's constrained acquisitions take them (empty without constraints)."""
        m = len(self.kept)
        return [lambda Z, k=m + j: Z[..., k] for j in range(len(self.proxies))]


def fit_terms(X: np.ndarray, T: np.ndarray, bounds: np.ndarray, seed: int, max_steps: int | None = None,
              C: np.ndarray | None = None, constrained: Sequence[int] = ()) -> TermModel:
    r"""One GP per term that varies over the data (and per constraint proxy), fitted by MAP.

    Args:
        X: ``n x d`` evaluated decisions.
        T: ``n x n_terms`` term values of each evaluation (finite).
        bounds: ``2 x d`` bounds of the decisions (``Normalize``).
        seed: Seed of torch's RNG during the fit (restored afterwards).
        max_steps: L-BFGS-B steps of the joint fit (None: to convergence).
        C: ``n x n_constraints`` proxies of the constraint terms (``<= 0``: the limit is
            kept), or None: no constraints.
        constrained: The ``n_constraints`` columns of ``T`` that are those terms (left out
            of the sum: the proxies model them).

    Returns:
        The :class:`TermModel`.

    Raises:
        ValueError: ``T`` has NaN or infinite values (e.g. evaluations read back from a log
            older than the term columns), or shapes that disagree.
    """
    X, T = np.asarray(X, dtype=np.float64), np.asarray(T, dtype=np.float64)
    if T.ndim != 2 or len(T) != len(X) or T.shape[1] < 1:
        raise ValueError(f"terms must be n x n_terms with n = {len(X)} rows, got shape {T.shape}")
    C = np.empty((len(X), 0)) if C is None else np.asarray(C, dtype=np.float64)
    constrained = np.asarray(constrained, dtype=np.int64).reshape(-1)
    if C.shape != (len(X), len(constrained)):
        raise ValueError(f"the proxies must be n x n_constraints = {len(X)} x {len(constrained)}, got {C.shape}")
    for what, values in (("terms", T), ("constraint proxies", C)):
        if not np.all(np.isfinite(values)):
            rows = sorted(set(np.nonzero(~np.isfinite(values))[0].tolist()))
            raise ValueError(f"the {what} of evaluations {[r + 1 for r in rows]} are unknown (NaN) or infinite: "
                             f"composite BO needs every evaluation's {what} (a log written before their columns?)")
    varying = np.ptp(T, axis=0) > 0.0
    in_sum = np.ones(T.shape[1], dtype=bool)
    in_sum[constrained] = False
    kept = np.nonzero(varying & in_sum)[0]
    constant = float(T[0, ~varying & in_sum].sum())
    proxies = np.nonzero(np.ptp(C, axis=0) > 0.0)[0]  # a proxy constant over the data says nothing
    nonnegative = torch.as_tensor(T[:, kept].min(axis=0) >= 0.0)
    if not len(kept) + len(proxies):
        return TermModel(None, kept, nonnegative, constant, None, proxies, in_sum)
    train_X = torch.tensor(X)  # copies (torch.tensor): X may be a read-only view of a pandas frame
    train_Y = bilog(torch.tensor(np.hstack([T[:, kept], C[:, proxies]])))
    B = torch.as_tensor(bounds, dtype=torch.double)
    with manual_seed(seed):
        model = SingleTaskGP(train_X, train_Y, input_transform=Normalize(d=X.shape[1], bounds=B),
                             outcome_transform=Standardize(m=train_Y.shape[-1]))
        model.bounds = B  # where fit_mll_with_jitter checks the fitted posterior
        what = f"the terms {kept.tolist()}" + (f" and proxies {proxies.tolist()}" if len(proxies) else "")
        jitter = fit_mll_with_jitter(model, f"composite SingleTaskGP of {what}", max_steps)
    return TermModel(model.eval(), kept, nonnegative, constant, jitter, proxies, in_sum)
