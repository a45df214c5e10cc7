r"""Hydrologic summaries of one simulation: peaks, volumes above thresholds, flooded volumes.

:func:`summarize` reduces one :meth:`SWMMEnv.simulate` frame to a few numbers a stormwater
engineer reads, one per quantity the objective charges (``env.summary(x)`` does both)::

    >>> env = Gamma()
    >>> env.summary([0.34, 1.0, 0.21, 0.2])   # a Series, one row per quantity
    >>> summarize(env, env.simulate())        # the same for the uncontrolled network

Volumes integrate the frame's per-step values over SWMM's variable routing steps: the value
after a step times the step's length (the rate SWMM routed over that step), positive part
only. Flows are in the model's flow units, volumes in m3 and loads in kg.
"""

from __future__ import annotations

from typing import Any, Iterator

import numpy as np
import pandas as pd

from stormbo.objectives import (
    Exp,
    FloodedVolume,
    Flooding,
    FlowExceedance,
    LoadingExceedance,
    Objective,
    PerInflow,
    Term,
    VolumeExceedance,
)

__all__ = ["summarize", "TOTAL_ABOVE"]

#: Terms on a link's flow above a threshold, and terms on a node's overflow (per step or
#: time-weighted: the summary is in volumes either way). :class:`LoadingExceedance` covers
#: :class:`~stormbo.objectives.MassExceedance`, its time-weighted subclass.
_FLOWS = (FlowExceedance, VolumeExceedance)
_FLOODS = (Flooding, FloodedVolume)

#: Label of the total of the ``volume above ...`` rows (present when the objective has
#: :class:`FlowExceedance` terms).
TOTAL_ABOVE = "volume above the thresholds (m3)"


def summarize(env: Any, frame: pd.DataFrame) -> pd.Series:
    r"""Peaks, volumes above the thresholds and flooded volumes of one simulation.

    One group of rows per term of the objective (terms inside :class:`Exp` and
    :class:`PerInflow` included), in the objective's order, repeats once:

    - ``performance (lower is better)``: the objective (``frame.attrs["performance"]``);
    - :class:`FlowExceedance`, :class:`VolumeExceedance`: ``peak flow LINK (UNITS)`` and
      ``volume above THRESHOLD UNITS at LINK (m3)``;
    - :class:`LoadingExceedance` (and ``MassExceedance``): ``peak load at NODE (kg/s)`` and
      ``load above THRESHOLD kg/s at NODE (kg)``;
    - :class:`Flooding`, :class:`FloodedVolume`: ``flooding at NODE (m3)``;
    - ``volume above the thresholds (m3)``: the sum of the ``volume above`` rows, when
      there are any.

    Args:
        env: The env the frame comes from (its network gives the units).
        frame: ``env.simulate(x)``: ``n_steps`` rows indexed by time, one column per reading.

    Returns:
        A float Series indexed by the labels above (units in the labels).
    """
    to_m3 = env.network.m3_per_s
    units = env.network.flow_units.lower()
    rows = {"performance (lower is better)": float(frame.attrs["performance"])}
    above: dict[str, float] = {}
    for term in _leaves(env.objective):
        if isinstance(term, _FLOWS):
            flow = frame[f"flow {term.link}"].to_numpy()
            rows.setdefault(f"peak flow {term.link} ({units})", float(flow.max()))
            label = f"volume above {term.threshold:g} {units} at {term.link} (m3)"
            above[label] = rows.setdefault(label, _integral(frame, flow - term.threshold) * to_m3)
        elif isinstance(term, LoadingExceedance):
            load = term.loading({r: frame[r.label].to_numpy() for r in term.readings})
            rows.setdefault(f"peak load at {term.node} (kg/s)", float(load.max()))
            rows.setdefault(f"load above {term.threshold:g} kg/s at {term.node} (kg)",
                            _integral(frame, load - term.threshold))
        elif isinstance(term, _FLOODS):
            rows.setdefault(f"flooding at {term.node} (m3)",
                            _integral(frame, frame[f"flooding {term.node}"].to_numpy()) * to_m3)
    if above:
        rows[TOTAL_ABOVE] = float(sum(above.values()))
    return pd.Series(rows, dtype=np.float64, name=env.name)


def _leaves(objective: Objective) -> Iterator[Term]:
    """The objective's terms, those wrapped in :class:`Exp` / :class:`PerInflow` unwrapped."""
    for term in objective.terms:
        if isinstance(term, Exp):
            yield from _leaves(term.objective)
        elif isinstance(term, PerInflow):
            yield from _leaves(term.term)
        else:
            yield term


def _integral(frame: pd.DataFrame, values: np.ndarray) -> float:
    """Time integral of ``max(values, 0)`` over the frame's steps: the value after each step
    times the step's length in seconds (the first row starts the clock)."""
    seconds = np.diff(frame.index.to_numpy()).astype("timedelta64[ns]").astype(np.float64) / 1e9
    positive = np.maximum(np.asarray(values, dtype=np.float64), 0.0)
    return float(np.sum(positive[1:] * seconds))
