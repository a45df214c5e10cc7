import os

import numpy as np
import pandas as pd
import pytest
from swmm.toolkit import shared_enum

from stormbo.engine.inp import resolve_inp
from stormbo.engine.readings import swmm as _swmm
from stormbo.engine.run import _LOCK
from stormbo.envs import SWMMEnv
from stormbo.envs.summary import TOTAL_ABOVE, summarize
from stormbo.objectives import FloodedVolume, Flooding, FlowExceedance, VolumeExceedance
from stormbo.scenarios import Epsilon, Gamma, Theta, UncertainTheta
from stormbo.scenarios.epsilon import FLOODING_NODES

FT3 = 0.3048**3  # m3 in a cubic foot (exact, by the definition of the foot)
THETA = resolve_inp("pystorms:theta")


def _swmm_statistics(inp, settings, nodes, links, tmp):
    """SWMM's own totals of one run (the oracle): flooded volume per node, peak flow per link,
    and the system's outflow volume, all in the model's units."""
    L, N = shared_enum.ObjectType.LINK.value, shared_enum.ObjectType.NODE.value
    with _LOCK:
        _swmm.swmm_open(inp, os.path.join(tmp, "r.rpt"), os.path.join(tmp, "r.out"))
        try:
            _swmm.swmm_start(0)
            for link, setting in settings.items():
                _swmm.link_set_target_setting(_swmm.project_get_index(L, link), setting)
            while _swmm.swmm_step() > 0.0:
                pass
            flooded = {n: _swmm.node_get_stats(_swmm.project_get_index(N, n)).volFlooded for n in nodes}
            peaks = {k: _swmm.link_get_stats(_swmm.project_get_index(L, k)).maxFlow for k in links}
            outflow = _swmm.system_get_routing_totals().outflow
            _swmm.swmm_end()
        finally:
            _swmm.swmm_close()
    return flooded, peaks, outflow


def _loop_volume(frame, values, threshold=0.0):
    """Volume above ``threshold``, one step at a time: the value after a step times its length."""
    total, times, values = 0.0, list(frame.index), list(values)
    for k in range(1, len(times)):
        total += max(float(values[k]) - threshold, 0.0) * (times[k] - times[k - 1]).total_seconds()
    return total


def _frame(columns, seconds, performance):
    index = pd.Timestamp("2020-01-01") + pd.to_timedelta(np.cumsum(seconds), unit="s")
    frame = pd.DataFrame(columns, index=index)
    frame.attrs["performance"] = performance
    return frame


def test_flooded_volume_and_peak_flow_equal_swmms_statistics(tmp_path):
    with Theta(max_workers=0) as env:
        closed, opened = env.summary([0.0, 0.0]), env.summary([1.0, 1.0])
        assert opened.equals(summarize(env, env.simulate([1.0, 1.0])))
        assert closed["performance (lower is better)"] == env([0.0, 0.0]).item()
    flooded, _, _ = _swmm_statistics(THETA, {"1": 0.0, "2": 0.0}, ["P1", "P2"], [], str(tmp_path))
    assert min(flooded.values()) > 1000.0  # both basins flood (m3: theta is in CMS)
    for node, volume in flooded.items():
        assert closed[f"flooding at {node} (m3)"] == pytest.approx(volume, rel=1e-6)
    _, peaks, _ = _swmm_statistics(THETA, {"1": 1.0, "2": 1.0}, [], ["8"], str(tmp_path))
    assert opened["peak flow 8 (cms)"] == peaks["8"]
    assert opened["flooding at P1 (m3)"] == 0.0


def test_volume_above_zero_is_swmms_outflow_volume(tmp_path):
    # theta's only outfall is fed by conduit 8: all the flow through it is the system's outflow
    with SWMMEnv("pystorms:theta", ["1", "2"], FlowExceedance("8", 0.0), max_workers=0) as env:
        summary = env.summary()
    _, peaks, outflow = _swmm_statistics(THETA, {}, [], ["8"], str(tmp_path))
    assert outflow > 1e4
    assert summary["volume above 0 cms at 8 (m3)"] == pytest.approx(outflow, rel=1e-6)
    assert summary[TOTAL_ABOVE] == summary["volume above 0 cms at 8 (m3)"]
    assert summary["peak flow 8 (cms)"] == peaks["8"]


def test_volumes_above_the_thresholds_equal_a_loop_over_the_steps():
    x = [0.34, 1.0, 0.21, 0.2]
    with Gamma(max_workers=0) as env:
        frame = env.simulate(x)
    summary = summarize(env, frame)
    expected = []
    for b in ["1", "2", "3", "4"]:
        flow = frame[f"flow O{b}"].to_numpy()
        assert summary[f"peak flow O{b} (cfs)"] == flow.max()
        volume = _loop_volume(frame, flow, 4.0) * FT3
        assert summary[f"volume above 4 cfs at O{b} (m3)"] == pytest.approx(volume, rel=1e-5, abs=1e-9)
        assert summary[f"flooding at {b} (m3)"] == pytest.approx(_loop_volume(frame, frame[f"flooding {b}"]) * FT3,
                                                                rel=1e-5, abs=1e-9)
        expected.append(volume)
    assert max(expected) > 10.0  # O2 exceeds 4 cfs under this decision
    assert summary[TOTAL_ABOVE] == pytest.approx(sum(expected), rel=1e-5)
    assert list(summary.index[:4]) == ["performance (lower is better)", "peak flow O1 (cfs)",
                                       "volume above 4 cfs at O1 (m3)", "flooding at 1 (m3)"]
    assert summary.index[-1] == TOTAL_ABOVE and summary.index.is_unique
    assert summary.dtype == np.float64


def test_load_above_the_threshold_and_flooding_of_epsilon():
    rng = np.random.default_rng(5)
    n = 400
    seconds = rng.uniform(1.0, 30.0, n)  # SWMM's variable steps
    columns = {"TSS 001": rng.uniform(0, 150, n), "flow 001": rng.uniform(0, 400, n)}
    columns |= {f"flooding {node}": np.zeros(n) for node in FLOODING_NODES}
    columns["flooding 022"] = np.where(rng.random(n) < 0.2, rng.uniform(0, 3, n), 0.0)
    env = Epsilon(max_workers=0)  # its network and objective; no simulation
    summary = summarize(env, _frame(columns, seconds, 123.0))
    load = [c * q * 28.3168 / 1e6 for c, q in zip(columns["TSS 001"], columns["flow 001"])]
    frame = _frame(columns, seconds, 123.0)
    assert summary["performance (lower is better)"] == 123.0
    assert summary["peak load at 001 (kg/s)"] == pytest.approx(max(load), rel=1e-12)
    expected = _loop_volume(frame, load, 1.075)
    assert expected > 0
    assert summary["load above 1.075 kg/s at 001 (kg)"] == pytest.approx(expected, rel=1e-12)
    assert summary["flooding at 022 (m3)"] == pytest.approx(_loop_volume(frame, columns["flooding 022"]) * FT3,
                                                           rel=1e-5)
    assert summary["flooding at 004 (m3)"] == 0.0
    assert TOTAL_ABOVE not in summary.index  # no flow threshold in epsilon's objective


def test_terms_inside_exp_and_per_inflow_are_summarized():
    n = 50
    seconds = np.full(n, 60.0)
    flow = np.linspace(0.0, 2.0, n)
    columns = {"flooding P1": np.zeros(n), "inflow P1": np.ones(n), "flow 1": flow, "depth P1": np.ones(n)}
    env = UncertainTheta(n_storms=2, max_workers=0)  # storm files are written on use only
    summary = summarize(env, _frame(columns, seconds, 1.5))
    frame = _frame(columns, seconds, 1.5)
    assert list(summary.index) == ["performance (lower is better)", "flooding at P1 (m3)", "peak flow 1 (cms)",
                                   "volume above 1 cms at 1 (m3)", TOTAL_ABOVE]
    assert summary["volume above 1 cms at 1 (m3)"] == pytest.approx(_loop_volume(frame, flow, 1.0), rel=1e-12)
    assert summary["peak flow 1 (cms)"] == 2.0
    env.close()


def test_time_weighted_terms_are_summarized_as_their_per_step_twins():
    n = 60
    rng = np.random.default_rng(8)
    seconds = rng.uniform(5.0, 30.0, n)
    columns = {"flow W1": rng.uniform(-0.5, 3.0, n), "flooding J1": np.where(rng.random(n) < 0.3, 1.0, 0.0),
               "clock": np.cumsum(seconds)}
    timed = SWMMEnv("pystorms:alpha", ["Or1"], VolumeExceedance("W1", 0.0) + FloodedVolume("J1"), max_workers=0)
    per_step = SWMMEnv("pystorms:alpha", ["Or1"], FlowExceedance("W1", 0.0) + Flooding("J1"), max_workers=0)
    frame = _frame(columns, seconds, 2.0)
    summary = summarize(timed, frame)
    assert summary.equals(summarize(per_step, frame))
    assert list(summary.index) == ["performance (lower is better)", "peak flow W1 (cfs)",
                                   "volume above 0 cfs at W1 (m3)", "flooding at J1 (m3)", TOTAL_ABOVE]
    assert summary["volume above 0 cfs at W1 (m3)"] == pytest.approx(_loop_volume(frame, columns["flow W1"]) * FT3,
                                                                    rel=1e-5)
