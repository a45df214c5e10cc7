r"""A small factory over BoTorch's improvement-based acquisition functions.

Names (case-insensitive):

=========  ===========================================  ======  ==========
name       BoTorch class                                q       noisy
=========  ===========================================  ======  ==========
logei      ``LogExpectedImprovement`` (analytic)         1       no
ei         ``ExpectedImprovement`` (analytic, legacy)    1       no
qlogei     ``qLogExpectedImprovement`` (MC)              any     no
qei        ``qExpectedImprovement`` (MC, legacy)         any     no
qlognei    ``qLogNoisyExpectedImprovement`` (MC)         any     yes
qnei       ``qNoisyExpectedImprovement`` (MC, legacy)    any     yes
=========  ===========================================  ======  ==========

The Log forms are the defaults: the legacy ones vanish numerically far from the incumbent
(BoTorch warns about it), which is where a penalized stormwater objective puts most of the
domain. Like BoTorch, everything here maximizes: the optimizers fit the model to the
negated (transformed) performance.
"""

from __future__ import annotations

import logging
import warnings

import torch
from botorch.acquisition import (
    AcquisitionFunction,
    ExpectedImprovement,
    LogExpectedImprovement,
    qExpectedImprovement,
    qLogExpectedImprovement,
    qLogNoisyExpectedImprovement,
    qNoisyExpectedImprovement,
)
from botorch.models.model import Model
from botorch.optim import optimize_acqf
from botorch.sampling import SobolQMCNormalSampler
from botorch.utils.sampling import manual_seed
from torch import Tensor

from stormbo.validation import choice

logger = logging.getLogger(__name__)

ACQUISITIONS = {
    "logei": (LogExpectedImprovement, "analytic"),
    "ei": (ExpectedImprovement, "analytic"),
    "qlogei": (qLogExpectedImprovement, "mc"),
    "qei": (qExpectedImprovement, "mc"),
    "qlognei": (qLogNoisyExpectedImprovement, "noisy"),
    "qnei": (qNoisyExpectedImprovement, "noisy"),
}


def default_acquisition(q: int = 1, noisy: bool = False) -> str:
    """The default name: ``logei`` for q = 1, ``qlogei`` for batches, ``qlognei`` if noisy.

    Args:
        q: Batch size.
        noisy: Whether the observations are noisy.
    """
    if noisy:
        return "qlognei"
    return "logei" if q == 1 else "qlogei"


def make_acquisition(
    name: str,
    model: Model,
    train_X: Tensor,
    train_Y: Tensor,
    q: int = 1,
    mc_samples: int = 256,
    seed: int = 0,
) -> AcquisitionFunction:
    r"""Build an acquisition function by name.

    Args:
        name: One of ``ACQUISITIONS`` (case-insensitive).
        model: A fitted single-output BoTorch model (higher is better).
        train_X: ``n x d`` training inputs (the noisy forms' ``X_baseline``).
        train_Y: ``n x 1`` training targets in the model's output scale.
        q: Batch size the acquisition will be optimized for.
        mc_samples: Quasi-MC samples of the MC forms.
        seed: Seed of the MC sampler (and of the noisy forms' pruning of the baseline, which
            BoTorch's ``prune_inferior_points`` would otherwise draw from torch's global
            generator: the same seed gives the same acquisition whatever ran before).

    Returns:
        The acquisition function.
    """
    key = choice(name.lower(), "acquisition", ACQUISITIONS)
    cls, kind = ACQUISITIONS[key]
    if kind == "analytic" and q != 1:
        raise ValueError(f"{key} is analytic (q = 1 only); use q{key} for batches of q = {q}")
    if kind == "analytic":
        return cls(model=model, best_f=train_Y.max())
    sampler = SobolQMCNormalSampler(sample_shape=torch.Size([mc_samples]), seed=seed)
    if kind == "mc":
        return cls(model=model, best_f=train_Y.max(), sampler=sampler)
    with manual_seed(seed):  # the pruning of the baseline draws its own samples (BoTorch: unseeded)
        return cls(model=model, X_baseline=train_X, sampler=sampler, prune_baseline=True)


def optimize_acquisition(
    acq_function: AcquisitionFunction,
    bounds: Tensor,
    q: int = 1,
    num_restarts: int = 10,
    raw_samples: int = 512,
    seed: int = 0,
    maxiter: int | None = None,
) -> tuple[Tensor, Tensor]:
    r"""Maximize an acquisition function with ``optimize_acqf`` (L-BFGS-B, restarts).

    Args:
        acq_function: The acquisition function.
        bounds: ``2 x d`` bounds of the search.
        q: Number of candidates (optimized jointly).
        num_restarts: L-BFGS-B restarts from the best raw samples.
        raw_samples: Quasi-random samples that seed the restarts.
        seed: Seed of the raw samples (bit-reproducible runs).
        maxiter: L-BFGS-B iterations of the restarts at most (None: BoTorch's 200).

    Returns:
        ``q x d`` candidates and the acquisition value.

    Warnings: when L-BFGS-B stops on an ``ABNORMAL`` line search in its restarts,
    ``optimize_acqf`` warns and tries again from new initial conditions (and warns
    again if that fails too). Either way it returns the best point its restarts reached,
    which is what is used here, so those warnings are logged at DEBUG level instead
    (``logging.getLogger("stormbo.acquisition.factory")``); any other warning is
    re-emitted. They are frequent on the flat LogEI of a 1-D storm-ensemble problem.
    """
    with manual_seed(seed), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        candidates, value = optimize_acqf(
            acq_function, bounds=bounds, q=q, num_restarts=num_restarts, raw_samples=raw_samples,
            options={"seed": seed, **({"maxiter": maxiter} if maxiter is not None else {})},
        )
    for w in caught:
        if issubclass(w.category, RuntimeWarning) and str(w.message).startswith("Optimization failed"):
            logger.debug("optimize_acqf: %s", w.message)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return candidates.detach(), value.detach()
