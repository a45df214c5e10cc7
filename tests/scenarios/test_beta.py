import numpy as np
import pytest

from stormbo.envs import SWMMEnv
from stormbo.scenarios import Beta
from tests.oracles import cut, objective_targets, oracle, pystorms_config, pystorms_targets


def test_beta_is_pystorms_beta():
    env = Beta()
    assert list(env.controls) == pystorms_config("beta")["action_space"]
    assert objective_targets(env) - {("", "clock")} == pystorms_targets("beta")


def test_beta_equals_pystorms_beta_over_its_first_6_hours(tmp_path):
    x = np.random.default_rng(23).random(3)
    short = cut(Beta(), 6, tmp_path)
    assert short.reapply  # P0 held against its start-up/shut-off depths, as pystorms' loop does
    value = short.values(x)[0]
    assert value > 1e4  # ten of its nodes flood from 5.9 h on
    assert value == pytest.approx(oracle("beta", x, short.run_inp), rel=1e-9, abs=0.0)


def test_beta_equals_pystorms_beta(pystorms_oracle):
    X = np.random.default_rng(23).random((2, 3))
    with Beta() as env:
        ours = env(X).squeeze(-1).tolist()
        for x, value in zip(X, ours):
            assert value == pytest.approx(pystorms_oracle("beta", x, env.run_inp), rel=1e-9, abs=0.0)


def _pump_volume_hand_loop(inp, setting, reapply):
    """Volume pumped by P0 (flow x step length, the clock in whole seconds) by a plain loop on
    the engine: P0's setting set after swmm_start and, if ``reapply``, before every step."""
    import datetime
    import os
    import tempfile

    from swmm.toolkit import shared_enum, solver

    with tempfile.TemporaryDirectory() as tmp:
        solver.swmm_open(str(inp), os.path.join(tmp, "r.rpt"), os.path.join(tmp, "r.out"))
        solver.swmm_start(0)
        pump = solver.project_get_index(shared_enum.ObjectType.LINK, "P0")
        start = datetime.datetime(*solver.simulation_get_datetime(shared_enum.TimeProperty.START_DATE))
        solver.link_set_target_setting(pump, setting)
        volume, before, t = 0.0, 0.0, 1.0
        while t > 0.0:
            if reapply:
                solver.link_set_target_setting(pump, setting)
            t = solver.swmm_step()
            clock = (datetime.datetime(*solver.simulation_get_current_datetime()) - start).total_seconds()
            volume += solver.link_get_result(pump, shared_enum.LinkResult.FLOW) * (clock - before)
            before = clock
        solver.swmm_end()
        solver.swmm_close()
    return volume


@pytest.mark.slow
def test_a_pump_with_start_up_and_shut_off_depths_is_held(tmp_path):
    from pathlib import Path

    from stormbo.engine.inp import resolve_inp, set_end, set_option
    from stormbo.objectives import FlowVolume

    lines = set_end(Path(resolve_inp("pystorms:beta")).read_text().splitlines(), 6 * 60)  # the first 6 hours
    inp = tmp_path / "beta6h.inp"
    inp.write_text("\n".join(set_option(lines, "THREADS", "1")) + "\n")
    with pytest.raises(ValueError, match=r"pump 'P0' has start-up/shut-off depths 1/0.5 in \[PUMPS\]"):
        SWMMEnv(inp, ["P0"], FlowVolume("P0"), overridden="refuse")
    once = [_pump_volume_hand_loop(inp, s, reapply=False) for s in (0.2, 0.9)]
    assert once[0] == once[1] > 0.0  # set once, SWMM switches P0 off, then fully on: the setting does nothing
    with SWMMEnv(inp, ["P0"], FlowVolume("P0"), max_workers=0) as env:  # held by default
        assert env.reapply
        ours = env.values(np.array([[0.2], [0.9]])).tolist()
    hand = [_pump_volume_hand_loop(inp, s, reapply=True) for s in (0.2, 0.9)]
    assert ours == pytest.approx(hand, rel=1e-12, abs=0.0) and ours[1] > 2 * ours[0] > 0.0
