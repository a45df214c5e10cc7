r"""Per-step terms: a penalty summed over the routing steps, not weighted by time (as
pystorms' gamma, epsilon and theta do), and the wrappers :class:`PerInflow`, :class:`Exp`."""

from __future__ import annotations

from typing import Mapping

import numpy as np

from stormbo.objectives.base import MG_PER_L_CFS_TO_KG_PER_S, Objective, Reading, Term
from stormbo.objectives.units import FLOW_UNITS, flow_units_in, length_unit, litres_per_second


class FlowExceedance(Term):
    r"""``weight * sum_t max(q_t - threshold, 0)``: flow in ``link`` above a threshold.

    Args:
        link: Link id.
        threshold: Flow threshold, in the model's flow units.
        weight: Multiplier of the summed exceedance.
    """

    def __init__(self, link: str, threshold: float, weight: float = 1.0):
        self.link, self.threshold, self.weight = str(link), float(threshold), float(weight)
        self.readings = (Reading("link", self.link, "flow"),)
        super().__init__()

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        excess = series[self.readings[0]] - self.threshold
        return self.weight * float(np.sum(excess[excess > 0.0]))


class Flooding(Term):
    r"""``sum_t (weight * f_t + penalty * [f_t > 0])``: flooding (overflow rate) at ``node``.

    ``weight`` charges the flooding rate itself (the paper's gamma), ``penalty`` a fixed
    amount for every step in which the node floods (pystorms' gamma, epsilon, theta).

    Args:
        node: Node id.
        weight: Multiplier of the summed flooding rate.
        penalty: Fixed penalty per step in which the node floods.
    """

    def __init__(self, node: str, weight: float = 1.0, penalty: float = 0.0):
        self.node, self.weight, self.penalty = str(node), float(weight), float(penalty)
        self.readings = (Reading("node", self.node, "flooding"),)
        super().__init__()

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        f = series[self.readings[0]]
        flooded = f[f > 0.0]
        return self.weight * float(np.sum(flooded)) + self.penalty * flooded.size


class FinalDepth(Term):
    r"""``weight * d + penalty`` if the depth ``d`` of ``node`` after the last step
    exceeds ``above``, else 0: water left in a basin when the storm is over.

    Args:
        node: Node id.
        above: Depth allowed at the end, in the model's length units.
        weight: Multiplier of the final depth (the paper's gamma: 1e3).
        penalty: Fixed amount when the depth is exceeded (pystorms' gamma: 7e5).
    """

    def unit(self, flow_units: str) -> str:
        return length_unit(flow_units) if self.penalty == 0.0 else "penalty"

    def __init__(self, node: str, above: float, weight: float = 1.0, penalty: float = 0.0):
        self.node, self.above = str(node), float(above)
        self.weight, self.penalty = float(weight), float(penalty)
        self.final_readings = (Reading("node", self.node, "depth"),)
        super().__init__()

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        d = float(series[self.final_readings[0]][-1])
        return self.weight * d + self.penalty if d > self.above else 0.0


class LoadingExceedance(Term):
    r"""``weight * sum_t max(c_t * q_t * factor - threshold, 0)``: pollutant load above a
    threshold, with ``c_t`` the concentration at ``node`` and ``q_t`` the flow in ``link``.

    pystorms' epsilon reads the TSS concentration of *node* 001 (its link reader calls the
    node function) times the flow in link 001; this term does exactly that.

    Args:
        node: Node whose concentration is read.
        link: Link whose flow is read.
        pollutant: Pollutant id, e.g. ``"TSS"``.
        threshold: Load threshold in kg/s (with the default ``factor``).
        factor: Unit factor from concentration x flow to the load; the default (None) turns
            mg/L x the model's flow unit into kg/s (``units.litres_per_second`` / 1e6: for
            CFS pystorms' 28.3168e-6).
        weight: Multiplier of the summed exceedance.
    """

    def __init__(
        self,
        node: str,
        link: str,
        pollutant: str,
        threshold: float,
        factor: float | None = None,
        weight: float = 1.0,
    ):
        self.node, self.link, self.pollutant = str(node), str(link), str(pollutant)
        self.threshold, self.weight = float(threshold), float(weight)
        self.factor = None if factor is None else float(factor)
        self.readings = (
            Reading("node", self.node, "pollutant", self.pollutant),
            Reading("link", self.link, "flow"),
        )
        self.final_readings = () if self.factor is not None else (FLOW_UNITS,)
        super().__init__()

    def loading(self, series: Mapping[Reading, np.ndarray], flow_units: str | None = None) -> np.ndarray:
        """Per-step load (kg/s with the default factor), ``n_steps``. With the default
        ``factor`` it needs the model's flow units: :data:`~stormbo.objectives.units.FLOW_UNITS`
        in ``series`` (as a run gives it), or ``flow_units`` (e.g. ``env.network.flow_units``,
        for a :meth:`SWMMEnv.simulate` frame: ``term.loading({r: frame[r.label] for r in
        term.readings}, env.network.flow_units)``)."""
        c, q = (np.asarray(series[r], dtype=np.float64) for r in self.readings[:2])
        factor = self.factor
        if factor is None:
            units = flow_units if flow_units is not None else flow_units_in(series, f"{type(self).__name__} (its factor)")
            litres = litres_per_second(units)
            if litres == 28.3168:  # CFS: pystorms' exact order of operations
                return c * q * 28.3168 / 10**6
            factor = litres / 1e6
        if factor == MG_PER_L_CFS_TO_KG_PER_S:
            return c * q * 28.3168 / 10**6
        return c * q * factor

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        excess = self.loading(series) - self.threshold
        return self.weight * float(np.sum(excess[excess > 0.0]))


class PerInflow(Term):
    r"""``term / sum_t i_t``: a term relative to the summed inflow ``i_t`` of ``node``.

    With ``Flooding(node)`` (weight 1) it is the flooding over the inflow, with
    ``FlowExceedance(link, 1.0)`` the exceedance of 1.0 over the inflow: the two
    fractions of the paper's Eq. perf-unq. Both sums run over the same routing steps.
    Zero inflow (a dry run) gives 0 when the term is 0, else ``inf``.

    The paper writes the ratio per step, ``sum_t f_t / i_t``; summed literally over
    SWMM's ~10^4 routing steps that reaches 10^2 - 10^4 on theta (whenever the basin
    drains faster than it fills, ``i_t`` is small and ``g(q_t)`` is not), so its
    exponential overflows. The ratio of the sums keeps the meaning (a fraction of the
    inflow, in [0, 1] for flooding) and stays finite.

    Args:
        term: Any term (or objective) to divide.
        node: Node whose total inflow (runoff plus upstream flow) divides it.
    """

    def __init__(self, term: Objective, node: str):
        self.term, self.node = term, str(node)
        self.inflow = Reading("node", self.node, "inflow")
        self.readings = tuple(dict.fromkeys(tuple(term.readings) + (self.inflow,)))
        self.final_readings = tuple(term.final_readings)
        super().__init__()

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        top = self.term.value(series)
        total = float(np.sum(series[self.inflow]))
        if total > 0.0:
            return top / total
        return 0.0 if top == 0.0 else float("inf")

    def __repr__(self) -> str:
        return f"PerInflow({self.term!r}, node={self.node!r})"


class Exp(Term):
    r"""``scale * exp(objective)``: an exponentiated objective (the paper's Eq. perf-unq).

    Lower stays better (``exp`` is increasing); the minimum of a non-negative objective
    maps to ``scale``.

    Args:
        objective: The exponent, a term or a sum of terms.
        scale: Multiplier, > 0.
    """

    def __init__(self, objective: Objective, scale: float = 1.0):
        if not isinstance(objective, Objective):
            raise TypeError(f"Exp takes a term or objective, got {type(objective).__name__}")
        if not (float(scale) > 0.0 and np.isfinite(scale)):
            raise ValueError(f"scale must be finite and > 0, got {scale!r}")
        self.objective, self.scale = objective, float(scale)
        self.readings = objective.readings
        self.final_readings = objective.final_readings
        super().__init__()

    def value(self, series: Mapping[Reading, np.ndarray]) -> float:
        return self.scale * float(np.exp(self.objective.value(series)))

    def __repr__(self) -> str:
        inner = repr(self.objective)
        return f"Exp({inner})" if self.scale == 1.0 else f"{self.scale!r} * Exp({inner})"
