"""The closed-loop contract written out by hand on ``swmm.toolkit.solver`` (the public
wrappers), independently of stormbo: the oracle of the closed-loop tests."""

from __future__ import annotations

import datetime
import os
import re
import tempfile
from pathlib import Path

from swmm.toolkit import shared_enum as se
from swmm.toolkit import solver

DATA = Path(__file__).with_name("data")
#: Two storages (SU1, SU2) draining by orifice OR1 and weir W1 into J1, conduit C1, outfall OUT1:
#: a network no scenario uses; SWMM's variable step gives fractional step lengths.
TWO_BASINS = str(DATA / "two_basins.inp")

_LINK = {"flow": se.LinkResult.FLOW, "depth": se.LinkResult.DEPTH, "setting": se.LinkResult.SETTING}
_NODE = {"depth": se.NodeResult.DEPTH, "flooding": se.NodeResult.FLOOD, "inflow": se.NodeResult.TOTAL_INFLOW}


def read(kind: str, name: str, quantity: str) -> float:
    if kind == "link":
        return solver.link_get_result(solver.project_get_index(se.ObjectType.LINK, name), _LINK[quantity])
    return solver.node_get_result(solver.project_get_index(se.ObjectType.NODE, name), _NODE[quantity])


def hand_loop(inp, controls, rule, control_step, reads, observe=(), held=None, reapply=False):
    """Run ``inp`` with ``rule(t, state) -> settings`` acting at t = 0 and after each routing
    step whose clock (whole seconds of SWMM's date-time since the start) first reaches or
    passes the next multiple of ``control_step``; settings take effect from the next step.

    Returns:
        ``(series, acts)``: ``{read: [value after every step, the last one included]}`` and
        ``[(steps done before the settings took effect, t, settings)]``.
    """
    with tempfile.TemporaryDirectory() as tmp:
        solver.swmm_open(str(inp), os.path.join(tmp, "r.rpt"), os.path.join(tmp, "r.out"))
        solver.swmm_start(0)
        start = datetime.datetime(*solver.simulation_get_datetime(se.TimeProperty.START_DATE))

        def clock():
            return (datetime.datetime(*solver.simulation_get_current_datetime()) - start).total_seconds()

        links = [solver.project_get_index(se.ObjectType.LINK, c) for c in controls]
        fixed = [(solver.project_get_index(se.ObjectType.LINK, k), v) for k, v in (held or {}).items()]

        def apply(settings):
            for i, v in zip(links, settings):
                solver.link_set_target_setting(i, float(v))
            return [float(v) for v in settings]

        for i, v in fixed:
            solver.link_set_target_setting(i, v)
        current = apply(rule(0.0, [read(*o) for o in observe]))
        acts = [(0, 0.0, current)]
        next_time = control_step
        series = {r: [] for r in reads}
        steps = 0
        while True:
            if reapply:
                for i, v in fixed:
                    solver.link_set_target_setting(i, v)
                apply(current)
            t = solver.swmm_step()
            steps += 1
            for r in reads:
                series[r].append(read(*r))
            if t <= 0:
                break
            now = clock()
            if now >= next_time:
                current = apply(rule(now, [read(*o) for o in observe]))
                acts.append((steps, now, current))
                while next_time <= now:
                    next_time += control_step
        solver.swmm_end()
        solver.swmm_close()
    return series, acts


def settings_per_step(acts, n_steps):
    """The settings in effect during each of the first ``n_steps`` steps."""
    out, k = [], 0
    for s in range(n_steps):
        while k + 1 < len(acts) and acts[k + 1][0] <= s:
            k += 1
        out.append(acts[k][2])
    return out


def storage_max_depth(inp: str, node: str) -> float:
    """A storage's maximum depth, read from the ``[STORAGE]`` section's text (third column)."""
    section = None
    for line in Path(inp).read_text().splitlines():
        line = line.split(";")[0].strip()
        if re.match(r"^\[.*\]$", line):
            section = line.upper()
        elif section == "[STORAGE]" and line.split() and line.split()[0] == node:
            return float(line.split()[2])
    raise KeyError(node)
