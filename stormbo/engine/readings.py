r"""What the engine reads during a run: the quantities a :class:`~stormbo.objectives.Reading`
may name (:data:`QUANTITIES`) and :func:`getter`, a fast zero-argument reader of one of them.

Imports ``swmm.toolkit`` only, like the rest of the simulation side; the C
functions are called directly (:data:`swmm`: half the call overhead of the wrappers).
"""

from __future__ import annotations

import datetime
from functools import partial
from typing import Callable

from swmm.toolkit import shared_enum, solver

from stormbo.objectives import Reading

__all__ = ["QUANTITIES", "LINK", "NODE", "POLLUT", "swmm", "flooded", "index", "getter"]

#: The engine's C functions themselves (``swmm.toolkit.solver._solver``).
swmm = solver._solver

NODE = shared_enum.ObjectType.NODE.value
LINK = shared_enum.ObjectType.LINK.value
POLLUT = shared_enum.ObjectType.POLLUT.value
_RESULT = {
    ("link", "flow"): shared_enum.LinkResult.FLOW.value,
    ("link", "depth"): shared_enum.LinkResult.DEPTH.value,
    ("link", "setting"): shared_enum.LinkResult.SETTING.value,
    ("node", "depth"): shared_enum.NodeResult.DEPTH.value,
    ("node", "flooding"): shared_enum.NodeResult.FLOOD.value,
    ("node", "inflow"): shared_enum.NodeResult.TOTAL_INFLOW.value,
    ("node", "volume"): shared_enum.NodeResult.VOLUME.value,
}
#: A node's statistics over the run so far (SWMM's ``node_get_stats``), and the depth at which it overflows.
_NODE_STATS = {"peak_depth": "maxDepth", "flood_volume": "volFlooded"}
QUANTITIES = {kind: sorted(q for k, q in _RESULT if k == kind) for kind in ("link", "node")}
QUANTITIES["node"] = sorted(QUANTITIES["node"] + ["pollutant", "flood_depth", *_NODE_STATS])
#: The system: seconds since the start (objectives.CLOCK), SWMM's code of the flow units
#: (objectives.FLOW_UNITS) and the volume flooded at all nodes so far (objectives.SystemFlooding).
QUANTITIES["system"] = ["clock", "flood_volume", "flow_units"]


def flooded() -> dict[str, float]:
    """``{node id: volume}`` of every node that has flooded so far in the running engine, in
    the model's volume unit (SWMM's ``node_get_stats``: its report's Node Flooding Summary)."""
    stats, name = swmm.node_get_stats, swmm.project_get_id
    out = {}
    for i in range(swmm.project_get_count(NODE)):
        volume = float(stats(i).volFlooded)
        if volume > 0.0:
            out[name(NODE, i)] = volume
    return out


def index(kind: int, name: str) -> int:
    """The engine's index of object ``name`` of ``kind`` (:data:`LINK`, :data:`NODE`, :data:`POLLUT`)."""
    return swmm.project_get_index(kind, name)


def getter(reading: Reading) -> Callable[[], float]:
    """A zero-argument function reading ``reading``'s current value from the running engine."""
    if reading.kind == "system" and reading.quantity == "flow_units":
        code = float(swmm.simulation_get_unit(shared_enum.UnitProperty.FLOW_UNIT.value))
        return lambda: code
    if reading.kind == "system" and reading.quantity == "flood_volume":
        return lambda: float(sum(flooded().values()))
    if reading.kind == "system":  # the clock, in whole seconds as SWMM's date-time gives it
        now, to_date = swmm.simulation_get_current_datetime, datetime.datetime
        start = to_date(*swmm.simulation_get_datetime(shared_enum.TimeProperty.START_DATE.value))
        return lambda: (to_date(*now()) - start).total_seconds()
    if reading.quantity == "pollutant":
        node = index(NODE, reading.id)
        k = index(POLLUT, reading.pollutant)
        get = swmm.node_get_pollutant
        quality = shared_enum.NodePollutant.QUALITY.value
        return lambda: get(node, quality)[k]
    if reading.quantity in _NODE_STATS:
        node, field = index(NODE, reading.id), _NODE_STATS[reading.quantity]
        stats = swmm.node_get_stats
        return lambda: float(getattr(stats(node), field))
    if reading.quantity == "flood_depth":
        node, parameter = index(NODE, reading.id), swmm.node_get_parameter
        full, surcharge = shared_enum.NodeProperty.FULL_DEPTH.value, shared_enum.NodeProperty.SURCHARGE_DEPTH.value
        return lambda: parameter(node, full) + parameter(node, surcharge)
    kind = LINK if reading.kind == "link" else NODE
    get = swmm.link_get_result if reading.kind == "link" else swmm.node_get_result
    # a partial of the C function: no Python frame per read (a fifth less than a lambda's call)
    return partial(get, index(kind, reading.id), _RESULT[(reading.kind, reading.quantity)])
