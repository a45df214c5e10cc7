r"""A trust region for the acquisition's optimization (TuRBO-1, Eriksson et al. 2019).

In 11-13 dimensions (epsilon's closed-loop policies) with tens of evaluations, the
posterior variance grows toward the faces of the box, far from the data, and the
acquisition's maximizer sits there: on epsilon's constant-flow policy (seed 0 of
``results/control``) 54% of the acquired parameters lie on a bound, and the run stalled
from its 41st to its 100th evaluation. A trust region restricts the acquisition to a box
around the best evaluated decision that grows after successes and shrinks after
failures, so that BO refines what it found before it explores the corners.

The state is a function of the evaluations in order, nothing else (so that a resumed run
proposes what the uninterrupted run would): from the first evaluation after the initial
design on, each evaluation is a success if it improves the best so far by more than
``1e-3`` of its magnitude, else a failure. ``tau_success = 3`` successes in a row double
the side ``L`` (at most ``L_max = 1.6``), ``tau_failure = max(4, d)`` failures in a row
halve it; below ``L_min = 0.5 ** 7`` it starts again at ``L_init = 0.8`` (TuRBO's
values, its ``q = 1`` counts; a batch's evaluations count one by one). The region is the
cube of side ``L`` in the unit box centred on the best evaluated decision, clipped to the
box (TuRBO also stretches it by the GP's lengthscales; with one GP per term there is no one
set of lengthscales, so the cube is not stretched).

    >>> lower, upper = trust_region(U, y, n_init=5)   # U: n x d in [0, 1], y: n (lower is better)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TrustRegionState", "trust_region_state", "trust_region"]

L_INIT, L_MIN, L_MAX = 0.8, 0.5**7, 1.6
TAU_SUCCESS = 3


@dataclass(frozen=True)
class TrustRegionState:
    """The trust region after a run's evaluations: its side ``length`` (unit box), the
    current streaks and the number of restarts."""

    length: float
    successes: int
    failures: int
    restarts: int


def tau_failure(d: int) -> int:
    """Failures in a row that halve the region: ``max(4, d)`` (TuRBO's ``ceil(max(4 / q, d / q))`` at ``q = 1``)."""
    return max(4, int(d))


def trust_region_state(y: np.ndarray, n_init: int, d: int) -> TrustRegionState:
    r"""Replay the evaluations ``y`` (``n``, lower is better, in evaluation order).

    Args:
        y: The performances in the order they were evaluated.
        n_init: The initial design's size: the evaluations before it set the best only.
        d: The dimension.

    Returns:
        The state after the last evaluation.
    """
    y = np.asarray(y, dtype=np.float64).ravel()
    length, successes, failures, restarts = L_INIT, 0, 0, 0
    best = float(np.min(y[:n_init])) if n_init > 0 and len(y) else np.inf
    for value in y[n_init:]:
        if value < best - 1e-3 * abs(best):
            successes, failures = successes + 1, 0
        else:
            successes, failures = 0, failures + 1
        best = min(best, float(value))
        if successes == TAU_SUCCESS:
            length, successes = min(2.0 * length, L_MAX), 0
        elif failures == tau_failure(d):
            length, failures = length / 2.0, 0
        if length < L_MIN:
            length, restarts = L_INIT, restarts + 1
    return TrustRegionState(length, successes, failures, restarts)


def trust_region(U: np.ndarray, y: np.ndarray, n_init: int) -> tuple[np.ndarray, np.ndarray]:
    r"""The region the acquisition is optimized over, in the unit box.

    Args:
        U: ``n x d`` evaluated decisions scaled to ``[0, 1]^d``, in evaluation order.
        y: ``n`` their performances (lower is better).
        n_init: The initial design's size.

    Returns:
        ``(lower, upper)``, each of length ``d``: the cube of side ``L`` centred on the best
        evaluated decision, clipped to ``[0, 1]``.
    """
    U = np.atleast_2d(np.asarray(U, dtype=np.float64))
    state = trust_region_state(y, n_init, U.shape[1])
    centre = U[int(np.argmin(y))]
    half = state.length / 2.0
    return np.clip(centre - half, 0.0, 1.0), np.clip(centre + half, 0.0, 1.0)
