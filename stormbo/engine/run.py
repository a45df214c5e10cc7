r"""The simulation side: one SWMM run, settings held from the first step (or set by a
policy at every control step: :mod:`stormbo.engine.closed_loop`), per-step reads.

This module runs in worker processes and imports numpy and ``swmm.toolkit`` only (never
torch), so workers start small and fast. It calls the engine through
``swmm.toolkit.solver`` (``swmm_open`` / ``swmm_start`` / ``swmm_step`` / ``swmm_end`` /
``swmm_close``), which, unlike pyswmm's ``Simulation``, runs any number of simulations one
after another in one process.

SWMM keeps global state: one simulation at a time per process. :func:`run` holds a
process-wide lock, so threads of a multi-threaded worker (e.g. a Dask worker with
``nthreads > 1``) queue instead of corrupting each other's run. Report and output files go
to a private temporary directory, removed afterwards; nothing is written next to the
``.inp``.
"""

from __future__ import annotations

import datetime
import math
import os
import re
import tempfile
import threading
import time
from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from swmm.toolkit import shared_enum

from stormbo.engine.closed_loop import Control
from stormbo.engine.errors import PolicyError, SimulationError
from stormbo.engine.inp import resolve_inp
from stormbo.engine.readings import LINK, NODE, flooded, getter, index, swmm
from stormbo.objectives import Objective, Reading

__all__ = ["CONTINUITY", "Result", "Task", "check_inp", "run"]

_LOCK = threading.Lock()


@dataclass(frozen=True)
class Task:
    r"""Everything a worker needs for one run: plain, picklable data.

    Attributes:
        inp: Path of the ``.inp`` (read, never written).
        settings: ``{link id: setting}`` applied after ``swmm_start``, before the first
            step, and held for the whole run.
        objective: The objective to evaluate, or None.
        record: Extra per-step readings to return (e.g. basin depths), with the time.
        reapply: Set the settings again before every step (pystorms' loop), so that
            SWMM's switching of a pump at its start-up/shut-off depths does not carry into
            the next step (SWMM still switches it inside every step whose depth calls for it:
            715 times in 5 h of beta; a ``[CONTROLS]`` rule likewise wins at every step its
            condition holds: SWMM applies both inside the step, after the setting).
        report: Also return SWMM's warnings (read from its report file after the run).
        policy: A :class:`stormbo.control.Policy` setting its links during the run, or
            None (the settings are held). Each run uses a fresh copy of it.
        params: The policy's decision (``n_params`` values in [0, 1]).
        control_step: Seconds between the policy's control steps.
        inp_text: The ``.inp``'s text, or None. When given, the run simulates a copy of it
            written to its private directory (named as ``inp``) instead of reading ``inp``:
            a worker on another machine needs no access to the file.
    """

    inp: str
    settings: dict[str, float] = field(default_factory=dict)
    objective: Objective | None = None
    record: tuple[Reading, ...] = ()
    reapply: bool = False
    report: bool = False
    policy: Any = None
    params: tuple[float, ...] = ()
    control_step: float = 900.0
    inp_text: str | None = None


@dataclass
class Result:
    r"""What one run returns.

    Attributes:
        value: The objective (None without one).
        steps: Number of ``swmm_step`` calls, the last (which returns 0) included.
        seconds: Wall time of the run inside the worker.
        series: ``{reading: n_steps array}`` for the recorded readings, plus the elapsed
            time in days under the key ``"elapsed"`` and, under a policy, the settings it
            asked for during each step under ``"target LINK"`` (only when ``Task.record``
            is set).
        start: Simulation start as ``[Y, M, D, h, m, s]`` (only when recording).
        continuity: SWMM's continuity errors of the run in percent, ``{"runoff": ...,
            "flow routing": ..., "quality": ...}`` (the report's "Continuity Error (%)";
            single precision, as the engine returns them).
        warnings: SWMM's warning lines of the run (only when ``Task.report`` is set).
        terms: ``n_terms`` float64 array, the value of each term of the objective (in the
            order of ``objective.terms``, named by ``objective.term_names``) from the same
            run; ``value`` is their sum (``Objective.total``). None without an objective.
        final: ``{reading: value}`` of the objective's final readings (read once after the run).
        flooded: ``{node id: volume}`` of every node that flooded during the run, in the
            model's volume unit (SWMM's node statistics, as its Node Flooding Summary).
    """

    value: float | None
    steps: int
    seconds: float
    series: dict = field(default_factory=dict)
    start: list | None = None
    continuity: dict = field(default_factory=dict)
    warnings: list | None = None
    terms: np.ndarray | None = None
    flooded: dict = field(default_factory=dict)
    final: dict = field(default_factory=dict)

    @property
    def flow_routing_error(self) -> float:
        """The flow-routing continuity error in percent (NaN if unknown)."""
        return float(self.continuity.get("flow routing", math.nan))


#: The keys of ``Result.continuity``: SWMM's three continuity errors, in ``swmm_get_mass_balance``'s order.
CONTINUITY = ("runoff", "flow routing", "quality")


def run(task: Task) -> Result:
    r"""Run one simulation and evaluate its objective (and recordings).

    Every reading is read after every routing step of the one run; a node's flooding rate
    only after the steps in which the network's flooded volume grew (SWMM's routing totals,
    one call), 0.0 after the others, which is what the engine reports then. SWMM's own
    statistics check it after the run: a node's flooded time must be the sum of the steps
    in which it was read flooding, else (a ponded node's overflow stays out of the flooded
    volume) the run is repeated with every step read (``benchmarks/flooding.py``:
    re-running whenever a node flooded cost more than reading every step).
    """
    t0 = time.perf_counter()
    objective = task.objective
    step_reads = list(objective.readings) if objective is not None else []
    final_reads = list(objective.final_readings) if objective is not None else []
    record = list(task.record)
    reads = list(dict.fromkeys(step_reads + record))
    with _LOCK, tempfile.TemporaryDirectory(prefix="stormbo-") as tmp:
        out = _simulate(task, reads, final_reads, tmp, with_time=bool(record), gate=True)
        if out is None:  # the gate missed a flooded step (a ponded node): the run again, every step read
            out = _simulate(task, reads, final_reads, tmp, with_time=bool(record), gate=False)
        series, final, steps, elapsed, start, continuity, warnings, flooding = out
    value = terms = None
    if objective is not None:
        series_and_final = {**series, **{r: np.array([v]) for r, v in final.items()}}
        terms = objective.term_values(series_and_final)
        value = objective.total(terms)  # objective.value of the same series, without reducing it twice
    out = {r: series[r] for r in record}
    if record:
        out.update({k: v for k, v in series.items() if isinstance(k, str)})  # a policy's "target LINK"
        out["elapsed"] = elapsed
    return Result(value, steps, time.perf_counter() - t0, out, start, continuity, warnings, terms, flooding, final)


def _simulate(task, reads, final_reads, tmp, with_time, gate):
    """The run's readings and statistics; None if ``gate`` missed a flooded step."""
    rpt, out = os.path.join(tmp, "run.rpt"), os.path.join(tmp, "run.out")
    opened = False
    try:
        swmm.swmm_open(_network(task, tmp), rpt, out)
        opened = True
        swmm.swmm_start(0)
        for link, setting in task.settings.items():
            swmm.link_set_target_setting(index(LINK, link), float(setting))
        gated = _gated(reads) if gate else []
        dense = [r for r in reads if r not in gated]
        buffers = [array("d") for _ in dense]
        pairs = list(zip([b.append for b in buffers], [getter(r) for r in dense]))
        flood_getters = [getter(r) for r in gated]
        totals = swmm.system_get_routing_totals
        last = totals().flooding
        open_steps, open_dt, open_values = array("q"), array("d"), array("d")
        end = _duration_days() if gated else 0.0
        times = array("d")
        step = swmm.swmm_step
        control = None
        if task.policy is not None:
            control = Control(task, with_time)
            step = control.wrap(step)
        elif task.reapply:
            step = _reapplying(step, task.settings)
        steps, t = 0, 0.0
        while True:
            before, t = t, step()
            steps += 1
            for append, get in pairs:
                append(get())
            if with_time:
                times.append(t)
            if gated:
                now = totals().flooding
                if now != last or t <= 0.0:  # something flooded in this step, or the last (partial) step
                    last = now
                    open_steps.append(steps - 1)
                    open_dt.append((t if t > 0.0 else end) - before)
                    for get in flood_getters:
                        open_values.append(get())
            if t <= 0.0:
                break
        series = {r: np.frombuffer(b, dtype=np.float64) for r, b in zip(dense, buffers)}
        if gated:
            series.update(_ungated(gated, steps, open_steps, open_dt, open_values))
            if len(series) < len(reads):
                swmm.swmm_end()
                return None
        final = {r: getter(r)() for r in final_reads}
        flooding = flooded()
        start = list(swmm.simulation_get_datetime(shared_enum.TimeProperty.START_DATE.value)) if with_time else None
        swmm.swmm_end()
        continuity = dict(zip(CONTINUITY, swmm.swmm_get_mass_balance()))  # computed by swmm_end
    except Exception as exc:
        _close_quietly()  # flushes the report, which holds SWMM's error lines
        opened = False
        if isinstance(exc, PolicyError):
            raise
        raise _swmm_error(exc, rpt, task.settings, task.inp) from None
    finally:
        if opened:
            swmm.swmm_close()
    warnings = _warnings(rpt) if task.report else None
    series = {r: series[r] for r in reads}  # in the order of reads
    if control is not None and with_time:
        series.update(control.targets(steps))
    elapsed = np.frombuffer(times, dtype=np.float64)
    return series, final, steps, elapsed, start, continuity, warnings, flooding


def _network(task: Task, tmp: str) -> str:
    """The path SWMM opens: the task's file, or its shipped text written into ``tmp``."""
    if task.inp_text is None:
        return resolve_inp(task.inp)
    path = Path(tmp) / Path(resolve_inp(task.inp) if task.inp.startswith("pystorms:") else task.inp).name
    path.write_text(task.inp_text)
    return str(path)


def _gated(reads):
    """The flooding readings that may be read only after steps that flooded: those of nodes
    that cannot pond (a ponded node's overflow is not in SWMM's flooded volume)."""
    pond = bool(swmm.simulation_get_setting(shared_enum.SimOption.ALLOW_POND.value))
    area = shared_enum.NodeProperty.POND_AREA.value
    return [r for r in dict.fromkeys(reads) if r.kind == "node" and r.quantity == "flooding"
            and not (pond and swmm.node_get_parameter(index(NODE, r.id), area) > 0.0)]


def _duration_days() -> float:
    """Days from the simulation's start to its end (the elapsed time of its last step)."""
    get, when = swmm.simulation_get_datetime, shared_enum.TimeProperty
    start, end = (datetime.datetime(*get(p.value)) for p in (when.START_DATE, when.END_DATE))
    return (end - start).total_seconds() / 86400.0


def _ungated(gated, steps, open_steps, open_dt, open_values):
    """``{reading: steps array}`` of the gated flooding readings (0.0 where not read), those
    whose node's flooded time (SWMM's statistics, seconds) is the sum of the steps read
    flooding; a node of a step the gate missed is left out."""
    at = np.frombuffer(open_steps, dtype=np.int64)
    dt = np.frombuffer(open_dt, dtype=np.float64) * 86400.0
    values = np.frombuffer(open_values, dtype=np.float64).reshape(len(at), len(gated))
    out = {}
    for j, r in enumerate(gated):
        series = np.zeros(steps)
        series[at] = values[:, j]
        seen = float(np.sum(dt[values[:, j] > 0.0]))
        # SWMM's flooded time is in hours; a missed step would make it at least SWMM's
        # smallest routing step (1 ms) longer; the steps' rounding in days is some 1e-10 s each
        if abs(3600.0 * swmm.node_get_stats(index(NODE, r.id)).timeFlooded - seen) < 5e-4:
            out[r] = series
    return out


def _reapplying(step, settings):
    targets = [(index(LINK, link), float(v)) for link, v in settings.items()]
    set_target = swmm.link_set_target_setting

    def reapply_and_step():
        for i, setting in targets:
            set_target(i, setting)
        return step()

    return reapply_and_step


def check_inp(inp: str | os.PathLike) -> None:
    r"""Let SWMM read (not run) an ``.inp``: a ``SimulationError`` with SWMM's code and
    message when the file is invalid (garbage, truncated, bad parameters), else nothing.

    Args:
        inp: Path of the ``.inp`` (or ``"pystorms:NAME"``).
    """
    with _LOCK, tempfile.TemporaryDirectory(prefix="stormbo-") as tmp:
        rpt, out = os.path.join(tmp, "check.rpt"), os.path.join(tmp, "check.out")
        try:
            swmm.swmm_open(resolve_inp(str(inp)), rpt, out)
        except Exception as exc:
            _close_quietly()
            error = _swmm_error(exc, rpt, {})
            raise SimulationError(f"invalid SWMM input file {inp}: {'; '.join(error.messages)}", code=error.code,
                                  messages=error.messages) from None
        swmm.swmm_close()


def _close_quietly():
    try:
        swmm.swmm_end()
    except Exception:
        pass
    try:
        swmm.swmm_close()
    except Exception:
        pass


_ERROR_LINE = re.compile(r"ERROR\s+(\d+):?\s*(.*)")
_WARNING_LINE = re.compile(r"^\s*(WARNING\s+\d+:.*?)\s*$")


def _warnings(rpt: str) -> list[str]:
    """SWMM's ``WARNING nn: ...`` lines of a report file, in order."""
    if not os.path.exists(rpt):
        return []
    with open(rpt, errors="replace") as f:
        return [m.group(1) for m in map(_WARNING_LINE.match, f) if m]


def _swmm_error(exc: Exception, rpt: str, settings, inp: str | None = None) -> SimulationError:
    """SWMM's exception plus every error line it wrote to the report, naming the file."""
    text = str(exc).strip()
    lines = []
    if os.path.exists(rpt):
        report = Path(rpt).read_text(errors="replace").splitlines()
        for i, line in enumerate(report):
            if _ERROR_LINE.search(line):
                detail = report[i + 1].strip() if i + 1 < len(report) else ""
                lines.append(line.strip() + (f" {detail}" if detail and "ERROR" not in detail else ""))
    codes = [int(m.group(1)) for m in map(_ERROR_LINE.search, lines + [text]) if m]
    code = codes[0] if codes else None
    detail = "; ".join(lines) if lines else text
    where = f" on {inp}" if inp else ""
    return SimulationError(f"SWMM failed{where}: {detail}", code=code, messages=lines or [text], settings=settings)
