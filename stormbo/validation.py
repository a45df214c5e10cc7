r"""Argument checks shared by every layer: a bad argument is a ``ValueError`` naming it and
what it must be, before any simulation.

    >>> integer(30, "budget")                       # a positive integer by default
    30
    >>> integer(0, "seed", low=0)
    0
    >>> integer(7, "n_init (the initial Sobol design)", 2, 5, bounds="[2, budget=5]")
    Traceback (most recent call last):
    ValueError: n_init (the initial Sobol design) must be an integer in [2, budget=5], got 7
    >>> number(0.9, "alpha", 0.0, 1.0, closed=False)    # a real number in (0, 1)
    0.9
    >>> choice("cvar", "risk", ("cvar", "var", "mean", "worst"))
    'cvar'
    >>> seed_list("0-2,5")
    [0, 1, 2, 5]
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["choice", "integer", "is_integer", "number", "seed_list"]


def is_integer(value: Any) -> bool:
    """Whether ``value`` is an integer (Python's or numpy's), ``bool`` excluded."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def integer(value: Any, name: str, low: int | None = 1, high: int | None = None, *, none: bool = False,
            bounds: str | None = None) -> int | None:
    r"""``value`` as an ``int`` in ``[low, high]``, or a ``ValueError`` that names it.

    Args:
        value: The argument.
        name: Its name in the message (e.g. ``"budget"``).
        low: The smallest value allowed (None: no lower bound).
        high: The largest value allowed (None: no upper bound).
        none: Whether None is allowed (then returned as is).
        bounds: How the message writes the range (default: from ``low`` and ``high``:
            "a positive integer", "a non-negative integer", "an integer >= 2", "an integer
            in [2, 30]").

    Returns:
        ``int(value)``, or None when ``none`` and ``value`` is None.
    """
    if none and value is None:
        return None
    if is_integer(value) and (low is None or value >= low) and (high is None or value <= high):
        return int(value)
    if bounds is not None:
        what = f"an integer in {bounds}"
    elif high is not None:
        what = f"an integer in [{low}, {high}]"
    elif low == 1:
        what = "a positive integer"
    elif low == 0:
        what = "a non-negative integer"
    else:
        what = "an integer" if low is None else f"an integer >= {low}"
    raise ValueError(f"{name} must be {what}{' or None' if none else ''}, got {value!r}")


def number(value: Any, name: str, low: float | None = None, high: float | None = None, *, closed: bool = True,
           none: bool = False) -> float | None:
    r"""``value`` as a finite ``float`` in ``[low, high]`` (``(low, high)`` if not ``closed``), or
    a ``ValueError`` that names it.

    Args:
        value: The argument (a Python or numpy real number; ``bool`` is refused).
        name: Its name in the message (e.g. ``"alpha"``).
        low: The smallest value allowed (None: no lower bound).
        high: The largest value allowed (None: no upper bound).
        closed: Whether ``low`` and ``high`` themselves are allowed.
        none: Whether None is allowed (then returned as is).

    Returns:
        ``float(value)``, or None when ``none`` and ``value`` is None.
    """
    if none and value is None:
        return None
    real = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    if real and np.isfinite(value):
        above = low is None or (value >= low if closed else value > low)
        below = high is None or (value <= high if closed else value < high)
        if above and below:
            return float(value)
    if low is not None and high is not None:
        what = f"a number in {'[' if closed else '('}{low:g}, {high:g}{']' if closed else ')'}"
    elif low is not None or high is not None:
        what = f"a number {'>' if low is not None else '<'}{'=' if closed else ''} {low if low is not None else high:g}"
    else:
        what = "a finite number"
    raise ValueError(f"{name} must be {what}{' or None' if none else ''}, got {value!r}")


def choice(value: Any, name: str, options: Any) -> Any:
    r"""``value`` if it is one of ``options`` (any container: a tuple, a dict's keys), or a
    ``ValueError`` that names them.

    Args:
        value: The argument.
        name: Its name in the message (e.g. ``"risk"``).
        options: The values allowed.

    Returns:
        ``value``.
    """
    try:
        allowed = value in options
    except TypeError:  # unhashable
        allowed = False
    if allowed:
        return value
    raise ValueError(f"{name} must be one of {', '.join(str(o) for o in options)}, got {value!r}")


def seed_list(text: str, name: str = "--seeds") -> list[int]:
    r"""The seeds a command line names: comma-separated seeds ``a`` and inclusive ranges ``a-b``
    (``"0-2"``, ``"0,3"``, ``"0-9,20"``), each seed at most once; anything else a ``ValueError``
    naming ``name``.

    Args:
        text: The text, e.g. ``"0-2,5"``.
        name: Its name in the message.

    Returns:
        The seeds, in the order named.
    """
    seeds = []
    for part in str(text).split(","):
        lo, dash, hi = part.strip().partition("-")
        if not (lo.isdigit() and (hi.isdigit() if dash else not hi)) or (dash and int(hi) < int(lo)):
            raise ValueError(f"{name} must be seeds a and ranges a-b (a <= b) separated by commas, got {text!r}")
        seeds.extend(range(int(lo), int(hi or lo) + 1))
    if len(set(seeds)) < len(seeds):
        raise ValueError(f"{name} names a seed twice: {text!r}")
    return seeds
