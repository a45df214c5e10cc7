r"""Time-weighted terms (each routing step weighted by its length: volumes and masses, as
pystorms' alpha, beta and zeta do) and the depth-band and flow-change penalties, which
are per step by default and time-weighted on request."""

from __future__ import annotations

from typing import Mapping

import numpy as np

from stormbo.objectives.base import Reading, Term, _Timed
from stormbo.objectives.per_step import LoadingExceedance
from stormbo.objectives.units import FLOW_UNITS, flow_units_in, length_unit, volume_per_flow_second, volume_unit


class _Volume(_Timed):
    """A time-weighted term on a flow: ``sum_t dt_t * q_t`` turned into the model's volume
    (ft3 or m3: :func:`~stormbo.objectives.units.volume_per_flow_second` of its
    ``FLOW_UNITS``, read as :data:`~stormbo.objectives.units.FLOW_UNITS`; 1 for CFS and CMS)."""

    def _setup(self, reading: Reading, timing: str, *more: Reading):
        self.final_readings = (FLOW_UNITS,) if self.time_weighted else ()
        super()._setup(reading, timing, *more)

    def _volume_per(self, series) -> float:
        return volume_per_flow_second(flow_units_in(series, type(self).__name__)) if self.time_weighted else 1.0

    def unit(self, flow_units: str) -> str:
        return volume_unit(flow_units) if self.time_weighted else "penalty"


def _finite(name: str, value) -> float:
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


class VolumeExceedance(_Volume):
    r"""``weight * c * sum_t dt_t * max(q_t - threshold, 0)``: the volume through ``link``
    above a flow threshold, in the model's volume unit (ft3 for US flow units, m3 for SI:
    ``c`` turns flow unit x s into it, 1 for CFS and CMS). Time-weighted (``dt_t`` in s;
    pystorms' alpha: the weir overflows, threshold 0).

    Args:
        link: Link id.
        threshold: Flow threshold, in the model's flow units.
        weight: Multiplier of the volume.
        timing: Step lengths, ``"swmm"`` or ``"pystorms"`` (:func:`step_lengths`).
    """

    def __init__(self, link: str, threshold: float, weight: float = 1.0, timing: str = "swmm"):
        self.link, self.threshold = str(link), _finite("threshold", threshold)
        self.weight = _finite("weight", weight)
        self._setup(Reading("link", self.link, "flow"), timing)

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        excess = series[self.readings[0]] - self.threshold
        volume = self._weights(series) * excess
        return self.weight * (self._volume_per(series) * float(np.sum(volume[excess > 0.0])))


class FlowVolume(_Volume):
    r"""``weight * c * sum_t dt_t * q_t``: the (signed) volume through ``link``, in the
    model's volume unit (``c`` as in :class:`VolumeExceedance`). Time-weighted. A negative weight rewards it (pystorms' zeta: flow to the plant).

    Args:
        link: Link id.
        weight: Multiplier of the volume.
        timing: Step lengths, ``"swmm"`` or ``"pystorms"`` (:func:`step_lengths`).
    """

    non_negative = ()  # the sign of its weight says reward (< 0) or cost

    def __init__(self, link: str, weight: float = 1.0, timing: str = "swmm"):
        self.link, self.weight = str(link), _finite("weight", weight)
        self._setup(Reading("link", self.link, "flow"), timing)

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        q = series[self.readings[0]]
        return self.weight * (self._volume_per(series) * float(np.sum(self._weights(series) * q)))


class FloodedVolume(_Volume):
    r"""``weight * c * sum_t dt_t * f_t``: the volume flooded at ``node`` (overflow rate
    ``f_t``), in the model's volume unit (``c`` as in :class:`VolumeExceedance`). Time-weighted. pystorms' beta counts
    gallons (``weight=7.48``), zeta doubles the overflows to the creek (``weight=2``).

    Args:
        node: Node id.
        weight: Multiplier of the volume.
        timing: Step lengths, ``"swmm"`` or ``"pystorms"`` (:func:`step_lengths`).
    """

    def __init__(self, node: str, weight: float = 1.0, timing: str = "swmm"):
        self.node, self.weight = str(node), _finite("weight", weight)
        self._setup(Reading("node", self.node, "flooding"), timing)

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        return self.weight * (self._volume_per(series) * float(np.sum(self._weights(series) * series[self.readings[0]])))


class MassExceedance(_Timed, LoadingExceedance):
    r"""``weight * sum_t dt_t * max(load_t - threshold, 0)``: the pollutant mass above a
    loading threshold, with ``load_t`` as in :class:`LoadingExceedance`. Time-weighted:
    in kg with the default ``factor`` (kg/s x s).

    Args:
        node, link, pollutant, threshold, factor, weight: As for :class:`LoadingExceedance`.
        timing: Step lengths, ``"swmm"`` or ``"pystorms"`` (:func:`step_lengths`).
    """

    def __init__(self, node: str, link: str, pollutant: str, threshold: float,
                 factor: float | None = None, weight: float = 1.0, timing: str = "swmm"):
        self.node, self.link, self.pollutant = str(node), str(link), str(pollutant)
        self.threshold = _finite("threshold", threshold)
        self.factor = None if factor is None else _finite("factor", factor)
        self.weight = _finite("weight", weight)
        self._setup(Reading("node", self.node, "pollutant", self.pollutant), timing, Reading("link", self.link, "flow"))
        self.final_readings = () if self.factor is not None else (FLOW_UNITS,)

    def unit(self, flow_units: str) -> str:
        return "kg" if self.factor is None else "load x s"

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        excess = self.loading(series) - self.threshold
        mass = self._weights(series) * excess
        return self.weight * float(np.sum(mass[excess > 0.0]))


class _Depth(_Timed):
    def unit(self, flow_units: str) -> str:
        return f"{length_unit(flow_units)} x s" if self.time_weighted else "penalty"


class DepthBand(_Depth):
    r"""``sum_t w_t * (weight * e_t + penalty * [e_t > 0])``: depth of ``node`` outside
    ``[low, high]``, with ``e_t = max(low - d_t, 0) + max(d_t - high, 0)`` (length units).
    Per step (``w_t = 1``) by default, or time-weighted (``w_t = dt_t`` in s: ft s, and
    ``penalty`` per second outside the band).

    Args:
        node: Node id.
        low, high: The band, in the model's length units (either may be infinite).
        weight: Multiplier of the distance outside the band.
        penalty: Fixed amount per step (per second if time-weighted) outside the band.
        time_weighted: Weight each step by its length.
        timing: Step lengths, ``"swmm"`` or ``"pystorms"`` (:func:`step_lengths`).
    """

    may_be_infinite = ("low", "high", "floor", "ceiling")

    def __init__(self, node: str, low: float = -np.inf, high: float = np.inf, weight: float = 1.0,
                 penalty: float = 0.0, time_weighted: bool = False, timing: str = "swmm"):
        self.node, self.low, self.high = str(node), float(low), float(high)
        if not self.low <= self.high:
            raise ValueError(f"DepthBand needs low <= high, got [{low!r}, {high!r}]")
        self.weight, self.penalty = _finite("weight", weight), _finite("penalty", penalty)
        self.time_weighted = bool(time_weighted)
        self._setup(Reading("node", self.node, "depth"), timing)

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        d = series[self.readings[0]]
        e = np.maximum(self.low - d, 0.0) + np.maximum(d - self.high, 0.0)
        per_step = self.weight * e + self.penalty * (e > 0.0)
        return float(np.sum(self._weights(series) * per_step))


class ExponentialDepthBand(_Depth):
    r"""``sum_t w_t * ((max_penalty + 1) ** u_t - 1)``: an exponential penalty on the depth
    of ``node`` outside ``[low, high]`` (pystorms' delta), with ``u_t`` the fraction of
    the way from the band to the limit, ``(d_t - high) / (ceiling - high)`` above and
    ``(low - d_t) / (low - floor)`` below, capped at 1: ``max_penalty`` beyond
    ``[floor, ceiling]``. Per step (``w_t = 1``) by default, or time-weighted (``w_t = dt_t``).

    Args:
        node: Node id.
        low, high: The desired band, in the model's length units.
        floor, ceiling: The limits (``floor < low``, ``ceiling > high`` where finite).
        max_penalty: The penalty at and beyond the limits, > 0.
        time_weighted: Weight each step by its length.
        timing: Step lengths, ``"swmm"`` or ``"pystorms"`` (:func:`step_lengths`).
    """

    may_be_infinite = ("low", "high", "floor", "ceiling")

    def __init__(self, node: str, low: float = -np.inf, high: float = np.inf, floor: float = -np.inf,
                 ceiling: float = np.inf, max_penalty: float = 1e6, time_weighted: bool = False,
                 timing: str = "swmm"):
        self.node, self.low, self.high = str(node), float(low), float(high)
        self.floor, self.ceiling = float(floor), float(ceiling)
        if not (self.floor < self.low or self.low == self.floor == -np.inf) or not (
            self.ceiling > self.high or self.high == self.ceiling == np.inf) or not self.low <= self.high:
            raise ValueError(f"ExponentialDepthBand needs floor < low <= high < ceiling, got "
                             f"{floor!r}, {low!r}, {high!r}, {ceiling!r}")
        self.max_penalty = _finite("max_penalty", max_penalty)
        if self.max_penalty <= 0.0:
            raise ValueError(f"max_penalty must be > 0, got {max_penalty!r}")
        self.time_weighted = bool(time_weighted)
        self._setup(Reading("node", self.node, "depth"), timing)

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        d = series[self.readings[0]]
        u = np.zeros(d.size)
        above, below = d > self.high, d < self.low
        u[above] = (d[above] - self.high) / (self.ceiling - self.high)
        u[below] = (self.low - d[below]) / (self.low - self.floor)
        outside = u > 0.0
        per_step = np.zeros(d.size)
        per_step[outside] = (self.max_penalty + 1.0) ** np.minimum(u[outside], 1.0) - 1.0
        return float(np.sum(self._weights(series) * per_step))


class FlowChange(_Volume):
    r"""``weight * c * sum_t w_t * |q_t - q_{t-1}|``: how much the flow in ``link`` changes
    from step to step (``q_0 = q_1``): a per-step penalty, or, time-weighted (``w_t = dt_t``;
    pystorms' zeta: the roughness of the control), a volume in the model's unit (``c`` as in
    :class:`VolumeExceedance`; 1 per step).

    Args:
        link: Link id.
        weight: Multiplier.
        time_weighted: Weight each step by its length.
        timing: Step lengths, ``"swmm"`` or ``"pystorms"`` (:func:`step_lengths`).
    """

    def __init__(self, link: str, weight: float = 1.0, time_weighted: bool = False, timing: str = "swmm"):
        self.link, self.weight = str(link), _finite("weight", weight)
        self.time_weighted = bool(time_weighted)
        self._setup(Reading("link", self.link, "flow"), timing)

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        q = series[self.readings[0]]
        change = np.abs(np.diff(q, prepend=q[:1]))
        return self.weight * (self._volume_per(series) * float(np.sum(self._weights(series) * change)))


#: The volume flooded so far at all nodes together, SWMM's own statistics (``node_get_stats``),
#: in the model's volume unit; read once after the run.
SYSTEM_FLOODING = Reading("system", "", "flood_volume")


class SystemFlooding(Term):
    r"""``weight * V``: the volume ``V`` flooded at all nodes of the network together, in
    the model's volume unit (ft3 or m3), as SWMM's statistics count it (the report's
    Node Flooding Summary). One line makes flooding anywhere part of the objective, e.g.
    ``FlowExceedance("W1", 0.0) + SystemFlooding(weight=10.0)``.

    Args:
        weight: Multiplier of the flooded volume.
    """

    time_weighted = True

    def __init__(self, weight: float = 1.0):
        self.weight = _finite("weight", weight)
        self.final_readings = (SYSTEM_FLOODING,)
        Term.__init__(self)

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        return self.weight * float(series[SYSTEM_FLOODING][-1])

    def unit(self, flow_units: str) -> str:
        return volume_unit(flow_units)
