r"""One decision in detail: its time series, SWMM's report of it, its hydrologic summary.

:class:`OneDecision` holds the methods of :class:`~stormbo.envs.SWMMEnv` that look at a
single decision (``env.simulate(x)``, ``env.report(x)``, ``env.summary(x)``,
``env.uncontrolled()``) rather than evaluate a batch; ``SWMMEnv`` inherits them.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import TYPE_CHECKING, Mapping

import numpy as np
from numpy.typing import ArrayLike

from stormbo.engine.inp import resolve_inp
from stormbo.engine.run import Result, Task
from stormbo.envs.summary import flooding_outside, summarize
from stormbo.objectives import CLOCK, Reading
from stormbo.objectives.units import volume_per_flow_second

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["OneDecision"]


class OneDecision:
    """The single-decision methods of :class:`~stormbo.envs.SWMMEnv` (a mixin: it uses the env's
    ``check``, ``_task``, ``_run``, ``record``, ``network``, ``objective``, ``continuity_threshold``)."""

    def simulate(self, x: ArrayLike | Mapping[str, float] | None = None) -> pd.DataFrame:
        r"""The time series of one decision, for plots.

        Args:
            x: ``d`` settings or the policy's ``d`` parameters, by position or name (:meth:`check`);
                default None: the uncontrolled network (the ``.inp``'s own settings).

        Returns:
            A DataFrame indexed by simulation time (one row per routing step), one column
            per reading (``"flow O1"``, ``"depth 1"``, ``"inflow OUT"`` for each outfall...)
            in the model's units, ``"clock"`` (seconds since the start, whole seconds as SWMM's
            clock gives them: the step lengths of the time-weighted terms) and, under a policy
            other than ``Static``, one per
            controlled link (``"target O1"``: the setting the policy asked for during that
            step); ``df.attrs`` holds ``start`` (the simulation's start, a Timestamp: the first
            step ends at the first row), ``performance``, ``terms`` (``{term name: value}``),
            ``steps``, ``settings`` (the held ones), ``continuity`` (SWMM's continuity
            errors in percent, as in :meth:`report`), ``flagged`` (the flow-routing error
            exceeds ``continuity_threshold``), ``flooded`` (``{node: volume}`` of every node
            that flooded, SWMM's statistics), ``flooding_outside`` (those the objective does
            not charge), ``final`` (the final readings, by label) and ``units``
            (``{"flow": "cfs", "length": "ft", "volume": "ft3"}``: the model's).
        """
        import pandas as pd

        task = self._baseline() if x is None else self._task(self.check(x)[0])
        outfalls = tuple(Reading("node", n, "inflow") for n, kind in self.network.nodes.items() if kind == "outfall")
        record = tuple(dict.fromkeys(self.record + outfalls + (CLOCK,)))
        (result,) = self._run([dataclasses.replace(task, record=record)], None)
        elapsed = result.series.pop("elapsed")
        # The last swmm_step routes nothing (it returns 0): its readings repeat the state
        # of the step before, so the objective counts them but the time series does not.
        keep = slice(0, max(len(elapsed) - 1, 1))
        start = pd.Timestamp(*result.start)
        index = start + pd.to_timedelta(np.round(elapsed[keep] * 86_400_000.0), unit="ms")
        frame = pd.DataFrame({getattr(r, "label", r): v[keep] for r, v in result.series.items()}, index=index)
        frame.index.name = "time"
        frame.attrs.update(self._facts(result), steps=result.steps, settings=task.settings, start=start,
                           final={r.label: v for r, v in result.final.items()})
        return frame

    def _facts(self, result: Result) -> dict:
        """What a run says beyond its series: the attrs :meth:`simulate` and :meth:`report` share."""
        network = self.network
        return {"performance": result.value, "terms": dict(zip(self.objective.term_names, result.terms.tolist())),
                "continuity": dict(result.continuity), "flagged": self.flagged(result.flow_routing_error),
                "flooded": dict(result.flooded), "flooding_outside": flooding_outside(self.objective, result.flooded),
                "units": {"flow": network.flow_units.lower(), "length": network.length_units,
                          "volume": network.volume_unit}}

    def report(self, x: ArrayLike | Mapping[str, float] | None = None) -> dict:
        r"""What SWMM's report says of one run: its continuity errors and its warnings.

        Args:
            x: ``d`` settings, or the policy's ``d`` parameters (default None: the
                uncontrolled network).

        Returns:
            Plain data: ``performance``; ``continuity``, SWMM's continuity errors in
            percent ``{"runoff", "flow routing", "quality"}`` (the report's "Continuity
            Error (%)" lines, from the engine in single precision); ``flagged``, whether
            ``|flow routing|`` exceeds ``threshold`` (``continuity_threshold``, percent);
            ``warnings``, SWMM's ``WARNING nn: ...`` lines, e.g.
            ``["WARNING 04: minimum elevation drop used for Conduit C33"]``; and, as in
            :meth:`simulate`'s attrs, ``terms``, ``flooded``, ``flooding_outside``, ``units``.
        """
        task = self._baseline() if x is None else self._task(self.check(x)[0])
        (result,) = self._run([dataclasses.replace(task, report=True)], None)
        return {**self._facts(result), "threshold": self.continuity_threshold, "warnings": list(result.warnings)}

    def flagged(self, flow_routing_error: float) -> bool:
        """Whether a run's flow-routing continuity error (percent) exceeds ``continuity_threshold``
        in absolute value (NaN, unknown, is not flagged)."""
        return bool(abs(flow_routing_error) > self.continuity_threshold)

    def summary(self, x: ArrayLike | Mapping[str, float] | None = None, units: str | None = None) -> pd.Series:
        r"""Each term of the objective, what it measures, flooding anywhere, the outfalls'
        volumes and SWMM's continuity errors, for one decision.

        Args:
            x: ``d`` settings by position or name (:meth:`check`); default None: uncontrolled.
            units: ``"US"`` or ``"SI"`` (default: ``env.units``, else the model's own system).

        Returns:
            A float ``pandas.Series``, :func:`~stormbo.envs.summary.summarize` of ``self.simulate(x)``.
        """
        return summarize(self, self.simulate(x), units)

    def check_controls(self, tolerance: float = 0.0) -> pd.DataFrame:
        r"""Simulate each control (each column of the decision) at its two bounds, the others
        at 0.5, and find those whose setting changes no output: a ROADWAY weir, a link behind a
        ``[CONTROLS]`` rule, a pump that never runs. Run it before spending a budget on them.

        Args:
            tolerance: Relative change of the outputs at or below which a control counts as
                changing nothing (default 0: bit-identical runs).

        Returns:
            One row per name of :attr:`decision_names`: ``performance at 0``, ``performance
            at 1``, ``volume at 0`` and ``volume at 1`` (the volume through the link, model's
            volume unit; NaN for a policy's parameter), ``flooding at 0`` and ``flooding at 1``
            (all nodes), and ``dead`` (True: the performance, every term, the link's volume
            and the flooding are the same at both bounds).
        """
        import pandas as pd

        base = np.full(self.dim, 0.5)
        X = np.repeat(base[None], 2 * self.dim, axis=0)
        for j in range(self.dim):
            X[2 * j, j], X[2 * j + 1, j] = 0.0, 1.0
        links = self.decision_names if self.held else ()
        flows = tuple(Reading("link", link, "flow") for link in links)
        tasks = [dataclasses.replace(self._task(x), record=flows + (CLOCK,)) for x in X]
        results = self._run(tasks, None)
        per = volume_per_flow_second(self.network.flow_units)
        rows = []
        for j, name in enumerate(self.decision_names):
            low, high = results[2 * j], results[2 * j + 1]
            volume = [np.nan, np.nan]
            if self.held:
                volume = [per * float(np.sum(np.diff(r.series[CLOCK], prepend=0.0) * r.series[flows[j]]))
                          for r in (low, high)]
            outputs = [np.concatenate([[r.value], r.terms, [v, sum(r.flooded.values())]])
                       for r, v in zip((low, high), volume)]
            same = np.allclose(outputs[0], outputs[1], rtol=tolerance, atol=0.0, equal_nan=True)
            rows.append({"control": name, "performance at 0": low.value, "performance at 1": high.value,
                         "volume at 0": volume[0], "volume at 1": volume[1],
                         "flooding at 0": sum(low.flooded.values()), "flooding at 1": sum(high.flooded.values()),
                         "dead": bool(same)})
        return pd.DataFrame(rows).set_index("control")

    def write_inp(self, x: ArrayLike | Mapping[str, float], path: str | os.PathLike) -> Path:
        r"""Write decision ``x`` into a plain ``.inp`` that SWMM alone (its GUI, ``runswmm``,
        pyswmm) runs to the same results as ``env(x)``: settings held as ``[CONTROLS]`` rules
        from the first step, a :class:`~stormbo.control.Schedule` as time rules, a
        :class:`~stormbo.control.DepthRule` as depth rules (:func:`stormbo.engine.export.export_inp`);
        the network, its storm and its dates are the env's. Every line added says so (``; written
        by stormbo``).

        Args:
            x: ``d`` settings, or the policy's ``d`` parameters, by position or name (:meth:`check`).
            path: The ``.inp`` to write (never the env's own file).

        Returns:
            The path written.

        Raises:
            TypeError: the policy is one SWMM's rules cannot express (a Python policy of your own).
        """
        from stormbo.engine.export import export_inp

        own = {Path(resolve_inp(f)).resolve() for f in (self.inp, self.run_inp)}
        if Path(path).resolve() in own:
            raise ValueError(f"write_inp writes a new file: {path} is the network itself ({self.inp})")
        task = self._task(self.check(x)[0])
        return export_inp(self.run_inp, path, task.settings, policy=task.policy, params=task.params or None,
                          control_step=task.control_step, reapply=self.reapply, network=self.network)

    def uncontrolled(self) -> float:
        """Performance with the controls left at the ``.inp``'s own settings (the baseline)."""
        (result,) = self._run([self._baseline()], None)
        return result.value

    def _baseline(self) -> Task:
        return Task(self.run_inp, dict(self.fixed), self.objective)
