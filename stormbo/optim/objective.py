r"""What an optimizer needs of the objective it minimizes (lower is better): the protocols.

The objective is anything that follows :class:`BlackBox`: a callable ``n x d -> n x 1``
with ``bounds`` (``2 x d``). Every :class:`~stormbo.envs.SWMMEnv` qualifies, and so does a
plain function with ``f.bounds = ...``. An objective that also has the method of
:class:`BatchObjective` (``values(X, callback=...)``, as ``SWMMEnv`` has) gets its
evaluations persisted one by one as they finish; one that is a known sum of terms
(:class:`TermObjective`) has each term of each evaluation recorded.
"""

from __future__ import annotations

from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

__all__ = ["BlackBox", "BatchObjective", "TermObjective"]


@runtime_checkable
class BlackBox(Protocol):
    r"""What an optimizer needs of the objective (lower is better).

    Attributes:
        bounds: ``2 x d`` tensor or array of lower and upper bounds.
    """

    bounds: Any

    def __call__(self, X: Any) -> Any:
        r"""``n x d`` double tensor in, ``n x 1`` performance out."""


@runtime_checkable
class BatchObjective(BlackBox, Protocol):
    r"""A :class:`BlackBox` that reports each row as soon as it is evaluated."""

    def values(self, X: np.ndarray, callback: Callable[[int, float, float], None] | None = None) -> np.ndarray:
        r"""``n`` performances of ``X`` (``n x d``), calling ``callback(i, value, seconds)``
        for each row ``i`` as it finishes (in completion order)."""


@runtime_checkable
class TermObjective(BlackBox, Protocol):
    r"""A :class:`BlackBox` that is a known sum of named terms (e.g. an ``SWMMEnv``).

    Attributes:
        term_names: The ``n_terms`` names of its terms.
    """

    term_names: tuple[str, ...]

    def terms(self, X: Any) -> np.ndarray:
        r"""``n x n_terms`` term values of ``X`` (``n x d``); each row sums to its value."""
