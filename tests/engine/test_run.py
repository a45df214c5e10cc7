import numpy as np
import pytest

from stormbo.engine.errors import SimulationError
from stormbo.engine.inp import resolve_inp
from stormbo.engine.run import Task, run
from stormbo.objectives import Reading
from stormbo.scenarios import Gamma, GammaPystorms, Theta
from tests.oracles import imports_torch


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
