r"""The unit systems of a SWMM model, from its ``FLOW_UNITS``, and the factors between them.

A model is in US customary units (``CFS``, ``GPM``, ``MGD``: lengths in ft, volumes in ft3)
or SI (``CMS``, ``LPS``, ``MLD``: m, m3). Flows are in the flow unit itself. The factors are
SWMM's own (``ucf.c``: ``Qcf`` for flows, ``Ucf[VOLUME]``, ``Ucf[LENGTH]``), so a volume
stormbo integrates from the flows is the volume SWMM's report states.

    >>> volume_unit("MGD"), volume_per_flow_second("MGD")   # 1 MGD for 1 s, in ft3
    ('ft3', 1.5472211907414284)

The run reads its model's flow units as :data:`FLOW_UNITS` (SWMM's code, 0 to 5, in the
order of :data:`CODES`), so that a term can turn flow x seconds into a volume without
knowing the network beforehand.
"""

from __future__ import annotations

from typing import Any

from stormbo.objectives.base import Reading

__all__ = ["CODES", "FLOW_UNITS", "SYSTEMS", "check_units", "flow_units_in", "flow_units_of", "length_unit", "litres_per_second",
           "system_of", "to_system", "volume_per_flow_second", "volume_unit"]

#: SWMM's flow units, in the order of its codes (``swmm.toolkit.shared_enum.FlowUnits``).
CODES = ("CFS", "GPM", "MGD", "CMS", "LPS", "MLD")
#: The two systems: ``"US"`` (ft, ft3) and ``"SI"`` (m, m3).
SYSTEMS = ("US", "SI")
#: SWMM's code of the model's flow units (:data:`CODES`), read once after the run.
FLOW_UNITS = Reading("system", "", "flow_units")

_PER_CFS = {"CFS": 1.0, "GPM": 448.831, "MGD": 0.64632, "CMS": 0.02832, "LPS": 28.317, "MLD": 2.4466}  # Qcf
_VOLUME = {"US": 1.0, "SI": 0.02832}  # m3 or ft3 per ft3 (Ucf[VOLUME])
_LENGTH = {"US": 1.0, "SI": 0.3048}  # m or ft per ft (Ucf[LENGTH])


def flow_units_of(code: float | str) -> str:
    """The flow units' name from SWMM's code (:data:`FLOW_UNITS`' value), or from the name itself."""
    return check_units(code) if isinstance(code, str) else CODES[int(code)]


def flow_units_in(series: Any, who: str) -> str:
    """The flow units a series of readings holds under :data:`FLOW_UNITS` (as a run gives them);
    a ValueError saying how to add them to a series of your own."""
    if FLOW_UNITS not in series:
        raise ValueError(f"{who} needs the model's flow units: add FLOW_UNITS to the series, e.g. "
                         "{**series, FLOW_UNITS: [env.network.flow_units]}")
    return flow_units_of(series[FLOW_UNITS][-1])


def system_of(flow_units: str) -> str:
    """``"US"`` for CFS, GPM, MGD; ``"SI"`` for CMS, LPS, MLD."""
    return "US" if check_units(flow_units) in CODES[:3] else "SI"


def check_units(flow_units: str) -> str:
    """``flow_units`` in capitals, or a ``ValueError`` naming SWMM's six."""
    name = str(flow_units).upper()
    if name not in CODES:
        raise ValueError(f"unknown FLOW_UNITS {flow_units!r}: SWMM's are {', '.join(CODES)}")
    return name


def volume_unit(flow_units_or_system: str) -> str:
    """``"ft3"`` or ``"m3"``, from flow units or a system."""
    return "ft3" if _system(flow_units_or_system) == "US" else "m3"


def length_unit(flow_units_or_system: str) -> str:
    """``"ft"`` or ``"m"``, from flow units or a system."""
    return "ft" if _system(flow_units_or_system) == "US" else "m"


def volume_per_flow_second(flow_units: str) -> float:
    """The model's volume (ft3 or m3) that one flow unit carries in one second."""
    name = check_units(flow_units)
    return _VOLUME[system_of(name)] / _PER_CFS[name]


def litres_per_second(flow_units: str) -> float:
    """Litres per second in one flow unit (for loads: mg/L x L/s = mg/s). CFS is
    pystorms' 28.3168, the others SWMM's factors."""
    name = check_units(flow_units)
    return 28.3168 if name == "CFS" else _PER_CFS["LPS"] / _PER_CFS[name]


def to_system(quantity: str, flow_units: str, system: str) -> float:
    r"""The factor that turns a model's ``quantity`` (``"flow"``, ``"volume"`` or ``"length"``,
    in the model's units) into ``system``'s (``"US"``: cfs, ft3, ft; ``"SI"``: cms, m3, m);
    1 for the model's own system (flows stay in its flow unit then)."""
    name, target = check_units(flow_units), _system(system)
    own = system_of(name)
    if target == own:
        return 1.0
    if quantity == "flow":
        return (1.0 if target == "US" else _PER_CFS["CMS"]) / _PER_CFS[name]
    table = {"volume": _VOLUME, "length": _LENGTH}[quantity]
    return table[target] / table[own]


def _system(flow_units_or_system: str) -> str:
    word = str(flow_units_or_system).upper()
    if word in SYSTEMS:
        return word
    return system_of(word)
