from pathlib import Path

import numpy as np
import pytest

from stormbo.engine.errors import SimulationError
from stormbo.engine.inp import resolve_inp
from stormbo.engine.run import Task, run
from stormbo.objectives import Reading
from stormbo.scenarios import Delta, Gamma, GammaPystorms, Theta, Zeta
from tests.oracles import cut, imports_torch


def test_run_is_deterministic_and_counts_every_step():
    task = Gamma()._task(np.array([0.3, 0.6, 0.2, 0.9]))
    a, b = run(task), run(task)
    assert a.value == b.value  # bit for bit
    assert a.steps == b.steps > 10_000


def _max_overflow(inp, settings, nodes):
    """SWMM's own node statistics (maximum overflow rate) after a plain run on the engine."""
    import os
    import tempfile

    from swmm.toolkit import shared_enum, solver

    with tempfile.TemporaryDirectory() as tmp:
        solver.swmm_open(inp, os.path.join(tmp, "r.rpt"), os.path.join(tmp, "r.out"))
        solver.swmm_start(0)
        for link, v in settings.items():
            solver.link_set_target_setting(solver.project_get_index(shared_enum.ObjectType.LINK, link), v)
        while solver.swmm_step() > 0.0:
            pass
        out = {n: solver.node_get_stats(solver.project_get_index(shared_enum.ObjectType.NODE, n)).maxOverflow
               for n in nodes}
        solver.swmm_end()
        solver.swmm_close()
    return out


@pytest.mark.parametrize("env, x", [(Theta(), [0.0, 0.0]), (GammaPystorms(), [0.0] * 11)])
def test_flooding_is_read_every_step_of_the_one_run(env, x):
    task = env._task(np.array(x))
    flooding = [r for r in env.objective.readings if r.quantity == "flooding"]
    one = run(Task(task.inp, task.settings, task.objective, record=tuple(flooding)))
    assert one.value == run(task).value
    peaks = _max_overflow(resolve_inp(task.inp), task.settings, [r.id for r in flooding])
    assert any(p > 0 for p in peaks.values()), "the decision should flood"
    assert {r.id: one.series[r].max() for r in flooding} == peaks  # SWMM's statistics saw the same rates


def test_swmm_error_carries_code_and_message(tmp_path):
    bad = tmp_path / "bad.inp"
    bad.write_text("[JUNCTIONS]\nJ1 not-a-number 0 0\n")
    with pytest.raises(SimulationError, match="ERROR 211") as info:
        run(Task(str(bad)))
    assert info.value.code == 211
    assert any("211" in m for m in info.value.messages)
    assert list(tmp_path.iterdir()) == [bad]  # nothing written next to the .inp


def test_simulation_side_does_not_import_torch():
    code = (
        "from stormbo.scenarios import Theta\n"
        "from stormbo.engine.run import run\n"
        "import numpy as np\n"
        "r = run(Theta()._task(np.array([0.5, 0.5])))\n"
        "assert r.value > 0"
    )
    assert not imports_torch(code)


def _depths_and_flood_volume(inp, settings, nodes):
    """A plain loop on the engine: each node's largest depth over the routing steps and its
    overflow rate integrated over the steps' lengths (from the clock)."""
    import datetime
    import os
    import tempfile

    from swmm.toolkit import shared_enum, solver

    peak, volume = dict.fromkeys(nodes, 0.0), dict.fromkeys(nodes, 0.0)
    with tempfile.TemporaryDirectory() as tmp:
        solver.swmm_open(inp, os.path.join(tmp, "r.rpt"), os.path.join(tmp, "r.out"))
        solver.swmm_start(0)
        for link, v in settings.items():
            solver.link_set_target_setting(solver.project_get_index(shared_enum.ObjectType.LINK, link), v)
        index = {n: solver.project_get_index(shared_enum.ObjectType.NODE, n) for n in nodes}
        before = datetime.datetime(*solver.simulation_get_current_datetime())
        while True:
            t = solver.swmm_step()
            now = datetime.datetime(*solver.simulation_get_current_datetime())
            for n, j in index.items():
                peak[n] = max(peak[n], solver.node_get_result(j, shared_enum.NodeResult.DEPTH))
                volume[n] += solver.node_get_result(j, shared_enum.NodeResult.FLOOD) * (now - before).total_seconds()
            before = now
            if t <= 0.0:
                break
        solver.swmm_end()
        solver.swmm_close()
    return peak, volume


@pytest.mark.parametrize("x", [[0.0, 0.0], [0.5, 0.5], [1.0, 1.0]])
def test_a_nodes_statistics_are_read_as_a_plain_loop_on_the_engine_computes_them(x):
    theta = Theta(max_workers=0)
    task = theta._task(np.array(x))
    nodes = ["P1", "P2"]
    stats = [Reading("node", n, q) for n in nodes for q in ("peak_depth", "flood_depth", "flood_volume")]
    result = run(Task(task.inp, task.settings, task.objective, record=tuple(stats)))
    assert result.value == run(task).value  # recording changes nothing
    peak, volume = _depths_and_flood_volume(resolve_inp("pystorms:theta"), task.settings, nodes)
    for n in nodes:
        final = {q: result.series[Reading("node", n, q)][-1] for q in ("peak_depth", "flood_depth", "flood_volume")}
        assert final["peak_depth"] == pytest.approx(peak[n], rel=1e-12, abs=1e-15)
        assert final["flood_depth"] == pytest.approx(2.0, rel=1e-12)  # P1 and P2 are storage units 2 ft deep ([STORAGE] of theta.inp)
        # the volume from whole-second clock steps: within 1% of SWMM's own
        assert final["flood_volume"] == pytest.approx(volume[n], rel=1e-2, abs=1e-9)
    assert any(volume[n] > 0 for n in nodes) == (x == [0.0, 0.0])  # closed valves flood


def _every_step(inp, settings, readings):
    """Each reading after every ``swmm_step`` of a plain run on the engine (the last call's too)."""
    import os
    import tempfile

    from swmm.toolkit import shared_enum, solver

    kinds = {"node": (shared_enum.ObjectType.NODE, solver.node_get_result, shared_enum.NodeResult),
             "link": (shared_enum.ObjectType.LINK, solver.link_get_result, shared_enum.LinkResult)}
    names = {"flooding": "FLOOD", "flow": "FLOW", "depth": "DEPTH", "volume": "VOLUME"}
    gets = []
    out = {r: [] for r in readings}
    with tempfile.TemporaryDirectory() as tmp:
        solver.swmm_open(inp, os.path.join(tmp, "r.rpt"), os.path.join(tmp, "r.out"))
        solver.swmm_start(0)
        for link, v in settings.items():
            solver.link_set_target_setting(solver.project_get_index(shared_enum.ObjectType.LINK, link), v)
        for r in readings:
            kind, get, result = kinds[r.kind]
            gets.append((r, get, solver.project_get_index(kind, r.id), getattr(result, names[r.quantity])))
        while True:
            t = solver.swmm_step()
            for r, get, i, code in gets:
                out[r].append(get(i, code))
            if t <= 0.0:
                break
        solver.swmm_end()
        solver.swmm_close()
    return {r: np.array(v) for r, v in out.items()}


@pytest.mark.parametrize("scenario, x", [(Theta, [0.0, 0.0]), (Gamma, [0.9, 0.05, 0.15, 0.5]), (Gamma, [0.5] * 4),
                                         (Zeta, [0.2, 0.9, 0.0, 0.4]), (Delta, [0.0] * 5)])
def test_flooding_read_only_after_steps_that_flood_equals_every_step(scenario, x, tmp_path):
    """run reads a node's flooding only after a step in which SWMM's flooded volume grew (delta's
    ponded nodes: every step); every recorded series is, bit for bit, a plain loop's over every step."""
    env = scenario(max_workers=0)
    if scenario is Delta:  # 3.8 s a run: its first day, which floods its ponded nodes as its others
        env = cut(env, 24, tmp_path)
    task = env._task(np.array(x))
    readings = tuple(dict.fromkeys(r for r in env.objective.readings if r.quantity in ("flooding", "flow")))
    result = run(Task(task.inp, task.settings, task.objective, record=readings))
    plain = _every_step(resolve_inp(task.inp), task.settings, readings)
    for r in readings:
        assert np.array_equal(result.series[r], plain[r]), r
    flooding = [r for r in readings if r.quantity == "flooding"]
    assert result.steps == len(plain[readings[0]])
    if x != [0.5] * 4:
        assert any(plain[r].any() for r in flooding), "the decision should flood"
    assert result.value == run(task).value


def test_a_flooded_step_the_gate_misses_makes_the_run_read_every_step(monkeypatch):
    """If the flooded volume said nothing flooded (so no node's flooding was read) while SWMM's
    statistics saw a node flooded, the run is repeated reading every step: the same series."""
    from stormbo.engine import readings as engine_readings

    env = Theta(max_workers=0)
    task = env._task(np.array([0.0, 0.0]))  # floods P1 and P2
    flooding = tuple(r for r in env.objective.readings if r.quantity == "flooding")
    plain = _every_step(resolve_inp(task.inp), task.settings, flooding)
    assert all(plain[r].any() for r in flooding)

    class Nothing:
        flooding = 0.0

    real = engine_readings.swmm.system_get_routing_totals
    monkeypatch.setattr(engine_readings.swmm, "system_get_routing_totals", lambda: Nothing)
    result = run(Task(task.inp, task.settings, task.objective, record=flooding))
    monkeypatch.setattr(engine_readings.swmm, "system_get_routing_totals", real)
    for r in flooding:
        assert np.array_equal(result.series[r], plain[r])


def test_a_task_carrying_its_networks_text_needs_no_file(tmp_path):
    task = Theta()._task(np.array([0.3, 0.7]))
    text = Path(resolve_inp(task.inp)).read_text()
    shipped = Task(str(tmp_path / "elsewhere" / "theta.inp"), task.settings, task.objective, inp_text=text)
    assert run(shipped).value == run(task).value  # bit for bit, from a path that does not exist here
    assert not (tmp_path / "elsewhere").exists()
