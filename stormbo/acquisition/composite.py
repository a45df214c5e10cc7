r"""The acquisition of grey-box (composite) BO: expected improvement of a known sum of terms,
each modelled by its own GP (:mod:`stormbo.models.composite`; Astudillo & Frazier 2019).

Posterior samples of the terms are taken back to their units, summed, and the improvement is
measured on ``-Bilog(sum)``, the scalar that BoTorch maximizes: BoTorch's
``qLogExpectedImprovement`` (or ``qLogNoisyExpectedImprovement``) with a ``GenericMCObjective``
and ``best_f = max(-Bilog(y))`` over the evaluations.
"""

from __future__ import annotations

import numpy as np
import torch
from botorch.acquisition import AcquisitionFunction, qLogExpectedImprovement, qLogNoisyExpectedImprovement
from botorch.sampling import SobolQMCNormalSampler
from botorch.utils.sampling import manual_seed

from stormbo.models.composite import TermModel, bilog
from stormbo.validation import choice

__all__ = ["COMPOSITE_ACQUISITIONS", "composite_acquisition"]

#: BO's acquisition names that the composite form takes (both analytic and batch EI become
#: qLogEI of the sum; qlognei its noisy form).
COMPOSITE_ACQUISITIONS = ("logei", "qlogei", "qlognei")


def composite_acquisition(terms: TermModel, name: str, X: np.ndarray, y: np.ndarray, mc_samples: int = 256,
                          seed: int = 0) -> AcquisitionFunction:
    r"""The acquisition of the known sum of the modelled terms.

    Args:
        terms: The fitted :class:`TermModel` (with a model).
        name: ``"logei"`` / ``"qlogei"`` (``qLogExpectedImprovement``, ``best_f`` the best
            ``-Bilog(y)`` evaluated) or ``"qlognei"`` (``qLogNoisyExpectedImprovement`` with
            ``X`` as baseline).
        X: ``n x d`` evaluated decisions.
        y: ``n`` evaluated performances (lower is better; the sums of the terms).
        mc_samples: Quasi-MC samples of the terms' joint posterior.
        seed: Seed of the sampler (and of ``qlognei``'s pruning of the baseline).

    Returns:
        The acquisition function (higher is better).
    """
    choice(name, "composite BO's acquisition", COMPOSITE_ACQUISITIONS)
    sampler = SobolQMCNormalSampler(sample_shape=torch.Size([mc_samples]), seed=seed)
    if name == "qlognei":
        with manual_seed(seed):  # the pruning of the baseline draws its own samples (BoTorch: unseeded)
            return qLogNoisyExpectedImprovement(terms.model, X_baseline=torch.tensor(np.asarray(X, dtype=np.float64)),
                                                sampler=sampler, objective=terms.objective(), prune_baseline=True)
    best_f = (-bilog(torch.tensor(np.asarray(y, dtype=np.float64)))).max()  # the best evaluated sum
    return qLogExpectedImprovement(terms.model, best_f=best_f, sampler=sampler, objective=terms.objective())
