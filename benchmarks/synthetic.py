"""The A/B suite's synthetic problems, in plain numpy (minimize; bounds ``[0, 1]^d``).

They share what makes the stormwater objectives hard: penalty plateaus (a region where the
objective is a large constant, like a flooded basin), step penalties (water left at the
end) and values over many orders of magnitude, in 5 to 8 dimensions. Their minimizers are
not at the centre of the box or at its upper corner (the "all open" decision of a network).
The ``...c`` forms are the same functions as sums of terms, their plateaus terms of their
own, for composite BO.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np


class Synthetic:
    """``f(X)``: ``n x d`` in ``[0, 1]^d`` -> ``n x 1`` (lower is better), numpy only."""

    def __init__(self, name: str, d: int, f: Callable[[np.ndarray], np.ndarray]):
        self.name, self.f = name, f
        self.bounds = np.stack([np.zeros(d), np.ones(d)])

    def __call__(self, X: Any) -> np.ndarray:
        return self.f(_array(X)).reshape(-1, 1)


class SyntheticTerms(Synthetic):
    """A :class:`Synthetic` that is a known sum of named terms (``term_names``,
    ``terms(X) -> n x n_terms``), as an ``SWMMEnv`` is; ``f(X)`` is unchanged (the terms sum
    to it up to float rounding), so runs of variants that ignore the terms are the same."""

    def __init__(self, name: str, d: int, f: Callable[[np.ndarray], np.ndarray],
                 terms: Callable[[np.ndarray], np.ndarray], term_names: tuple[str, ...]):
        super().__init__(name, d, f)
        self._terms, self.term_names = terms, tuple(term_names)

    def terms(self, X: Any) -> np.ndarray:
        return self._terms(_array(X))


def _array(X: Any) -> np.ndarray:
    return np.atleast_2d(np.asarray(X.detach().cpu() if hasattr(X, "detach") else X, dtype=np.float64))


def _basins_flow(X: np.ndarray):
    """Per basin of :func:`basins`: its release and the excess over its capacity (``n x 6``
    each; the excess > 0 where the basin floods)."""
    load = np.array([0.8, 0.6, 0.9, 0.5, 0.7, 0.6])
    cap = np.array([0.9, 0.8, 1.0, 0.8, 1.0, 1.2])
    release, excess = np.zeros_like(X), np.zeros_like(X)
    upstream = np.zeros(len(X))
    for i in range(X.shape[1]):
        inflow = load[i] + upstream
        release[:, i] = np.minimum(3.0 * X[:, i], inflow)
        excess[:, i] = inflow - release[:, i] - cap[i]
        upstream = release[:, i]
    return release, excess


def basins(X: np.ndarray) -> np.ndarray:
    """Six basins in series (d = 6), a caricature of gamma: basin i holds inflow ``load_i``
    plus what basin i-1 releases; opening x_i releases up to ``3 x_i`` units. Release above
    0.5 costs 100 per unit (a hinge, the flow exceedance); storage above capacity floods (1e4
    per unit plus a plateau of 1e6 per flooded basin); an opening under 0.12 leaves water
    (a 1e3 step). 6% of uniform decisions flood nothing; the best of 4e5 uniform draws is
    54.5 (openings 0.16 - 0.25), the centre 521, the upper corner 1031."""
    release, excess = _basins_flow(X)
    total = np.zeros(len(X))
    for i in range(X.shape[1]):
        flood = np.maximum(excess[:, i], 0.0)
        total += 100.0 * np.maximum(release[:, i] - 0.5, 0.0) + 1e4 * flood + 1e6 * (flood > 0)
        total += 1e3 * (X[:, i] < 0.12)
    return total + 1.0


def basins_terms(X: np.ndarray) -> np.ndarray:
    """The terms of :func:`basins`, ``n x 7``: one per basin (its exceedance, flooding,
    flooded plateau and water-left step, as gamma's three terms per basin) and the offset 1."""
    release, excess = _basins_flow(X)
    flood = np.maximum(excess, 0.0)
    terms = np.ones((len(X), X.shape[1] + 1))  # the last column: the offset 1
    terms[:, :-1] = 100.0 * np.maximum(release - 0.5, 0.0) + 1e4 * flood + 1e6 * (flood > 0) + 1e3 * (X < 0.12)
    return terms


def basins_penalty_terms(X: np.ndarray) -> np.ndarray:
    """:func:`basins` as ``n x 13`` terms: per basin its costs (exceedance, flooding per
    unit, the water-left step), then per basin its flooded plateau (1e6: a penalty), then
    the offset 1; the same sum."""
    release, excess = _basins_flow(X)
    flood = np.maximum(excess, 0.0)
    costs = 100.0 * np.maximum(release - 0.5, 0.0) + 1e4 * flood + 1e3 * (X < 0.12)
    return np.hstack([costs, 1e6 * (flood > 0), np.ones((len(X), 1))])


_SHIFT5 = np.array([0.31, 0.62, 0.27, 0.71, 0.44])


def ackley_plateau(X: np.ndarray) -> np.ndarray:
    """Shifted Ackley in d = 5 (minimum 0 at ``_SHIFT5``, on [-5, 5] scaled to the box), plus
    a flooding-like plateau 1e5 + 1e5 * depth where ``x_0 + x_1 < 0.7`` (about a quarter of
    the box; the minimizer lies 0.23 from its edge)."""
    Z = 10.0 * (X - _SHIFT5)
    d = X.shape[1]
    a = -20.0 * np.exp(-0.2 * np.sqrt((Z**2).sum(1) / d)) - np.exp(np.cos(2 * np.pi * Z).sum(1) / d) + 20.0 + math.e
    depth = np.maximum(0.7 - X[:, 0] - X[:, 1], 0.0)
    return np.maximum(a, 0.0) + (depth > 0) * (1e5 + 1e5 * depth)


_SHIFT8 = np.array([0.23, 0.58, 0.81, 0.36, 0.64, 0.19, 0.47, 0.72])


def levy_heavy(X: np.ndarray) -> np.ndarray:
    """Shifted Levy in d = 8 (minimum at ``_SHIFT8``) through ``10 ** (levy / 10)``: values
    from 1 to ~1e7 (a heavy tail), plus a plateau of 1e9 where the sum of the first three
    inputs exceeds 2.1 (the minimizer's sum is 1.62)."""
    W = 1.0 + 10.0 * (X - _SHIFT8) / 4.0
    levy = (np.sin(np.pi * W[:, 0]) ** 2
            + (((W[:, :-1] - 1) ** 2) * (1 + 10 * np.sin(np.pi * W[:, :-1] + 1) ** 2)).sum(1)
            + (W[:, -1] - 1) ** 2 * (1 + np.sin(2 * np.pi * W[:, -1]) ** 2))
    return 10.0 ** (levy / 10.0) + 1e9 * (X[:, :3].sum(1) > 2.1)


def ackley_terms(X: np.ndarray) -> np.ndarray:
    """:func:`ackley_plateau` as ``n x 2`` terms: the Ackley part, then the plateau."""
    depth = np.maximum(0.7 - X[:, 0] - X[:, 1], 0.0)
    return np.stack([ackley_plateau(X) - (depth > 0) * (1e5 + 1e5 * depth), (depth > 0) * (1e5 + 1e5 * depth)], 1)


def levy_terms(X: np.ndarray) -> np.ndarray:
    """:func:`levy_heavy` as ``n x 2`` terms: the Levy part, then the 1e9 plateau."""
    plateau = 1e9 * (X[:, :3].sum(1) > 2.1)
    return np.stack([levy_heavy(X) - plateau, plateau], 1)


SYNTHETIC = {"basins6": (basins, 6), "ackley5": (ackley_plateau, 5), "levy8": (levy_heavy, 8),
             "basins6c": (basins, 6), "ackley5c": (ackley_plateau, 5), "levy8c": (levy_heavy, 8)}
#: synthetic problem -> (its terms, their names): those that are a known sum of terms.
SYNTHETIC_TERMS = {"basins6": (basins_terms, tuple(f"basin {i + 1}" for i in range(6)) + ("offset",))}
#: synthetic problem -> (terms, names): the same functions as sums of terms, their penalty
#: plateaus terms of their own (the suite of the composite variants).
SYNTHETIC_TERMS.update({
    "basins6c": (basins_penalty_terms, tuple(f"basin {i + 1}" for i in range(6))
                 + tuple(f"flooded {i + 1}" for i in range(6)) + ("offset",)),
    "ackley5c": (ackley_terms, ("ackley", "plateau")),
    "levy8c": (levy_terms, ("levy", "plateau")),
})
