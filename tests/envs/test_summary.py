import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from swmm.toolkit import shared_enum

from stormbo.engine.inp import resolve_inp
from stormbo.engine.readings import swmm as _swmm
from stormbo.engine.run import _LOCK
from stormbo.envs import SWMMEnv
from stormbo.envs.summary import PERFORMANCE, above_label, summarize
from stormbo.objectives import FloodedVolume, Flooding, FlowExceedance, SystemFlooding, VolumeExceedance
from stormbo.scenarios import Epsilon, Gamma, Theta, UncertainTheta
from stormbo.scenarios.epsilon import FLOODING_NODES

THETA = resolve_inp("pystorms:theta")
M3 = above_label("m3")
FT3 = above_label("ft3")


def performance(summary):
    (label,) = [k for k in summary.index if k.startswith(PERFORMANCE)]
    return summary[label]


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
    """Volume above ``threshold``, one step at a time: the value after a step times its length,
    by SWMM's clock (seconds since the start) when the frame has it, else by its index."""
    total, values = 0.0, list(values)
    if "clock" in frame:
        clock = [0.0] + list(frame["clock"])
        for k in range(len(values)):
            total += max(float(values[k]) - threshold, 0.0) * (clock[k + 1] - clock[k])
        return total
    times = list(frame.index)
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
        assert performance(closed) == env([0.0, 0.0]).item()
        assert "performance (penalty; lower is better)" in closed.index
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
    assert summary[M3] == summary["volume above 0 cms at 8 (m3)"]
    assert summary["outfall volume at O (m3)"] == pytest.approx(outflow, rel=1e-6)  # theta's one outfall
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
        volume = _loop_volume(frame, flow, 4.0)  # ft3: gamma is in CFS
        assert summary[f"volume above 4 cfs at O{b} (ft3)"] == pytest.approx(volume, rel=1e-12, abs=1e-9)
        assert summary[f"flooding at {b} (ft3)"] == pytest.approx(_loop_volume(frame, frame[f"flooding {b}"]),
                                                                 rel=1e-12, abs=1e-9)
        assert summary[f"final depth at {b} (ft)"] == pytest.approx(summary[f"term FinalDepth {b} (ft x 1000)"] / 1e3,
                                                                   rel=1e-12)
        expected.append(volume)
    assert max(expected) > 10.0  # O2 exceeds 4 cfs under this decision
    assert summary[FT3] == pytest.approx(sum(expected), rel=1e-12)
    names = env.term_names
    assert list(summary.index[:1 + len(names) + 4]) == [
        "performance (penalty; lower is better)", *[f"term {n} ({'ft x 1000' if 'Final' in n else 'penalty'})"
                                                    for n in names],
        "peak flow O1 (cfs)", "volume above 4 cfs at O1 (ft3)", "flooding at 1 (ft3)", "final depth at 1 (ft)"]
    terms = summary[summary.index.str.startswith("term ")]
    assert terms.sum() == pytest.approx(performance(summary), rel=1e-12)  # the terms add up to the performance
    assert summary.index[-2:].tolist() == ["continuity error, runoff (%)", "continuity error, flow routing (%)"]
    assert summary.index.is_unique and summary.dtype == np.float64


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
    assert performance(summary) == 123.0
    assert summary["peak load at 001 (kg/s)"] == pytest.approx(max(load), rel=1e-12)
    expected = _loop_volume(frame, load, 1.075)
    assert expected > 0
    assert summary["load above 1.075 kg/s at 001 (kg)"] == pytest.approx(expected, rel=1e-12)
    assert summary["flooding at 022 (ft3)"] == pytest.approx(_loop_volume(frame, columns["flooding 022"]),
                                                            rel=1e-12)
    assert summary["flooding at 004 (ft3)"] == 0.0
    assert FT3 not in summary.index  # no flow threshold in epsilon's objective


def test_terms_inside_exp_and_per_inflow_are_summarized():
    n = 50
    seconds = np.full(n, 60.0)
    flow = np.linspace(0.0, 2.0, n)
    columns = {"flooding P1": np.zeros(n), "inflow P1": np.ones(n), "flow 1": flow, "depth P1": np.ones(n)}
    env = UncertainTheta(n_storms=2, max_workers=0)  # storm files are written on use only
    summary = summarize(env, _frame(columns, seconds, 1.5))
    frame = _frame(columns, seconds, 1.5)
    assert [k for k in summary.index if not k.startswith(("term ", PERFORMANCE))] == [
        "flooding at P1 (m3)", "peak flow 1 (cms)", "volume above 1 cms at 1 (m3)", "inflow volume at P1 (m3)", M3]
    assert summary["inflow volume at P1 (m3)"] == pytest.approx(_loop_volume(frame, columns["inflow P1"]), rel=1e-12)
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
    measured = ~summary.index.str.startswith(("term ", PERFORMANCE))
    assert summary[measured].equals(summarize(per_step, frame)[measured])
    assert list(summary.index) == ["performance (ft3; lower is better)", "term VolumeExceedance W1 (ft3)",
                                   "term FloodedVolume J1 (ft3)", "peak flow W1 (cfs)",
                                   "volume above 0 cfs at W1 (ft3)", "flooding at J1 (ft3)", FT3]
    assert summary["volume above 0 cfs at W1 (ft3)"] == pytest.approx(_loop_volume(frame, columns["flow W1"]),
                                                                     rel=1e-12)


def _in_units(inp, units, tmp_path):
    """A copy of ``inp`` with ``FLOW_UNITS`` changed within its system: the same physics (runoff
    and hydraulics are computed in the system's units), flows reported in another unit."""
    from stormbo.engine.inp import set_option

    path = tmp_path / f"{units}.inp"
    lines = Path(resolve_inp(inp)).read_text().splitlines()
    path.write_text("\n".join(set_option(lines, "FLOW_UNITS", units)) + "\n")
    return str(path)


CREEK = {"CFS": "examples/creek.inp", "MGD": "tests/data/creek_mgd.inp"}  # the same network (its pump curve in MGD)


@pytest.mark.parametrize("inp, links, units, rtol", [("pystorms:theta", ["1", "2"], ["CMS", "LPS", "MLD"], 1e-5),
                                                     ("creek", ["O1", "O2"], ["CFS", "MGD"], 1e-3)])
def test_a_volume_is_the_same_in_every_flow_unit_of_a_system(inp, links, units, rtol, tmp_path):
    # The oracle is SWMM's own node statistics and the physics of the unchanged network: the
    # flows differ by SWMM's factors, the volumes (ft3 or m3) must not (creek: within the
    # rounding of its pump curve, written in each unit).
    link = "8" if "theta" in inp else "W2"
    objective = VolumeExceedance(link, 0.0) + SystemFlooding()
    values, summaries = {}, {}
    root = Path(__file__).parents[2]
    for u in units:
        path = str(root / CREEK[u]) if inp == "creek" else _in_units(inp, u, tmp_path)
        with SWMMEnv(path, links, objective, max_workers=0) as env:
            values[u] = env.terms([0.5] * len(links))[0]
            summaries[u] = env.summary([0.5] * len(links))
            flooded, peaks, outflow = _swmm_statistics(env.inp, dict(zip(links, [0.5] * len(links))),
                                                       list(env.network.nodes), [link], str(tmp_path))
        assert values[u][1] == pytest.approx(sum(flooded.values()), rel=1e-12)  # the model's volume unit
        assert summaries[u][f"term SystemFlooding ({env.network.volume_unit})"] == values[u][1]
        vol = env.network.volume_unit
        assert summaries[u][f"peak flow {link} ({u.lower()})"] == peaks[link]
        assert summaries[u][f"flooding, all nodes ({vol})"] == pytest.approx(sum(flooded.values()), rel=1e-12)
    first = units[0]
    assert values[first][0] > 1e3 and (values[first][1] > 1e3 or "theta" in inp)
    for u in units[1:]:
        np.testing.assert_allclose(values[u], values[first], rtol=rtol)
        assert performance(summaries[u]) == pytest.approx(performance(summaries[first]), rel=rtol)


def test_flooding_outside_the_objective_is_swmms_flooding_at_the_other_nodes(tmp_path):
    x = [0.34, 1.0, 0.21, 0.2]
    with Gamma(max_workers=0) as env:
        summary = env.summary(x)
        report = env.report(x)
    flooded, _, _ = _swmm_statistics(resolve_inp("pystorms:gamma"), env.fixed | dict(zip(env.controls, x)),
                                     list(env.network.nodes), [], str(tmp_path))
    outside = {n: v for n, v in flooded.items() if v > 0 and n not in {"1", "2", "3", "4"}}
    assert sum(outside.values()) > 1e4  # gamma's objective names its four basins; junctions downstream flood
    assert report["flooding_outside"] == pytest.approx(outside, rel=1e-12)
    assert summary["flooding outside the objective (ft3)"] == pytest.approx(sum(outside.values()), rel=1e-12)
    assert summary["flooding, all nodes (ft3)"] == pytest.approx(sum(flooded.values()), rel=1e-12)
    for node, volume in outside.items():
        assert summary[f"flooding at {node} (ft3)"] == pytest.approx(volume, rel=1e-12)
    charged = SWMMEnv("pystorms:gamma", env.controls, env.objective + SystemFlooding(), fixed=env.fixed,
                      max_workers=0)
    with charged:
        assert charged.summary(x)["flooding outside the objective (ft3)"] == 0.0


#: The report's volume units in ft3 or m3: SWMM's report turns ft3 into gallons at 7.48 a cubic foot
#: (not the exact 7.4805), litres at 1000 a cubic metre.
REPORT_VOLUME = {"10^6 gal": 1e6 / 7.48, "10^6 ltr": 1e3}


def _report_table(text, title, first_column):
    """``{id: [numbers]}`` of a table of SWMM's report, and its volume unit (None if it has none)."""
    lines = text[text.index(title):].splitlines()
    start = next(i for i, line in enumerate(lines)
                 if line.strip().startswith(first_column) and lines[i + 1].strip().startswith("---"))
    rows, units = {}, next((u for u in REPORT_VOLUME if u in lines[start]), None)
    for line in lines[start + 2:]:
        words = line.split()
        if not words or words[0].startswith("---"):
            break
        rows[words[0]] = [float(w) for w in words[1:] if w.replace(".", "", 1).lstrip("-").isdigit()]
    return rows, units


@pytest.mark.parametrize("path", ["examples/creek.inp", "tests/data/creek_mgd.inp", "tests/data/creek_si.inp"])
def test_summary_equals_swmms_report_on_a_cfs_an_mgd_and_an_si_model(path, tmp_path, capfd):
    from swmm.toolkit import solver

    inp = str(Path(__file__).parents[2] / path)
    solver.swmm_run(inp, str(tmp_path / "r.rpt"), str(tmp_path / "r.out"))  # SWMM alone, the controls as written
    capfd.readouterr()  # swmm_run's progress lines
    text = (tmp_path / "r.rpt").read_text()
    with SWMMEnv(inp, ["O1", "O2"], FlowExceedance("W2", 0.0) + Flooding("J5"), max_workers=0) as env:
        summary = env.summary()
    q, vol = env.network.flow_units.lower(), env.network.volume_unit
    floods, unit = _report_table(text, "Node Flooding Summary", "Node")
    per = REPORT_VOLUME[unit]
    half = 0.0005 * per  # the report's last digit
    assert summary[f"flooding at J5 ({vol})"] == pytest.approx(floods["J5"][-2] * per, abs=half)  # Total Flood Volume
    assert summary[f"flooding, all nodes ({vol})"] == pytest.approx(sum(v[-2] for v in floods.values()) * per,
                                                                   abs=half * len(floods))
    assert summary[f"flooding at J7 ({vol})"] == pytest.approx(floods["J7"][-2] * per, abs=half)  # outside the objective
    assert summary[f"flooding outside the objective ({vol})"] == summary[f"flooding at J7 ({vol})"] > 0.0
    outfalls, unit = _report_table(text, "Outfall Loading Summary", "Outfall Node")
    for node in ("PLANT", "CREEK"):  # SWMM accumulates outfall volumes its own way (stats.c): 8e-5 apart on creek_si
        assert summary[f"outfall volume at {node} ({vol})"] == pytest.approx(outfalls[node][-1] * per,
                                                                            abs=half, rel=2e-4)
    links, _ = _report_table(text, "Link Flow Summary", "Link")
    assert summary[f"peak flow W2 ({q})"] == pytest.approx(links["W2"][0], abs=0.0005 * max(1.0, links["W2"][0]))
    routing = float(text.split("Flow Routing Continuity")[1].split("Continuity Error (%) .....")[1].split()[0])
    assert summary["continuity error, flow routing (%)"] == pytest.approx(routing, abs=0.0005)
