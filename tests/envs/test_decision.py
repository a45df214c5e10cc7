"""One decision in detail: written into an .inp that SWMM alone runs, and the check of the controls."""

from pathlib import Path

import numpy as np
import pytest
from swmm.toolkit import shared_enum, solver

from stormbo.control import DepthRule, Schedule
from stormbo.engine.policy import Policy
from stormbo.envs import SWMMEnv
from stormbo.objectives import Flooding, SystemFlooding, VolumeExceedance
from stormbo.scenarios import load_problem

ROOT = Path(__file__).parents[2]
CREEK = str(ROOT / "examples" / "creek.inp")


def _swmm_alone(inp, links):
    """Run ``inp`` with swmm.toolkit's solver only (no stormbo code): per step the flows of ``links``
    and SWMM's clock in whole seconds; after the run every node's flooded volume."""
    L, N = shared_enum.ObjectType.LINK.value, shared_enum.ObjectType.NODE.value
    flow = shared_enum.LinkResult.FLOW.value
    rpt, out = inp + ".rpt", inp + ".out"
    solver.swmm_open(inp, rpt, out)
    try:
        solver.swmm_start(0)
        import datetime

        start = datetime.datetime(*solver.simulation_get_datetime(shared_enum.TimeProperty.START_DATE.value))
        index = [solver.project_get_index(L, link) for link in links]
        flows, clock = [], []
        while True:
            t = solver.swmm_step()
            flows.append([solver.link_get_result(i, flow) for i in index])
            now = datetime.datetime(*solver.simulation_get_current_datetime())
            clock.append((now - start).total_seconds())
            if t <= 0.0:
                break
        flooded = sum(solver.node_get_stats(i).volFlooded for i in range(solver.project_get_count(N)))
        solver.swmm_end()
    finally:
        solver.swmm_close()
    return np.array(flows), np.array(clock), flooded


def _objective_alone(inp):
    """creek.toml's objective computed by numpy from SWMM alone: the volumes over W1 and W2
    (ft3: CFS x s) and the flooding at all nodes."""
    flows, clock, flooded = _swmm_alone(inp, ["W1", "W2"])
    dt = np.diff(clock, prepend=0.0)
    return float(np.sum(dt[:, None] * np.maximum(flows, 0.0))) + flooded


@pytest.mark.parametrize("x", [[0.3, 0.7], [1.0, 0.05], [0.0, 1.0]])
def test_a_decision_written_into_an_inp_gives_its_performance_in_swmm_alone(x, tmp_path):
    with load_problem(ROOT / "examples" / "creek.toml", max_workers=0) as env:
        path = env.write_inp(x, tmp_path / "decided.inp")
        value = env(x).item()
    text = Path(path).read_text()
    assert "written by stormbo" in text and "[CONTROLS]" in text
    assert _objective_alone(str(path)) == pytest.approx(value, rel=1e-9)


def test_policies_are_written_as_rules_and_python_policies_are_refused(tmp_path):
    objective = VolumeExceedance("W1", 0.0) + VolumeExceedance("W2", 0.0) + SystemFlooding()
    cases = [(Schedule(["O1", "O2"], windows=3), [0.2, 1.0, 0.6, 0.4, 1.0, 0.1]),
             (DepthRule(["O1", "O2"], sensors=["SU1", "SU2"]), [0.3, 0.9, 0.4, 0.2, 0.8, 0.5])]
    for policy, params in cases:
        with SWMMEnv(CREEK, objective, policy=policy, control_step=300.0, max_workers=0) as env:
            path = env.write_inp(params, tmp_path / f"{type(policy).__name__}.inp")
            assert _objective_alone(str(path)) == pytest.approx(env(params).item(), rel=1e-9)

    class Mine(Policy):
        def __init__(self):
            self.controls, self.observe, self.n_params = ("O1",), (), 1

        def act(self, params, t, state):
            return params

    with SWMMEnv(CREEK, objective, policy=Mine(), max_workers=0) as env:
        with pytest.raises(TypeError, match="cannot express policy Mine"):
            env.write_inp([0.5], tmp_path / "mine.inp")
    with SWMMEnv(CREEK, ["O1"], objective, max_workers=0) as env:
        with pytest.raises(ValueError, match="is the network itself"):
            env.write_inp([0.5], CREEK)


def test_check_controls_finds_a_control_that_changes_nothing():
    # with both orifices half open basin A never reaches the crest of its weir W1: W1 changes nothing
    objective = VolumeExceedance("W1", 0.0) + VolumeExceedance("W2", 0.0) + Flooding("J5")
    with SWMMEnv(CREEK, ["O1", "O2", "W1"], objective, max_workers=0) as env:
        table = env.check_controls()
        at_half = env.terms([0.5, 0.5, 0.0]), env.terms([0.5, 0.5, 1.0])
    assert table["dead"].tolist() == [False, False, True]
    np.testing.assert_array_equal(*at_half)  # the oracle: the two runs, term by term
    assert table.loc["W1", "volume at 0"] == table.loc["W1", "volume at 1"] == 0.0
    assert table.loc["O1", "performance at 0"] != table.loc["O1", "performance at 1"]
    assert table.loc["O1", "volume at 0"] == 0.0 < table.loc["O1", "volume at 1"]  # closed: nothing through it
