"""``export_inp``: the exported ``.inp`` run by SWMM alone (``swmm.toolkit.solver``, no stormbo code in
the loop) against stormbo's own run of the decision (``run(Task(...))``), per routing step."""

import datetime
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from swmm.toolkit import shared_enum as se
from swmm.toolkit import solver

from stormbo.control import DepthRule, Policy, Schedule
from stormbo.engine.export import export_inp
from stormbo.engine.inp import read_network, resolve_inp, set_end, set_option
from stormbo.engine.policy import Static
from stormbo.engine.run import Task, run
from stormbo.objectives import FinalDepth, FloodedVolume, Flooding, FlowExceedance, Reading

TAG = "; written by stormbo"


def swmm_alone(inp, links=(), nodes=()):
    """SWMM running ``inp`` by itself: ``{"flow L", "depth N", "flooding N": ..., "clock": whole seconds}``
    after every step (the last one included)."""
    names = [f"flow {x}" for x in links] + [f"{q} {x}" for x in nodes for q in ("depth", "flooding")]
    out = {k: [] for k in names + ["clock"]}
    with tempfile.TemporaryDirectory() as tmp:
        solver.swmm_open(str(inp), os.path.join(tmp, "r.rpt"), os.path.join(tmp, "r.out"))
        solver.swmm_start(0)
        start = datetime.datetime(*solver.simulation_get_datetime(se.TimeProperty.START_DATE))
        link, node = se.ObjectType.LINK, se.ObjectType.NODE
        reads = [(solver.link_get_result, solver.project_get_index(link, x), se.LinkResult.FLOW) for x in links]
        reads += [(solver.node_get_result, solver.project_get_index(node, x), q) for x in nodes
                  for q in (se.NodeResult.DEPTH, se.NodeResult.FLOOD)]
        while True:
            t = solver.swmm_step()
            for name, (get, i, quantity) in zip(names, reads):
                out[name].append(get(i, quantity))
            now = datetime.datetime(*solver.simulation_get_current_datetime())
            out["clock"].append((now - start).total_seconds())
            if t <= 0.0:
                break
        solver.swmm_end()
        solver.swmm_close()
    return {k: np.array(v) for k, v in out.items()}


def stormbo_run(inp, links=(), nodes=(), extra=(), **task):
    """stormbo's run of the decision: the same readings, ``extra`` ones, and ``"target L"`` (a policy's settings)."""
    reads = [Reading("link", x, "flow") for x in links] + [Reading("node", x, q) for x in nodes
                                                          for q in ("depth", "flooding")] + list(extra)
    result = run(Task(str(inp), record=tuple(reads), **task))
    return {r.label: result.series[r] for r in reads} | {k: v for k, v in result.series.items() if isinstance(k, str)}


def network(name):
    net = read_network(resolve_inp(f"pystorms:{name}"))
    return resolve_inp(f"pystorms:{name}"), list(net.links), list(net.nodes)


def assert_same(ours, swmm, rel=0.0):
    """Every series of ``swmm`` equal to ``ours`` (within ``rel`` of its largest magnitude)."""
    for key, value in swmm.items():
        if key == "clock":
            continue
        assert value.shape == ours[key].shape, key
        scale = max(np.abs(ours[key]).max(), 1e-300)
        assert np.abs(value - ours[key]).max() <= rel * scale, (key, np.abs(value - ours[key]).max() / scale)


def copy_with(tmp_path, name, edit, hours=None):
    """A copy of pystorms' ``name`` with ``edit(lines)`` applied (and cut to ``hours``)."""
    lines = edit(Path(resolve_inp(f"pystorms:{name}")).read_text().splitlines())
    path = tmp_path / f"{name}.inp"
    path.write_text("\n".join(set_end(lines, hours * 60) if hours else lines) + "\n")
    return path


@pytest.mark.parametrize("name, settings", [("theta", {"1": 0.3, "2": 0.7}),
                                            ("alpha", {"Or1": 0.2, "W2": 0.6, "Or3": 0.0, "W5": 1.0, "W1": 0.05})])
def test_held_settings_are_bit_identical(tmp_path, name, settings):
    inp, links, nodes = network(name)
    out = export_inp(inp, tmp_path / "held.inp", settings)
    assert_same(stormbo_run(inp, links, nodes, settings=settings), swmm_alone(out, links, nodes))
    assert ("THEN ORIFICE Or1 SETTING = 0.2" if name == "alpha" else "THEN ORIFICE 1 SETTING = 0.3") in out.read_text()


def test_gamma_objective_by_numpy_equals_stormbo_value(tmp_path):
    """gamma's objective (the paper's) computed by numpy from SWMM alone is the value stormbo reports."""
    inp, _, _ = network("gamma")
    basins = ["1", "2", "3", "4"]
    objective = sum(FlowExceedance(f"O{b}", 4.0) + Flooding(b, weight=1e4) + FinalDepth(b, above=0.1, weight=1e3)
                    for b in basins)
    x = [0.3, 0.05, 0.6, 0.2]
    fixed = {f"O{i}": 1.0 for i in range(5, 12)}
    value = run(Task(inp, settings=fixed, objective=objective, policy=Static([f"O{b}" for b in basins]),
                     params=tuple(x))).value
    out = export_inp(inp, tmp_path / "gamma.inp", fixed, policy=Static([f"O{b}" for b in basins]), params=x)
    swmm = swmm_alone(out, [f"O{b}" for b in basins], basins)
    ours = sum(float(np.sum(np.maximum(swmm[f"flow O{b}"] - 4.0, 0.0))) for b in basins)
    ours += 1e4 * sum(float(np.sum(swmm[f"flooding {b}"])) for b in basins)
    ours += 1e3 * sum(d for d in (swmm[f"depth {b}"][-1] for b in basins) if d > 0.1)
    assert value > 1e3 and abs(ours - value) <= 1e-12 * value


@pytest.mark.parametrize("windows", [312, 5])
def test_schedule_is_bit_identical(tmp_path, windows):
    """312 windows: one per control step, their starts within the storm's fractional steps (stormbo's
    clock rounds to the second: the rules switch 0.5 s early); 5: starts between control steps."""
    inp, links, nodes = network("theta")
    policy = Schedule(["1", "2"], windows=windows)
    x = np.random.default_rng(windows).random(policy.n_params).round(3).tolist()
    out = export_inp(inp, tmp_path / "schedule.inp", policy=policy, params=x)
    ours = stormbo_run(inp, links, nodes, policy=policy, params=tuple(x))
    assert len(np.unique(ours["target 1"])) == len(set(x[0::2]))  # every window applied
    ends, starts = ours["elapsed"] * 86400.0, np.arange(1, windows) * 900.0
    early = (ends[:, None] >= starts - 0.5) & (ends[:, None] < starts)  # stormbo's clock reads the start already
    assert early.any() or windows == 5
    assert_same(ours, swmm_alone(out, links, nodes))


def test_schedule_at_midnight_is_bit_identical(tmp_path):
    """theta starting at 16:30, a window starting at midnight (7.5 h), a routing step ending 0.38 s
    before: SWMM's clock stays at 23:59:59 (decodeTime clips the rounding), so stormbo switches a step later."""
    inp = copy_with(tmp_path, "theta", lambda lines: [("START_TIME 16:30:00" if x.startswith("START_TIME") else x)
                                                      for x in lines], hours=15)
    links, nodes = list(read_network(inp).links), list(read_network(inp).nodes)
    policy, x = Schedule(["1", "2"], windows=2), [0.2, 0.9, 1.0, 0.1]
    out = export_inp(inp, tmp_path / "midnight.inp", policy=policy, params=x)
    swmm = swmm_alone(out, links, nodes)
    ours = stormbo_run(inp, links, nodes, policy=policy, params=tuple(x))
    ends = ours["elapsed"] * 86400.0
    assert np.any((ends > 27000 - 0.5) & (ends < 27000))  # the case is exercised
    assert_same(ours, swmm)


DEPTH_CASES = [("theta", [0.83, 0.2, 0.11, 0.12, 0.87, 0.29], 900.0), ("theta", [0.9, 0.1, 0.3, 0.2, 1.0, 0.2], 300.0),
               ("theta", [0.2, 0.8, 0.3, 0.6, 0.1, 0.25], 600.0)]


@pytest.mark.parametrize("name, x, step", DEPTH_CASES + [("midnight", DEPTH_CASES[0][1], 900.0)])
def test_depth_rule_within_1e_12(tmp_path, name, x, step):
    """Not bit-identical: odd control periods write each setting one ulp away (the rules' memory).
    Measured: per-step flows, depths and flooding within 2.1e-13 relative (2.02e-13 at most in these four;
    theta's outflow within 9.2e-14 over 20 random decisions without a 0 setting).
    "midnight": theta from 17:45, a control step at midnight (6.25 h), stormbo acting there a step later."""
    inp = resolve_inp("pystorms:theta") if name == "theta" else copy_with(
        tmp_path, "theta", lambda lines: [("START_TIME 17:45:00" if s.startswith("START_TIME") else s) for s in lines],
        hours=12.5)
    links, nodes = list(read_network(inp).links), list(read_network(inp).nodes)
    policy = DepthRule(["1", "2"], sensors=["P1", "P2"])
    out = export_inp(inp, tmp_path / "depth.inp", policy=policy, params=x, control_step=step)
    ours = stormbo_run(inp, links, nodes, policy=policy, params=tuple(x), control_step=step)
    assert sum(np.count_nonzero(np.diff(ours[f"target {c}"])) for c in "12") >= 2  # the rule switches
    assert_same(ours, swmm_alone(out, links, nodes), rel=1e-12)


def test_depth_rule_with_a_closed_setting_measured_bound(tmp_path):
    """A setting 0 cannot be moved one ulp without opening the valve: odd periods write 5e-324,
    which SWMM counts as open. Measured on theta (20 random decisions with a 0): 19 within 1e-12
    of theta's objective, this one 1.976e-3 (its flows differ from 2.5 h on, its routing steps from 3.8 h)."""
    inp, _, _ = network("theta")
    policy, x = DepthRule(["1", "2"], sensors=["P1", "P2"]), [0.37, 0.15, 0.46, 0.0, 0.66, 0.25]
    objective = FlowExceedance("8", threshold=0.5, weight=10.0)
    value = run(Task(inp, objective=objective, policy=policy, params=tuple(x))).value
    flow = swmm_alone(export_inp(inp, tmp_path / "closed.inp", policy=policy, params=x), ["8"])["flow 8"]
    ours = 10.0 * float(np.sum(np.maximum(flow - 0.5, 0.0)))
    assert 1e-4 < abs(ours - value) / value < 2.5e-3


@pytest.fixture(scope="module")
def beta_5h(tmp_path_factory):
    """pystorms' beta (P0: start-up 1 ft, shut-off 0.5 ft) cut to 5 h, THREADS 1: P0 switches from 3 h on."""
    return copy_with(tmp_path_factory.mktemp("beta"), "beta", lambda lines: set_option(lines, "THREADS", "1"), hours=5)


@pytest.mark.parametrize("task", [dict(settings={"P0": 0.5, "R2": 0.3, "W0": 0.6}, reapply=True),
                                  dict(settings={"P0": 0.5, "R2": 0.3, "W0": 0.6}, reapply=False),
                                  dict(policy=Schedule(["P0", "R2"], windows=4), reapply=True,
                                       params=(0.5, 0.2, 0.0, 0.9, 1.0, 0.5, 0.3, 0.3))], ids=["reapply", "once", "schedule"])
def test_pump_switched_by_swmm_is_bit_identical(tmp_path, beta_5h, task):
    """reapply: SWMM's switch within every step, after stormbo's setting, as a rule at every step
    (off below 0.5 ft at a setting > 0, on above 1 ft at 0); without: the setting at the first step only."""
    links, nodes = ["P0", "R2", "W0", "C0", "C5"], ["J56", "J55"]
    out = export_inp(beta_5h, tmp_path / "beta.inp", **task)
    ours = stormbo_run(beta_5h, links, nodes, [Reading("link", "P0", "setting")], **task)
    assert np.count_nonzero(np.diff(ours.pop("setting P0"))) >= 1  # SWMM switched P0
    assert_same(ours, swmm_alone(out, links, nodes))


@pytest.mark.parametrize("reapply", [True, False])
def test_the_file_rules_are_kept_and_win(tmp_path, reapply):
    """A rule of the file (at priority -1) opens valve 1 while P1 is deeper than 0.3 m; theirs first, ours after."""
    rule = ["RULE OPEN1", "IF NODE P1 DEPTH > 0.3", "THEN ORIFICE 1 SETTING = 1", "PRIORITY -1"]
    inp = copy_with(tmp_path, "theta", lambda lines: lines + ["[CONTROLS]", *rule])
    links, nodes = list(read_network(inp).links), list(read_network(inp).nodes)
    out = export_inp(inp, tmp_path / "rules.inp", {"1": 0.1, "2": 0.4}, reapply=reapply)
    text = out.read_text()
    assert text.index("RULE OPEN1") < text.index("RULE STORMBO_1") and "PRIORITY -1.0" in text
    ours = stormbo_run(inp, links, nodes, settings={"1": 0.1, "2": 0.4}, reapply=reapply)
    plain = stormbo_run(resolve_inp("pystorms:theta"), ["1"], settings={"1": 0.1})["flow 1"].max()
    assert ours["flow 1"].max() > 2 * plain > 0  # the file's rule fired
    assert_same(ours, swmm_alone(out, links, nodes))


def test_close_time_is_zeroed(tmp_path):
    """stormbo's setting takes effect at once; a rule's would take CloseTime (0.5 h) to move the orifice."""
    inp = copy_with(tmp_path, "theta", lambda lines: [s.replace("NO       0 ", "NO       0.5 ") if s.startswith("1 ")
                                                      else s for s in lines])
    links, nodes = list(read_network(inp).links), list(read_network(inp).nodes)
    out = export_inp(inp, tmp_path / "close.inp", {"1": 0.2})
    assert "CloseTime 0" in out.read_text()
    assert_same(stormbo_run(inp, links, nodes, settings={"1": 0.2}), swmm_alone(out, links, nodes))


def test_every_added_line_is_commented(tmp_path, beta_5h):
    exports = [export_inp(beta_5h, tmp_path / "b.inp", {"R2": 0.5}, policy=Schedule(["P0"], windows=2),
                          params=[0.3, 0.0], reapply=True),
               export_inp("pystorms:theta", tmp_path / "t.inp", {}, policy=DepthRule(["1", "2"], ["P1", "P2"]),
                          params=[0.1, 0.9, 0.5, 0.0, 1.0, 0.3])]
    for out, source in zip(exports, [beta_5h, resolve_inp("pystorms:theta")]):
        original = set(Path(source).read_text().splitlines())
        added = [line for line in out.read_text().splitlines() if line not in original]
        headed = [b for a, b in zip(added, added[1:]) if b == "[CONTROLS]" and TAG in a]  # a section of its own
        assert len(added) > 10 and [x for x in added if TAG not in x] == headed


class Threshold(Policy):
    def __init__(self):
        self.controls, self.observe, self.n_params = ("1",), (("node", "P1", "depth"),), 1

    def act(self, params, t, state):
        return [1.0 if state[0] > params[0] else 0.2]


class MySchedule(Schedule):
    pass


def test_what_the_rules_cannot_express_is_refused(tmp_path, beta_5h):
    theta = resolve_inp("pystorms:theta")
    copy = tmp_path / "theta.inp"
    copy.write_text(Path(theta).read_text())
    with pytest.raises(ValueError, match="writes a copy"):
        export_inp(copy, copy, {"1": 0.5})
    with pytest.raises(ValueError, match="writes a copy"):
        export_inp("pystorms:theta", theta, {"1": 0.5})
    for policy in (Threshold(), MySchedule(["1"], windows=2)):
        with pytest.raises(TypeError, match=f"cannot express policy {policy.name}: only settings held, a Schedule"):
            export_inp(theta, tmp_path / "x.inp", policy=policy, params=[0.5] * policy.n_params)
    refused = [(theta, dict(settings={"8": 0.5}), "conduit"), (theta, dict(settings={"O9": 0.5}), "not in the network"),
               (theta, dict(policy=Schedule(["1"], windows=2), params=[0.5]), "takes 2 params"),
               (theta, dict(policy=DepthRule(["1"], ["P1"]), params=[0.1, 0.9, 0.5], control_step=30.0), "ROUTING_STEP"),
               (theta, dict(policy=DepthRule(["1"], ["P1J"]), params=[0.1, 0.9, 0.5]), "sensor 'P1J'"),
               ("pystorms:zeta", dict(policy=Schedule(["V1"], windows=2), params=[0.5, 0.1]), "RULE_STEP"),
               (beta_5h, dict(policy=Schedule(["P0"], windows=2), params=[0.5, 0.1]), "start-up/shut-off"),
               (beta_5h, dict(policy=DepthRule(["P0"], ["J56"]), params=[0.1, 0.9, 0.5], reapply=True), "DepthRule")]
    for inp, task, match in refused:
        with pytest.raises(ValueError, match=match):
            export_inp(inp, tmp_path / "x.inp", **task)


def test_whole_beta_equals_pystorms(pystorms_oracle, tmp_path):
    """The whole of beta (24 h, P0 switched by SWMM, pystorms' loop setting the decision before every
    step): its exported file, run by SWMM alone, floods what pystorms' own run floods (gallons, pystorms' dt)."""
    x = np.random.default_rng(23).random(3)
    inp = copy_with(tmp_path, "beta", lambda lines: set_option(lines, "THREADS", "1"))
    settings = dict(zip(["R2", "P0", "W0"], x.tolist()))
    nodes = ["J4", "J8", "J13", "J33", "J53", "J54", "J64", "J65", "J98", "J102", "J145", "J146"]
    swmm = swmm_alone(export_inp(inp, tmp_path / "beta-out.inp", settings, reapply=True), nodes=nodes)
    dt = np.diff(swmm["clock"], prepend=0.0)
    dt[1] = swmm["clock"][1]
    ours = 7.48 * sum(float(np.sum(dt * swmm[f"flooding {n}"])) for n in nodes)
    value = run(Task(str(inp), settings, objective=sum(FloodedVolume(n, weight=7.48, timing="pystorms") for n in nodes),
                     reapply=True)).value
    assert ours > 1e4 and ours == pytest.approx(value, rel=1e-12, abs=0.0)
    assert ours == pytest.approx(pystorms_oracle("beta", x, inp), rel=1e-9, abs=0.0)
