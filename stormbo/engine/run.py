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
from stormbo.engine.readings import LINK, flooded, getter, index, swmm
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

    Every reading, flooding included, is read after every routing step of the one run
    (``benchmarks/flooding.py``: re-running the simulation when a node flooded, to skip
    the flooding reads otherwise, cost more than the reads on the scenarios).
    """
    t0 = time.perf_counter()
    objective = task.objective
    step_reads = list(objective.readings) if objective is not None else []
    final_reads = list(objective.final_readings) if objective is not None else []
    record = list(task.record)
    reads = list(dict.fromkeys(step_reads + record))
    with _LOCK, tempfile.TemporaryDirectory(prefix="stormbo-") as tmp:
        series, final, steps, elapsed, start, continuity, warnings, flooding = _simulate(
            task, reads, final_reads, tmp, with_time=bool(record)
        )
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


def _simulate(task, reads, final_reads, tmp, with_time):
    rpt, out = os.path.join(tmp, "run.rpt"), os.path.join(tmp, "run.out")
    opened = False
    try:
        swmm.swmm_open(resolve_inp(task.inp), rpt, out)
        opened = True
        swmm.swmm_start(0)
        for link, setting in task.settings.items():
            swmm.link_set_target_setting(index(LINK, link), float(setting))
        getters = [getter(r) for r in reads]
        buffers = [array("d") for _ in reads]
        appends = [b.append for b in buffers]
        pairs = list(zip(appends, getters))
        times = array("d")
        step = swmm.swmm_step
        control = None
        if task.policy is not None:
            control = Control(task, with_time)
            step = control.wrap(step)
        elif task.reapply:
            step = _reapplying(step, task.settings)
        steps = 0
        while True:
            t = step()
            steps += 1
            for append, get in pairs:
                append(get())
            if with_time:
                times.append(t)
            if t <= 0.0:
                break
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
    series = {r: np.frombuffer(b, dtype=np.float64) for r, b in zip(reads, buffers)}
    if control is not None and with_time:
        series.update(control.targets(steps))
    elapsed = np.frombuffer(times, dtype=np.float64)
    return series, final, steps, elapsed, start, continuity, warnings, flooding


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
