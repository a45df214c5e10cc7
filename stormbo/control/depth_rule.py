r"""``DepthRule``: each link opens to one setting below a depth threshold at its sensor, another above."""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

from stormbo.engine.policy import Policy

if TYPE_CHECKING:  # pragma: no cover
    from stormbo.engine.closed_loop import RunInfo

__all__ = ["DepthRule"]


class DepthRule(Policy):
    r"""A two-level rule per link, on the depth at its sensor node (usually the basin
    upstream of it)::

        setting_i = a_i   if depth(sensor_i) <  h_i * full_depth(sensor_i)
                    b_i   otherwise

    with ``full_depth`` SWMM's full depth of the node (a storage's maximum depth, a
    junction's, as the engine holds it: ``RunInfo.full_depth``, the file's number up to the
    last bit, e.g. theta's 2 ft is 1.9999999999999998), so ``h = 0.5`` is a half-full basin. Parameters, three per link in ``controls``' order:
    ``params[3 i: 3 i + 3] = (a_i, b_i, h_i)``, each in [0, 1]. Evaluated at every
    control step on the depths read after the last routing step (at ``t = 0`` on the
    initial depths).

    Args:
        controls: Ids of the controlled links.
        sensors: One node id per link (a string or a sequence the length of ``controls``;
            one string for a single link), e.g. the node upstream of each link.

    Example:
        >>> rule = DepthRule(["1", "2"], sensors=["P1", "P2"])   # theta's two basins
        >>> env = SWMMEnv("pystorms:theta", objective, policy=rule, control_step=900.0)
        >>> env.dim   # 6
    """

    def __init__(self, controls: Sequence[str] | str, sensors: Sequence[str] | str):
        if isinstance(controls, str):
            controls = [controls]
        if isinstance(sensors, str):
            sensors = [sensors]
        self.controls = tuple(str(c) for c in controls)
        self.sensors = tuple(str(s) for s in sensors)
        if len(self.sensors) != len(self.controls):
            raise ValueError(f"DepthRule: {len(self.sensors)} sensors {list(self.sensors)} for "
                             f"{len(self.controls)} controls {list(self.controls)}: give one sensor node per link")
        self.observe = tuple(("node", s, "depth") for s in self.sensors)
        self.n_params = 3 * len(self.controls)
        self.full_depths: np.ndarray | None = None  # set per run by setup

    @property
    def param_names(self) -> tuple[str, ...]:
        """``"O1 below"``, ``"O1 above"``, ``"O1 depth"`` per link (``a_i, b_i, h_i``)."""
        return tuple(f"{c} {p}" for c in self.controls for p in ("below", "above", "depth"))

    def setup(self, run: RunInfo) -> None:
        self.full_depths = np.array([run.full_depth(s) for s in self.sensors])

    def act(self, params: np.ndarray, t: float, state: np.ndarray) -> np.ndarray:
        a, b, h = params[0::3], params[1::3], params[2::3]
        return np.where(state < h * self.full_depths, a, b)

    def __repr__(self) -> str:
        return f"DepthRule({list(self.controls)}, sensors={list(self.sensors)})"
