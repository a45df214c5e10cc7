r"""The parts every term is made of: :class:`Reading`, :class:`Objective`, :class:`Term`,
the simulation clock :data:`CLOCK` and :func:`step_lengths` for time-weighted terms."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import numpy as np

# Unit factor pystorms uses for loading: concentration (mg/L) x flow (cfs) -> kg/s.
MG_PER_L_CFS_TO_KG_PER_S = 28.3168 / 10**6


@dataclass(frozen=True)
class Reading:
    r"""One SWMM quantity read after every routing step.

    Args:
        kind: ``"link"``, ``"node"``, or ``"system"`` (only :data:`CLOCK`).
        id: The object's id in the ``.inp`` (``""`` for the system).
        quantity: ``"flow"``, ``"depth"`` (links or nodes), ``"flooding"`` (node overflow
            rate), ``"inflow"`` (node total inflow) or ``"pollutant"`` (node
            concentration, with ``pollutant`` naming it); ``"clock"`` for the system.
            SWMM's statistics of a node over the run, meant as final readings:
            ``"peak_depth"`` (its largest depth so far), ``"flood_volume"`` (the volume
            it has flooded so far) and ``"flood_depth"`` (its full depth plus surcharge
            depth, the depth at which it overflows; a constant).
        pollutant: The pollutant's id, for ``quantity="pollutant"``.
    """

    kind: str
    id: str
    quantity: str
    pollutant: str | None = None

    @property
    def label(self) -> str:
        """Column name in :meth:`SWMMEnv.simulate`'s DataFrame, e.g. ``"flow O1"``."""
        what = self.pollutant if self.quantity == "pollutant" else self.quantity
        return f"{what} {self.id}" if self.id else what


class Objective:
    r"""A sum of terms; lower is better. Build it with ``+`` from terms."""

    def __init__(self, terms: Iterable[Term]):
        self.terms: tuple[Term, ...] = tuple(terms)

    def __add__(self, other: Term | Objective) -> Objective:
        other_terms = other.terms if isinstance(other, Objective) else (other,)
        return Objective(self.terms + tuple(other_terms))

    def __radd__(self, other: Any) -> Objective:  # sum([...]) starts from 0
        if other == 0:
            return self
        return NotImplemented

    @property
    def readings(self) -> tuple[Reading, ...]:
        """Per-step readings the terms need, without repeats, in order of first use."""
        return tuple(dict.fromkeys(r for t in self.terms for r in t.readings))

    @property
    def final_readings(self) -> tuple[Reading, ...]:
        """Readings needed only after the last step."""
        return tuple(dict.fromkeys(r for t in self.terms for r in t.final_readings))

    @property
    def flooding_nodes(self) -> frozenset[str] | None:
        """The nodes whose flooding the objective charges (those its terms read flooding at);
        None when it charges every node (a :class:`~stormbo.objectives.SystemFlooding` term)."""
        reads = self.readings + self.final_readings
        if any(r.kind == "system" and r.quantity == "flood_volume" for r in reads):
            return None
        return frozenset(r.id for r in reads if r.kind == "node" and r.quantity in ("flooding", "flood_volume"))

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        """The objective from the per-step series (``n_steps`` each); final readings
        are the series' last values. The sum of :meth:`term_values` (:meth:`total`)."""
        return self.total(self.term_values(series))

    def term_values(self, series: Mapping[Reading, np.ndarray]) -> np.ndarray:
        r"""Each term's value from the same series as :meth:`value`: an ``n_terms`` float64
        array in the order of ``terms`` (named by :attr:`term_names`), whose
        :meth:`total` is :meth:`value` exactly."""
        return np.array([float(t.value(series)) for t in self.terms], dtype=np.float64)

    @staticmethod
    def total(term_values: np.ndarray) -> float:
        """The objective from its ``n_terms`` term values: their sum, left to right."""
        return float(sum(np.asarray(term_values, dtype=np.float64).tolist()))

    def unit(self, flow_units: str) -> str:
        r"""The unit of the objective's value in a model with these ``FLOW_UNITS``: its terms'
        common unit (``"ft3"``), ``"weighted ft3"`` when a weight other than 1 multiplies it,
        else ``"penalty"`` (terms of different units, or per-step ones)."""
        units = {t.unit(flow_units) for t in self.terms}
        if len(units) != 1:
            return "penalty"
        (unit,) = units
        weighted = any(getattr(t, "weight", 1.0) != 1.0 or getattr(t, "penalty", 0.0) != 0.0 for t in self.terms)
        return f"weighted {unit}" if weighted and unit != "penalty" else unit

    @property
    def term_names(self) -> tuple[str, ...]:
        r"""One short, unique name per term, in the order of ``terms``: the term's class and
        the ids it reads, e.g. ``("FlowExceedance O1", "Flooding 1", "FinalDepth 1")``
        (a repeated name gets `` #2``, `` #3``...)."""
        names, seen = [], {}
        for t in self.terms:
            ids = [str(getattr(t, a)) for a in ("link", "node", "pollutant") if getattr(t, a, None) is not None]
            name = " ".join([type(t).__name__, *ids])
            seen[name] = seen.get(name, 0) + 1
            names.append(name if seen[name] == 1 else f"{name} #{seen[name]}")
        return tuple(names)

    def __repr__(self) -> str:
        return " + ".join(repr(t) for t in self.terms)


class Term(Objective):
    r"""Base of all terms: a one-term objective that knows its readings."""

    readings: tuple[Reading, ...] = ()
    final_readings: tuple[Reading, ...] = ()
    #: Whether the reduction multiplies each routing step by its length.
    time_weighted: bool = False

    #: Number attributes that may be infinite (e.g. an open-ended band); NaN is refused everywhere.
    may_be_infinite: tuple[str, ...] = ()
    #: Number attributes that must be >= 0: the objective is minimised, so a negative weight or
    #: penalty would reward what the term measures (overflow, flooding), and a flow, depth or
    #: loading threshold below 0 is one no network stays under.
    non_negative: tuple[str, ...] = ("weight", "penalty", "threshold", "above", "factor")

    def __init__(self):
        for key, value in vars(self).items():  # thresholds, weights, penalties: NaN would poison every value
            if isinstance(value, float) and not (math.isfinite(value)
                                                 or key in self.may_be_infinite and not math.isnan(value)):
                raise ValueError(f"{type(self).__name__}: {key} must be finite, got {value!r}")
            if key in self.non_negative and isinstance(value, float) and value < 0.0:
                why = ("the objective is minimised, so a negative one would reward what the term measures"
                       if key in ("weight", "penalty") else "no value of the series stays under a negative one")
                raise ValueError(f"{type(self).__name__}: {key} must be >= 0, got {value!r}: {why}")
        super().__init__((self,))

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:  # pragma: no cover
        raise NotImplementedError

    def unit(self, flow_units: str) -> str:
        """The unit of the term's value in a model with these ``FLOW_UNITS``, before its weight:
        ``"penalty"`` for a sum over routing steps (a number of steps times the quantity,
        which depends on SWMM's variable step), else a physical unit (``"ft3"``, ``"kg"``...)."""
        return "penalty"

    def __repr__(self) -> str:
        hidden = ("terms", "readings", "final_readings")
        args = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if k not in hidden)
        return f"{type(self).__name__}({args})"



#: The simulation clock: seconds since the start after every routing step, as SWMM's
#: current date-time gives it (whole seconds; pystorms' step lengths are made of it).
CLOCK = Reading("system", "", "clock")
TIMINGS = ("swmm", "pystorms")


def step_lengths(clock: np.ndarray, timing: str = "swmm") -> np.ndarray:
    r"""Routing-step lengths in seconds from the clock after every step, ``n_steps``.

    ``"swmm"``: ``dt_t = clock_t - clock_{t-1}`` (``clock_0 = 0``, the start), so they sum
    to the simulated duration. ``"pystorms"``: the same, except that the second step is
    measured from the start (``dt_2 = clock_2``): pystorms' alpha, beta and zeta take the
    previous time from their time log only once it holds two entries.
    """
    dt = np.diff(clock, prepend=0.0)
    if timing == "pystorms" and dt.size > 1:
        dt[1] = clock[1]
    return dt


class _Timed(Term):
    """A term that may weight each step by its length (then it reads :data:`CLOCK`)."""

    time_weighted = True

    def _setup(self, reading: Reading, timing: str, *more: Reading):
        if timing not in TIMINGS:
            raise ValueError(f"timing must be one of {TIMINGS}, got {timing!r}")
        self.timing = timing
        self.readings = (reading, *more) + ((CLOCK,) if self.time_weighted else ())
        Term.__init__(self)

    def _weights(self, series) -> np.ndarray | float:
        """``dt_t`` (seconds) when time-weighted, else 1."""
        return step_lengths(series[CLOCK], self.timing) if self.time_weighted else 1.0
