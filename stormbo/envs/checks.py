r"""The checks ``SWMMEnv`` makes at construction, before any simulation: links that take a
setting, readings that exist, held settings SWMM takes as they are, the policy's shape, and
settings SWMM would override (``[CONTROLS]`` rules, pump start-up/shut-off depths)."""

from __future__ import annotations

import difflib
import math
import sys
from typing import Mapping, Sequence

import numpy as np

from stormbo.engine.readings import QUANTITIES
from stormbo.objectives import Reading
from stormbo.validation import integer

SETTABLE = ("orifice", "weir", "pump", "outlet")


def check_policy(policy, control_step, held: bool) -> float:
    """The policy's shape (before any run), and the control step in seconds."""
    name = policy.name
    n = policy.n_params
    integer(n, f"policy {name}: n_params", low=0)
    for o in policy.observe:
        if not isinstance(o, tuple) or len(o) not in (3, 4) or not all(isinstance(v, str) for v in o):
            raise ValueError(f"policy {name}: observe holds (kind, id, quantity) tuples of strings "
                             f"((kind, id, 'pollutant', name) for a concentration), got {o!r}")
    if control_step is None:
        control_step = 900.0 if policy.control_step is None else policy.control_step
    try:
        step = float(control_step)
    except (TypeError, ValueError):
        step = math.nan
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"control_step must be a positive number of seconds, got {control_step!r}")
    return step


def check_fixed(network, link: str, setting: float) -> None:
    """A held setting SWMM takes as it is: an orifice's or weir's opening in [0, 1], a
    pump's or outlet's setting (a speed or rating-curve factor) finite and >= 0."""
    kind = network.links[link]
    if kind in ("orifice", "weir"):
        if not 0.0 <= setting <= 1.0:  # also refuses NaN
            raise ValueError(f"fixed setting of {kind} {link!r} must be an opening in [0, 1], got {setting}")
    elif not (np.isfinite(setting) and setting >= 0.0):
        raise ValueError(f"fixed setting of {kind} {link!r} must be finite and >= 0, got {setting}")


OVERRIDDEN = (None, "hold", "refuse")


def check_overridden(network, links: Sequence[str], overridden: str | None, where: str) -> bool:
    """Whether the held settings must be re-applied every step; an error naming the link
    and what would switch it when ``overridden`` refuses it."""
    if overridden not in OVERRIDDEN:
        raise ValueError(f"overridden must be one of {OVERRIDDEN}, got {overridden!r}")
    reapply = False
    for link in links:
        rules, pump = network.rules.get(link), link in network.pump_switches
        if rules and overridden != "hold":
            raise ValueError(
                f"link {link!r} is set by rule {', '.join(rules)} of [CONTROLS] in {where}: SWMM applies a rule inside "
                f"each routing step, after the decision, so the rule would override it whenever its condition holds. "
                f"Remove the rule from the file, control another link, or pass overridden='hold' to set the decision "
                f"again before every step (it then holds only at the steps where no rule acts on {link!r})")
        if pump and overridden == "refuse":
            on, off = network.pump_switches[link]
            raise ValueError(
                f"pump {link!r} has start-up/shut-off depths {on:g}/{off:g} in [PUMPS] of {where}: SWMM switches it "
                f"itself. Set both depths to 0 in the file, or leave overridden=None to set the decision again before "
                f"every step (pystorms' loop)")
        reapply = reapply or bool(rules) or pump
    return reapply


def did_you_mean(name: str, known, kind: str) -> str:
    """The end of an unknown-id message: the file's closest ids (:func:`difflib.get_close_matches`),
    else how many ``kind`` ids it has."""
    close = difflib.get_close_matches(str(name), [str(k) for k in known], n=3, cutoff=0.5)
    if close:
        return f"; did you mean {' or '.join(repr(c) for c in close)}?"
    return f" (it has {len(known)} {kind}s)"


def check_settable(network, link: str, where: str):
    kind = network.links.get(link)
    if kind is None:
        settable = [k for k, v in network.links.items() if v in SETTABLE]
        raise ValueError(f"unknown link {link!r}: not in {where}{did_you_mean(link, settable, 'settable link')}")
    if kind not in SETTABLE:
        raise ValueError(f"link {link!r} is a {kind}: only orifices, weirs, pumps and outlets take a setting")


def check_reading(network, reading: Reading, where: str):
    if reading.kind == "system" and reading.id == "" and reading.quantity in QUANTITIES["system"]:
        return  # the simulation clock (objectives.CLOCK)
    objects = network.links if reading.kind == "link" else network.nodes
    if reading.kind not in QUANTITIES:
        raise ValueError(f"unknown kind {reading.kind!r} in {reading}: use 'link' or 'node'")
    if reading.id not in objects:
        raise ValueError(f"unknown {reading.kind} {reading.id!r}: not in {where}"
                         f"{did_you_mean(reading.id, objects, reading.kind)}")
    if reading.quantity not in QUANTITIES[reading.kind]:
        raise ValueError(
            f"unknown {reading.kind} quantity {reading.quantity!r}; one of {QUANTITIES[reading.kind]}"
        )
    if reading.quantity == "pollutant" and reading.pollutant not in network.pollutants:
        raise ValueError(f"unknown pollutant {reading.pollutant!r}: {where} has {network.pollutants}")


def by_name(x: Mapping[str, float], names: Sequence[str], name: str) -> list[float]:
    """One decision given as ``{name: value}`` as the list over ``names``, or a ``ValueError``
    naming the names missing or foreign."""
    missing, foreign = [n for n in names if n not in x], [str(k) for k in x if k not in names]
    if missing or foreign:
        raise ValueError(f"{name}: a decision by name takes exactly {list(names)}"
                         + (f"; missing {missing}" if missing else "") + (f"; unknown {foreign}" if foreign else ""))
    return [x[n] for n in names]


def check_decisions(X, dim: int, controls: Sequence[str] | None, name: str, policy: str) -> np.ndarray:
    r"""Decisions as an ``n x d`` float64 array, or a ``ValueError`` naming the problem (rank,
    width, NaN/inf, a value outside [0, 1]) before any simulation.

    Args:
        X: ``n x d`` (or ``d``) array, list or tensor.
        dim: The decision's width ``d``.
        controls: The ``d`` controlled links, or None for a policy's parameters.
        name: The env's name, for messages.
        policy: The policy's name, for messages.
    """
    x = _as_array(X)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2:
        raise ValueError(f"X must be n x d or d, got an array of shape {tuple(x.shape)}")
    if x.shape[1] != dim:
        if controls is None:
            raise ValueError(f"X has {x.shape[1]} columns but the policy {policy} of {name} has {dim} parameters")
        raise ValueError(f"X has {x.shape[1]} columns but {name} has {dim} controls {controls}")
    bad = ~np.isfinite(x)
    if bad.any():
        rows = sorted(set(np.nonzero(bad)[0].tolist()))
        raise ValueError(f"X has NaN or inf values in rows {rows}")
    outside = (x < 0.0) | (x > 1.0)
    if outside.any():
        i, j = (int(v) for v in np.argwhere(outside)[0])
        what = f"control {controls[j]!r}" if controls is not None else f"parameter {j} of the policy {policy}"
        raise ValueError(f"X[{i}, {j}] = {float(x[i, j])!r} is outside the bounds [0, 1] of {what}")
    return x


def _as_array(X) -> np.ndarray:
    torch = sys.modules.get("torch")
    if torch is not None and isinstance(X, torch.Tensor):
        X = X.detach().cpu().to(torch.double).numpy()
    try:
        return np.asarray(X, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"X must be numeric, n x d or d: {exc}") from None
