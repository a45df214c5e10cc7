r"""Objectives: sums of per-routing-step terms, composed with ``+``.

A term reads a few SWMM quantities after every ``swmm_step`` (the last one included, as
pystorms and the paper's code do) and reduces them to one number; an objective is the sum
of its terms. Lower is better. Every scenario in :mod:`stormbo.envs` is built from these
public terms, so a user can rebuild (or change) any of them::

    >>> from stormbo.objectives import FlowExceedance, Flooding, FinalDepth
    >>> objective = FlowExceedance("O1", threshold=4.0) + Flooding("1", weight=1e4)
    >>> objective += FinalDepth("1", above=0.1, weight=1e3)

Quantities are in the model's own units (``FLOW_UNITS`` of the ``.inp``: cfs for the
pystorms networks, depths in ft); a time-weighted term on a flow is a volume in the
model's system (ft3 for CFS, GPM, MGD; m3 for CMS, LPS, MLD: :mod:`~stormbo.objectives.units`),
and ``term.unit(flow_units)`` says what each term's value is in. Every term says how it reduces its steps
(``term.time_weighted``): the per-step terms (:class:`FlowExceedance`, :class:`Flooding`,
:class:`LoadingExceedance`, and :class:`DepthBand`, :class:`ExponentialDepthBand`,
:class:`FlowChange` by default) sum a penalty per routing step, not weighted by time, as
pystorms' gamma, delta, epsilon and theta do, so the number of steps (SWMM's variable
step, which depends on the control) is part of their definition; the time-weighted terms
(:class:`VolumeExceedance`, :class:`FlowVolume`, :class:`FloodedVolume`,
:class:`MassExceedance`, and the others with ``time_weighted=True``) multiply each step
by its length ``dt_t`` in seconds (from :data:`CLOCK`, :func:`step_lengths`), so rates
become volumes or masses, as pystorms' alpha, beta and zeta do.

Terms only describe what to read and how to reduce it: the simulation side
(:mod:`stormbo.engine.run`) does the reading, so this package imports numpy only.
The parts: :mod:`~stormbo.objectives.base` (readings, the sum, the clock),
:mod:`~stormbo.objectives.per_step`, :mod:`~stormbo.objectives.time_weighted`,
:mod:`~stormbo.objectives.units`.
"""

from stormbo.objectives.base import (
    CLOCK,
    MG_PER_L_CFS_TO_KG_PER_S,
    TIMINGS,
    Objective,
    Reading,
    Term,
    step_lengths,
)
from stormbo.objectives.per_step import Exp, FinalDepth, Flooding, FlowExceedance, LoadingExceedance, PerInflow
from stormbo.objectives.time_weighted import (
    DepthBand,
    ExponentialDepthBand,
    FloodedVolume,
    FlowChange,
    FlowVolume,
    MassExceedance,
    SystemFlooding,
    VolumeExceedance,
)
from stormbo.objectives.units import FLOW_UNITS

__all__ = [
    "CLOCK", "MG_PER_L_CFS_TO_KG_PER_S", "TIMINGS", "Objective", "Reading", "Term", "step_lengths",
    "Exp", "FinalDepth", "Flooding", "FlowExceedance", "LoadingExceedance", "PerInflow",
    "DepthBand", "ExponentialDepthBand", "FloodedVolume", "FlowChange", "FlowVolume", "MassExceedance",
    "SystemFlooding", "VolumeExceedance", "FLOW_UNITS",
]
