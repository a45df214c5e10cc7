r"""Thompson sampling over a discrete candidate set, with BoTorch's ``MaxPosteriorSampling``.

For a noisy objective (one random storm per evaluation) the improvement-based forms fail
in two ways, measured on the UQ experiment's 200 evaluations of ``UncertainTheta``
(``stormbo/uq``): against the best *observed* value, LogEI rewards variance only (``y = 1``
is observed at most openings under a small storm), and 199 of 200 evaluations landed
above the openings that work under every storm; against the best posterior mean, it
settled on the first opening that looked best (0.47) and stayed there, since the latent
variance of a flat, well-sampled mean is small everywhere. Thompson sampling (draw one
function from the latent posterior on candidates, evaluate its maximizer) explores in
proportion to the probability of being optimal and needs no incumbent: 64 of its 200
evaluations fell in 0.14-0.20 and the MLH-GP fitted to them recommends 0.17, next to the
empirical optimum 0.16 (``results/uq``).
"""

from __future__ import annotations

import logging
import warnings

import torch
from botorch.generation.sampling import MaxPosteriorSampling
from botorch.models.model import Model
from botorch.utils.sampling import manual_seed
from linear_operator.utils.warnings import NumericalWarning
from torch import Tensor
from torch.quasirandom import SobolEngine

from stormbo.validation import integer

__all__ = ["thompson_sampling"]

logger = logging.getLogger(__name__)


def thompson_sampling(
    model: Model,
    bounds: Tensor,
    q: int = 1,
    n_candidates: int | None = None,
    seed: int = 0,
) -> Tensor:
    r"""``q`` decisions by Thompson sampling from the latent posterior of ``model``.

    The candidates are ``n_candidates`` scrambled Sobol points in ``bounds`` (seeded with
    ``seed``); ``q`` posterior draws are taken jointly over them and the maximizer of
    each is returned, without replacement (BoTorch's ``MaxPosteriorSampling``). The
    model maximizes, like BoTorch's acquisitions.

    A joint draw over many close candidates needs a Cholesky jitter; GPyTorch adds it and
    warns (``NumericalWarning``), which is expected here and logged at DEBUG level.

    Args:
        model: A fitted single-output model (higher is better).
        bounds: ``2 x d`` bounds of the search.
        q: Number of decisions.
        n_candidates: Size of the candidate set (default ``min(5000, max(1000, 200 d))``).
        seed: Seed of the candidates and of the draws (bit-reproducible).

    Returns:
        ``q x d`` decisions.
    """
    bounds = torch.as_tensor(bounds, dtype=torch.double)
    d = bounds.shape[-1]
    if n_candidates is None:
        n_candidates = min(5000, max(1000, 200 * d))
    n_candidates = integer(n_candidates, "n_candidates")
    q = integer(q, "q", 1, n_candidates, bounds=f"[1, n_candidates={n_candidates}]")
    unit = SobolEngine(d, scramble=True, seed=seed).draw(n_candidates, dtype=torch.double)
    # inside the bounds by construction (the affine map can only round past them by an ulp)
    X_cand = torch.clamp(bounds[0] + (bounds[1] - bounds[0]) * unit, min=bounds[0], max=bounds[1])
    with torch.no_grad(), manual_seed(seed), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        X = MaxPosteriorSampling(model, replacement=False)(X_cand, num_samples=q)
    for w in caught:
        if issubclass(w.category, NumericalWarning):
            logger.debug("thompson_sampling: %s", w.message)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return X.reshape(q, d)
