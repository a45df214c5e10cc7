r"""The pystorms authors' constant-flow controller: each weir holds a tuned head over its crest.

The pystorms authors (kLabUM/pystorms, branch ``dev``, ``baseline_controllers/epsilon/``)
control epsilon's 11 inflatable dams with this rule: every 5 minutes, read the depth
``h_i`` at the junction just upstream of dam ``i`` and move its crest so that the water
stands ``c_i`` feet above it. The flow over a transverse weir is ``Cw L head^1.5``, so a
constant head is a constant outflow while the basin holds water. SWMM raises a weir's
crest by ``(1 - setting) * H`` (``H`` its opening's height), hence the opening::

    u_i = 1                                         if c_i >= h_i - crest_i
    u_i = 1 - (h_i - crest_i - c_i) / H_i           otherwise, clipped to [0, 1],

floored at ``min_setting`` (theirs: 0.09, a dam never closes fully). On epsilon the
crest offsets are 0 and this is their rule to the last digit. Their timing: act before a
step when the clock's minute is a multiple of 5 and over 2 minutes have passed since the
last action; SWMM's steps on epsilon are at most 10 s, so that is the first step at or past
each multiple of 300 s from the start (midnight there), the env's ``control_step=300``.

Parameters: the target heads, one per weir, mapped linearly from [0, 1]::

    c_i = heads[0] + (heads[1] - heads[0]) * params[i]        (default [0.5, 5.0] ft)

The authors searched [0.7, 4.0] ft; their published optima (``v1/optimal_constant_flows.txt``
of 2025-01-29 and of 2025-02-20, see ``epsilon_tuned.json``) lie in [0.61, 4.49] ft, scaled
by 0.99 and 1.01 too, so the default range holds all of them.
"""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from stormbo.engine.inp import read_network, sections, tokens
from stormbo.engine.policy import Policy

__all__ = ["ConstantFlow", "EPSILON_DAMS", "weir_geometry"]

#: epsilon's controlled dams, in pystorms' order.
EPSILON_DAMS = tuple(f"ISD{i:03d}" for i in range(1, 12))


def weir_geometry(inp: str | os.PathLike, weirs: Sequence[str]) -> tuple[list[str], np.ndarray, np.ndarray]:
    r"""Upstream node, crest offset and opening height of each weir, read from the ``.inp``.

    Args:
        inp: Path of the ``.inp`` (or ``"pystorms:NAME"``).
        weirs: Link ids, each a weir whose upstream node is a junction or a storage unit.

    Returns:
        ``(upstream nodes, crest offsets, heights)``: the ``[WEIRS]`` from-node and
        ``CrestHt`` (a depth above the node's invert: ``LINK_OFFSETS DEPTH``, SWMM's
        default) and the ``[XSECTIONS]`` ``Geom1`` of each weir, ``len(weirs)`` each.

    Raises:
        ValueError: A link that is missing or not a weir, an upstream node that is not a
            junction or storage unit, ``LINK_OFFSETS ELEVATION``, or a zero height.
    """
    from stormbo.engine.inp import resolve_inp  # torch-free; resolves "pystorms:NAME"

    path = resolve_inp(str(inp))
    network = read_network(path)
    for w in weirs:
        if w not in network.links:
            raise ValueError(f"{inp}: no link {w!r}")
        if network.links[w] != "weir":
            kind = network.links[w]
            raise ValueError(f"{inp}: link {w!r} is {'an' if kind[0] in 'aeiou' else 'a'} {kind}; this controller "
                             "sets weirs")
        node = network.link_nodes[w][0]
        if network.nodes.get(node) not in ("junction", "storage"):
            raise ValueError(f"{inp}: weir {w!r} starts at {node!r}, not a junction or storage unit")
    with open(path, errors="replace") as f:
        lines = f.read().splitlines()
    found = sections(lines)
    rows = {name: {t[0]: t for t in (tokens(lines[i]) for i in found.get(name, [])) if t}
            for name in ("WEIRS", "XSECTIONS", "OPTIONS")}
    offsets = rows["OPTIONS"].get("LINK_OFFSETS", ["", "DEPTH"])
    if len(offsets) > 1 and offsets[1].upper() != "DEPTH":
        raise ValueError(f"{inp}: LINK_OFFSETS {offsets[1]} is not supported (crest heights as depths only)")
    crest = np.array([float(rows["WEIRS"][w][4]) for w in weirs])
    height = np.array([float(rows["XSECTIONS"][w][2]) for w in weirs])
    for w, h in zip(weirs, height):
        if not h > 0.0:
            raise ValueError(f"{inp}: weir {w!r} has opening height {h:g}")
    return [network.link_nodes[w][0] for w in weirs], crest, height


class ConstantFlow(Policy):
    r"""Each weir holds a tuned head ``c_i`` over its crest (the pystorms authors' rule).

    Acts every ``control_step`` seconds (theirs: 300) on the depths at the weirs'
    upstream nodes; ``n_params = len(controls)``, one head per weir (see the module
    docstring for the rule and the map of ``params`` to heads).

    Args:
        inp: The network's ``.inp`` (or ``"pystorms:NAME"``), read for the geometry.
        controls: The weirs it sets, each downstream of a junction or storage unit.
        heads: ``(low, high)``, the heads (in the model's length units) that params 0 and
            1 mean.
        min_setting: The smallest opening it sets.
        control_step: Seconds between two actions.

    Example:
        >>> policy = ConstantFlow.epsilon()
        >>> env = SWMMEnv("pystorms:epsilon", objective, policy=policy)
    """

    def __init__(self, inp: str | os.PathLike, controls: Sequence[str] | str,
                 heads: tuple[float, float] = (0.5, 5.0), min_setting: float = 0.09,
                 control_step: float = 300.0):
        if isinstance(controls, str):
            controls = [controls]
        self.controls = tuple(str(c) for c in controls)
        if not self.controls:
            raise ValueError(f"{type(self).__name__} needs at least one weir")
        low, high = (float(h) for h in heads)
        if not (np.isfinite(low) and np.isfinite(high) and 0.0 <= low < high):
            raise ValueError(f"heads must be (low, high) with 0 <= low < high, got {heads!r}")
        if not 0.0 <= float(min_setting) <= 1.0:
            raise ValueError(f"min_setting must lie in [0, 1], got {min_setting!r}")
        if not (np.isfinite(control_step) and control_step > 0):
            raise ValueError(f"control_step must be a positive number of seconds, got {control_step!r}")
        self.inp = str(inp)
        self.head_range = (low, high)
        self.min_setting = float(min_setting)
        self.control_step = float(control_step)
        self.upstream, self.crest, self.height = weir_geometry(inp, self.controls)
        self.upstream = tuple(self.upstream)
        self.observe = tuple(("node", n, "depth") for n in self.upstream)
        self.n_params = len(self.controls)

    @property
    def param_names(self) -> tuple[str, ...]:
        """``"ISD001 head"``, ...: one target head per weir."""
        return tuple(f"{c} head" for c in self.controls)

    @classmethod
    def epsilon(cls, **kwargs) -> "ConstantFlow":
        """The controller on pystorms' epsilon: dams ISD001..ISD011 (11 parameters)."""
        return cls("pystorms:epsilon", EPSILON_DAMS, **kwargs)

    def heads(self, params: np.ndarray) -> np.ndarray:
        r"""The target heads of a decision: ``len(controls)`` heads from the first
        ``len(controls)`` params."""
        low, high = self.head_range
        return low + (high - low) * np.asarray(params, dtype=np.float64)[: len(self.controls)]

    def params_of_heads(self, heads: Sequence[float]) -> np.ndarray:
        r"""The params in [0, 1] that mean ``heads`` (the inverse of :meth:`heads`).

        Raises:
            ValueError: A head outside the range.
        """
        low, high = self.head_range
        heads = np.asarray(heads, dtype=np.float64)
        if heads.shape != (len(self.controls),) or np.any(heads < low) or np.any(heads > high):
            raise ValueError(f"{len(self.controls)} heads in [{low:g}, {high:g}] expected, got {heads.tolist()}")
        return (heads - low) / (high - low)

    def openings(self, heads: np.ndarray, depths: np.ndarray) -> np.ndarray:
        r"""The openings in [0, 1] that put each crest ``heads`` below the water (no floor).

        Args:
            heads: ``len(controls)`` target heads.
            depths: ``len(controls)`` depths at the upstream nodes.
        """
        u = 1.0 - (depths - self.crest - heads) / self.height
        u = np.where(heads >= depths - self.crest, 1.0, u)
        return np.minimum(np.maximum(u, 0.0), 1.0)

    def act(self, params: np.ndarray, t: float, state: np.ndarray) -> np.ndarray:
        u = self.openings(self.heads(params), state[: len(self.controls)])
        return np.maximum(u, self.min_setting)

    def __repr__(self) -> str:
        low, high = self.head_range
        return (f"{self.name}(controls={list(self.controls)}, heads=({low:g}, {high:g}), "
                f"min_setting={self.min_setting:g}, control_step={self.control_step:g})")
