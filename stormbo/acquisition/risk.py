r"""Risk measures of the performance over a storm ensemble, as BoTorch MC objectives.

Each of ``n_w`` storms has probability ``1 / n_w``; larger performance is worse.
:func:`risk_weights` writes every measure as a weighted sum of the storms' outcomes
(CVaR: the mean of the worst ``1 - alpha`` of the mass, Rockafellar-Uryasev; VaR: the
``alpha`` quantile; the mean; the worst case), :class:`RiskMeasure` applies it to a
model's posterior samples (BoTorch's ``RiskMeasureMCObjective``) of a model over every
storm (:class:`stormbo.models.over_storms.OverStorms`). Used by :class:`~stormbo.optim.risk_bo.RiskAwareBO`.

Why not BoTorch's ``CVaR`` / ``VaR``: they average the ``n_w - ceil(n_w alpha) + 1`` lowest
samples, three of 20 storms at ``alpha = 0.9``, where the tail of mass 0.1 holds two (and
their VaR is the third worst, not the second); these are exact for ``n_w`` equiprobable
storms (tested against an independent numpy computation).
"""

from __future__ import annotations

import contextlib
import math
import warnings
from typing import Any, Iterator

import numpy as np
import torch
from botorch.acquisition.risk_measures import RiskMeasureMCObjective
from linear_operator.utils.warnings import NumericalWarning
from torch import Tensor

from stormbo.validation import choice

__all__ = ["RISKS", "RiskMeasure", "empirical_risk", "quiet_jitter", "risk_weights", "transform",
           "untransform"]

#: The risk measures by name (lower is better: they read the upper tail of the performance).
RISKS = ("cvar", "var", "mean", "worst")


def risk_weights(losses: Tensor, risk: str, alpha: float) -> Tensor:
    r"""Weights ``w`` with ``risk(L) = sum_k w_k L_k`` over the last dimension (``n_w``
    equiprobable storms; larger ``L`` is worse).

    - ``cvar``: ``1 / (n_w (1 - alpha))`` on the worst ``floor(n_w (1 - alpha))`` storms and
      the remaining mass on the next one (Rockafellar-Uryasev for a discrete uniform law);
    - ``var``: 1 on the ``ceil(n_w alpha)``-th smallest (the ``alpha`` quantile, ``inverted_cdf``);
    - ``worst``: 1 on the largest; ``mean``: ``1 / n_w`` on each.

    Args:
        losses: ``... x n_w`` tensor.
        risk: One of :data:`RISKS`.
        alpha: Risk level in (0, 1) (ignored by ``mean`` and ``worst``).

    Returns:
        ``... x n_w`` tensor of weights (summing to 1), without gradient.
    """
    choice(risk, "risk", RISKS)
    n = losses.shape[-1]
    by_rank = torch.zeros(n, dtype=losses.dtype, device=losses.device)  # rank 0 = the worst
    if risk == "mean":
        return torch.full_like(losses, 1.0 / n)
    if risk == "worst":
        by_rank[0] = 1.0
    elif risk == "var":
        by_rank[n - math.ceil(n * alpha - 1e-9)] = 1.0
    else:  # cvar
        mass = n * (1.0 - alpha)  # in units of one storm
        full = min(math.floor(mass + 1e-9), n)
        by_rank[:full] = 1.0 / mass
        rest = mass - full
        if full < n and rest > 1e-9:
            by_rank[full] = rest / mass
    order = torch.argsort(losses.detach(), dim=-1, descending=True, stable=True)
    return torch.zeros_like(losses).scatter(-1, order, by_rank.expand_as(losses).clone())


def empirical_risk(outcomes: Any, risk: str = "cvar", alpha: float = 0.9) -> np.ndarray:
    r"""The risk measure of each decision over its simulated storms (equiprobable).

    Args:
        outcomes: ``n x n_w`` performances (one row per decision; a ``n_w`` vector is one row).
        risk: One of :data:`RISKS`.
        alpha: Risk level in (0, 1).

    Returns:
        ``n`` array: ``sum_k w_k outcomes_k`` with the weights of :func:`risk_weights`.
    """
    L = torch.as_tensor(np.atleast_2d(np.asarray(outcomes, dtype=np.float64)))
    return (risk_weights(L, risk, alpha) * L).sum(-1).numpy()


class RiskMeasure(RiskMeasureMCObjective):
    r"""The risk measure of the performance over the ensemble, as a BoTorch MC objective.

    The model is fitted to ``-transform(y)``; each sample is mapped back to the performance
    ``y`` (``untransform``), reduced over its ``n_w`` storms by :func:`risk_weights`, and
    negated (BoTorch maximizes): ``forward`` returns ``-risk(y)``.

    Args:
        risk: One of :data:`RISKS`.
        alpha: Risk level in (0, 1).
        n_w: Storms per decision (the ``AppendFeatures`` block size).
        transform: ``"log"`` (``y`` was fitted as BoTorch's ``Bilog``) or ``"none"``.
    """

    def __init__(self, risk: str, alpha: float, n_w: int, transform: str = "log") -> None:
        super().__init__(n_w=n_w)
        self.risk, self.alpha, self.transform = risk, alpha, transform

    def losses(self, samples: Tensor) -> Tensor:
        r"""``sample_shape x batch_shape x (q * n_w) x 1`` model samples to performances,
        ``sample_shape x batch_shape x q x n_w``."""
        return untransform(-self._prepare_samples(samples), self.transform)

    def forward(self, samples: Tensor, X: Tensor | None = None) -> Tensor:
        losses = self.losses(samples)
        return -(risk_weights(losses, self.risk, self.alpha) * losses).sum(dim=-1)


def transform(y: np.ndarray, name: str) -> np.ndarray:
    """``Bilog`` (``sign(y) log1p(|y|)``) for ``"log"``, the identity for ``"none"``.

    Three spellings of Bilog stay, each bit-for-bit what its committed runs were made with:
    BoTorch's ``Bilog`` (``log(|y| + 1)``) in BO's scalar GP, torch's ``log1p`` in composite BO
    (:func:`stormbo.models.composite.bilog`), numpy's ``log1p`` here. They agree to the last bit
    or two only: numpy's and torch's ``log1p`` differ in the last bit on 2.4% of 1.1e6 lognormal
    values, so one spelling would change the histories of the committed runs."""
    return np.sign(y) * np.log1p(np.abs(y)) if name == "log" else np.asarray(y, dtype=np.float64)


def untransform(z: Tensor, name: str) -> Tensor:
    """The inverse of :func:`transform` (``sign(z) expm1(|z|)`` for ``"log"``)."""
    return torch.sign(z) * torch.expm1(torch.abs(z)) if name == "log" else z


@contextlib.contextmanager
def quiet_jitter() -> Iterator[None]:
    """GPyTorch's NumericalWarning when a joint posterior over near-identical storms needs
    jitter (1e-8) to sample: expected here (storms of close depth are almost the same
    input), so not shown."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=NumericalWarning)
        yield
