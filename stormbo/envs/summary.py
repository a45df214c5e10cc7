r"""Hydrologic summaries of one simulation: each term of the objective and what it measures,
flooding anywhere, the outfalls' volumes, SWMM's continuity errors.

:func:`summarize` reduces one :meth:`SWMMEnv.simulate` frame to the numbers a stormwater
engineer reads (``env.summary(x)`` does both)::

    >>> env = Gamma()
    >>> env.summary([0.34, 1.0, 0.21, 0.2])   # a Series, one row per quantity, units in the labels
    >>> summarize(env, env.simulate())        # the same for the uncontrolled network

Every value is in the model's own system (``FLOW_UNITS``: ft, ft3 and its flow unit for
CFS, GPM, MGD; m, m3 and its flow unit for CMS, LPS, MLD), or in the system asked for
(``units="SI"`` or ``"US"``: flows then in cms or cfs). Volumes integrate the frame's
per-step values over SWMM's variable routing steps: the value after a step times the step's
length (the rate SWMM routed over that step), positive part only; flooded volumes of the
whole network are SWMM's own node statistics (its report's Node Flooding Summary).
"""

from __future__ import annotations

from typing import Any, Iterator

import numpy as np
import pandas as pd

from stormbo.objectives import (
    DepthBand,
    Exp,
    ExponentialDepthBand,
    FinalDepth,
    FloodedVolume,
    Flooding,
    FlowChange,
    FlowExceedance,
    FlowVolume,
    LoadingExceedance,
    Objective,
    PerInflow,
    Term,
    VolumeExceedance,
)
from stormbo.objectives.units import length_unit, to_system, volume_per_flow_second, volume_unit

__all__ = ["summarize", "flooding_outside", "above_label", "PERFORMANCE"]

_FLOWS = (FlowExceedance, VolumeExceedance)
_FLOODS = (Flooding, FloodedVolume)
_BANDS = (DepthBand, ExponentialDepthBand)

#: The start of the performance row's label, ``"performance (UNIT; lower is better)"``.
PERFORMANCE = "performance"


def above_label(volume: str) -> str:
    """Label of the total of the ``volume above ...`` rows, e.g. ``"volume above the thresholds (ft3)"``."""
    return f"volume above the thresholds ({volume})"


def flooding_outside(objective: Objective, flooded: dict[str, float]) -> dict[str, float]:
    """``{node: volume}`` of the nodes in ``flooded`` whose flooding ``objective`` does not
    charge (``objective.flooding_nodes``), largest first."""
    charged = objective.flooding_nodes
    if charged is None:
        return {}
    return dict(sorted(((n, v) for n, v in flooded.items() if n not in charged), key=lambda nv: -nv[1]))


def summarize(env: Any, frame: pd.DataFrame, units: str | None = None) -> pd.Series:
    r"""Each term of the objective, what it measures, and the whole network's flooding,
    outfalls and continuity, for one simulation.

    Rows, in order (a repeated quantity appears once; ``V`` the volume unit, ``L`` the
    length unit, ``Q`` the flow unit):

    - ``performance (UNIT; lower is better)``: the objective, UNIT its
      ``objective.unit`` (``"penalty"`` for per-step terms);
    - ``term NAME (UNIT)``, one per term of the objective (``env.term_names``): its value;
    - what each term measures (terms inside :class:`Exp`, :class:`PerInflow` too):
      ``peak flow LINK (Q)`` and ``volume above T Q at LINK (V)`` (flow and volume
      exceedance), ``peak load at NODE (kg/s)`` and ``load above T kg/s at NODE (kg)``,
      ``flooding at NODE (V)``, ``final depth at NODE (L)``, ``peak depth at NODE (L)``
      and ``hours outside [low, high] L at NODE (h)`` (depth bands), ``volume through
      LINK (V)`` (:class:`FlowVolume`), ``flow change at LINK (Q, summed over steps)``,
      ``inflow volume at NODE (V)`` (:class:`PerInflow`);
    - ``volume above the thresholds (V)``: the sum of the ``volume above`` rows, if any;
    - ``flooding, all nodes (V)``, ``flooding outside the objective (V)`` and one
      ``flooding at NODE (V)`` per node that flooded outside the objective;
    - ``outfall volume at NODE (V)`` per outfall;
    - ``continuity error, runoff (%)`` and ``continuity error, flow routing (%)``.

    Args:
        env: The env the frame comes from (its network gives the units, its objective the terms).
        frame: ``env.simulate(x)``: ``n_steps`` rows indexed by time, one column per reading;
            its ``attrs`` give the performance, the terms, the flooded nodes and continuity.
        units: ``"US"`` or ``"SI"``; default: ``env.units``, else the model's own system.

    Returns:
        A float Series indexed by the labels above (units in the labels), ``attrs["units"]``
        the system used.
    """
    flow_units = env.network.flow_units
    units = units or getattr(env, "units", None) or ("US" if length_unit(flow_units) == "ft" else "SI")
    vol, length = volume_unit(units), length_unit(units)
    q_name = flow_units.lower() if to_system("flow", flow_units, units) == 1.0 else {"US": "cfs", "SI": "cms"}[units]
    k_q, k_v, k_l = (to_system(x, flow_units, units) for x in ("flow", "volume", "length"))
    per_second = volume_per_flow_second(flow_units) * k_v  # volume (in ``units``) of one flow unit for one second
    a = frame.attrs
    rows = {f"{PERFORMANCE} ({Objective.unit(env.objective, flow_units)}; lower is better)": float(a["performance"])}
    terms = a.get("terms") or {}
    for term, name in zip(env.objective.terms, env.objective.term_names):
        rows[f"term {name} ({_weighted(term, term.unit(flow_units))})"] = float(terms.get(name, np.nan))
    above: dict[str, float] = {}
    for term in _leaves(env.objective):
        if isinstance(term, _FLOWS):
            flow = frame[f"flow {term.link}"].to_numpy()
            rows.setdefault(f"peak flow {term.link} ({q_name})", float(flow.max()) * k_q)
            label = f"volume above {term.threshold * k_q:g} {q_name} at {term.link} ({vol})"
            above[label] = rows.setdefault(label, _integral(frame, flow - term.threshold) * per_second)
        elif isinstance(term, LoadingExceedance):
            load = term.loading({r: frame[r.label].to_numpy() for r in term.readings}, flow_units)
            rows.setdefault(f"peak load at {term.node} (kg/s)", float(load.max()))
            rows.setdefault(f"load above {term.threshold:g} kg/s at {term.node} (kg)",
                            _integral(frame, load - term.threshold))
        elif isinstance(term, _FLOODS):
            rows.setdefault(f"flooding at {term.node} ({vol})",
                            _integral(frame, frame[f"flooding {term.node}"].to_numpy()) * per_second)
        elif isinstance(term, FinalDepth):
            final = a.get("final", {}).get(f"depth {term.node}", np.nan)
            rows.setdefault(f"final depth at {term.node} ({length})", float(final) * k_l)
        elif isinstance(term, _BANDS):
            depth = frame[f"depth {term.node}"].to_numpy()
            rows.setdefault(f"peak depth at {term.node} ({length})", float(depth.max()) * k_l)
            outside = ((depth < term.low) | (depth > term.high)).astype(np.float64)
            band = f"[{term.low * k_l:g}, {term.high * k_l:g}] {length}"
            rows.setdefault(f"hours outside {band} at {term.node} (h)", _integral(frame, outside) / 3600.0)
        elif isinstance(term, FlowVolume):
            flow = frame[f"flow {term.link}"].to_numpy()
            rows.setdefault(f"volume through {term.link} ({vol})", _integral(frame, flow, signed=True) * per_second)
        elif isinstance(term, FlowChange):
            flow = frame[f"flow {term.link}"].to_numpy()
            rows.setdefault(f"flow change at {term.link} ({q_name}, summed over steps)",
                            float(np.abs(np.diff(flow)).sum()) * k_q)
    for term in _wrappers(env.objective):
        rows.setdefault(f"inflow volume at {term.node} ({vol})",
                        _integral(frame, frame[f"inflow {term.node}"].to_numpy()) * per_second)
    if above:
        rows[above_label(vol)] = float(sum(above.values()))
    flooded = a.get("flooded")
    if flooded is not None:
        outside = flooding_outside(env.objective, flooded)
        rows[f"flooding, all nodes ({vol})"] = float(sum(flooded.values())) * k_v
        rows[f"flooding outside the objective ({vol})"] = float(sum(outside.values())) * k_v
        for node, volume in outside.items():
            rows.setdefault(f"flooding at {node} ({vol})", volume * k_v)
    for node, kind in env.network.nodes.items():
        if kind == "outfall" and f"inflow {node}" in frame:
            rows[f"outfall volume at {node} ({vol})"] = _integral(frame, frame[f"inflow {node}"].to_numpy()) * per_second
    for key, value in a.get("continuity", {}).items():
        if key != "quality":
            rows[f"continuity error, {key} (%)"] = float(value)
    series = pd.Series(rows, dtype=np.float64, name=env.name)
    series.attrs["units"] = units
    return series


def _weighted(term: Term, unit: str) -> str:
    """A term's unit with its weight, e.g. ``"ft x 1000"`` (a penalty stays a penalty)."""
    weight = getattr(term, "weight", 1.0)
    if unit == "penalty" or getattr(term, "penalty", 0.0) != 0.0:
        return "penalty"
    return unit if weight == 1.0 else f"{unit} x {weight:g}"


def _leaves(objective: Objective) -> Iterator[Term]:
    """The objective's terms, those wrapped in :class:`Exp` / :class:`PerInflow` unwrapped."""
    for term in objective.terms:
        if isinstance(term, Exp):
            yield from _leaves(term.objective)
        elif isinstance(term, PerInflow):
            yield from _leaves(term.term)
        else:
            yield term


def _wrappers(objective: Objective) -> Iterator[PerInflow]:
    """The :class:`PerInflow` terms of the objective, inside :class:`Exp` too."""
    for term in objective.terms:
        if isinstance(term, Exp):
            yield from _wrappers(term.objective)
        elif isinstance(term, PerInflow):
            yield term
            yield from _wrappers(term.term)


def _integral(frame: pd.DataFrame, values: np.ndarray, signed: bool = False) -> float:
    """Time integral of ``max(values, 0)`` (of ``values`` if ``signed``) over the frame's steps:
    the value after each step times the step's length in seconds: from the frame's ``clock``
    column (SWMM's clock, as the terms), else from its index and ``attrs["start"]`` (without
    it, the first row starts the clock)."""
    if "clock" in frame:  # SWMM's clock: the step lengths the time-weighted terms use (step_lengths)
        seconds = np.diff(frame["clock"].to_numpy(dtype=np.float64), prepend=0.0)
    else:
        times = frame.index.to_numpy()
        start = frame.attrs.get("start")
        if start is not None:
            times = np.concatenate([[np.datetime64(start, "ns")], times.astype("datetime64[ns]")])
        seconds = np.diff(times).astype("timedelta64[ns]").astype(np.float64) / 1e9
    values = np.asarray(values, dtype=np.float64)
    values = values if signed else np.maximum(values, 0.0)
    return float(np.sum(values[len(values) - len(seconds):] * seconds))
