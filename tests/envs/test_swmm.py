import multiprocessing
import os
import signal
import tempfile
import threading
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import torch

from stormbo.engine import SimulationError
from stormbo.engine.inp import resolve_inp
from stormbo.envs import SWMMEnv
from stormbo.objectives import Flooding, FlowExceedance, FlowVolume, Reading
from stormbo.scenarios import Theta
from tests.oracles import cut
from tests.oracles.hand_loop import TWO_BASINS


@pytest.fixture(scope="module")
def theta():
    with Theta(max_workers=2) as env:
        yield env


def test_call_contract(theta):
    assert theta.dim == 2 and theta.controls == ("1", "2")
    assert theta.bounds.shape == (2, 2) and theta.bounds.dtype == torch.double
    X = torch.tensor([[0.2, 0.9], [1.0, 1.0], [0.5, 0.0]], dtype=torch.double)
    Y = theta(X)
    assert Y.shape == (3, 1) and Y.dtype == torch.double
    assert torch.equal(theta(X), Y)  # same decisions, same values, bit for bit
    assert torch.equal(theta(X[0]), Y[:1])  # a single d-vector is a 1 x d batch
    assert torch.equal(theta(X.numpy()), Y)
    assert torch.equal(theta.evaluate(X.tolist()), Y)
    assert Y[1, 0].item() == theta.uncontrolled()
    seen = {}
    theta.evaluate(X, callback=lambda i, value, seconds: seen.update({i: (value, seconds)}))
    assert sorted(seen) == [0, 1, 2]
    assert [seen[i][0] for i in range(3)] == Y.squeeze(-1).tolist()
    assert all(s > 0 for _, s in seen.values())


@pytest.mark.parametrize(
    "X, message",
    [
        ([[0.5, float("nan")]], r"NaN or inf values in rows \[0\]"),
        ([[0.5, 0.5], [float("inf"), 0.1]], r"NaN or inf values in rows \[1\]"),
        ([[0.5, 1.2]], r"X\[0, 1\] = 1.2 is outside the bounds \[0, 1\] of control '2'"),
        ([[-0.1, 0.2]], r"outside the bounds"),
        ([[0.5, 0.5, 0.5]], r"X has 3 columns but theta has 2 controls"),
        (np.zeros((1, 1, 2)), r"X must be n x d or d, got an array of shape \(1, 1, 2\)"),
        ([["a", "b"]], r"X must be numeric"),
    ],
)
def test_bad_decisions_fail_before_any_simulation(X, message):
    env = Theta()
    with pytest.raises(ValueError, match=message):
        env(X)
    assert env._workers.pool is None  # no worker was started


def test_bad_construction_names_the_problem(tmp_path):
    objective = FlowExceedance("8", 0.5)
    with pytest.raises(FileNotFoundError, match="missing.inp"):
        SWMMEnv(tmp_path / "missing.inp", ["1"], objective)
    theta = resolve_inp("pystorms:theta")
    with pytest.raises(ValueError, match="unknown link 'nope': not in theta.inp"):
        SWMMEnv(theta, ["1", "nope"], objective)
    with pytest.raises(ValueError, match="link '8' is a conduit"):
        SWMMEnv(theta, ["8"], objective)
    with pytest.raises(ValueError, match="unknown node 'P9'"):
        SWMMEnv(theta, ["1"], objective + Flooding("P9"))
    with pytest.raises(ValueError, match="unknown link 'C0'"):
        SWMMEnv(theta, ["1"], FlowExceedance("C0", 1.0))
    with pytest.raises(ValueError, match="unknown pollutant 'TSS'"):
        SWMMEnv(theta, ["1"], objective, record=[Reading("node", "P1", "pollutant", "TSS")])
    with pytest.raises(ValueError, match="unknown node quantity 'speed'"):
        SWMMEnv(theta, ["1"], objective, record=[Reading("node", "P1", "speed")])
    with pytest.raises(ValueError, match="both controlled and fixed"):
        SWMMEnv(theta, ["1"], objective, fixed={"1": 1.0})
    with pytest.raises(TypeError, match="objective must be built"):
        SWMMEnv(theta, ["1"], lambda series: 0.0)


def test_input_a_user_gets_wrong_is_refused_or_read_as_meant():
    theta, objective = resolve_inp("pystorms:theta"), FlowExceedance("8", 0.5)
    one = SWMMEnv(theta, "1", objective)  # one id, not its characters
    assert one.controls == ("1",) and one.dim == 1
    alpha = resolve_inp("pystorms:alpha")
    with pytest.raises(ValueError, match="orifice 'Or2' must be an opening in \\[0, 1\\], got 5.0"):
        SWMMEnv(alpha, ["Or1"], FlowExceedance("W1", 0.0), fixed={"Or2": 5.0})
    with pytest.raises(ValueError, match="orifice 'Or2' must be an opening"):
        SWMMEnv(alpha, ["Or1"], FlowExceedance("W1", 0.0), fixed={"Or2": float("nan")})
    assert SWMMEnv(alpha, ["Or1"], FlowExceedance("W1", 0.0), fixed={"Or2": 0.25}).fixed == {"Or2": 0.25}


@pytest.mark.parametrize("cut", ["truncated", "garbage"])
def test_an_invalid_file_is_named_invalid_with_swmms_code(tmp_path, cut):
    """Not 'unknown link': SWMM's own reading of the file says what is wrong with it."""
    text = Path(resolve_inp("pystorms:theta")).read_text()
    path = tmp_path / f"{cut}.inp"
    path.write_text(text[: len(text) // 3] if cut == "truncated" else "hello\nnot a network\n")
    with pytest.raises(SimulationError, match=f"invalid SWMM input file .*{cut}.inp: ERROR \\d+") as info:
        SWMMEnv(path, ["1"], FlowExceedance("8", 0.5))
    assert info.value.code is not None and f"ERROR {info.value.code}" in str(info.value)


def test_runs_use_one_swmm_thread_unless_told():
    """alpha's file asks for THREADS 4: the runs use a private copy with 1 (the file itself
    untouched), give the same values as the file's own setting, and threads=None keeps it."""
    from stormbo.engine.inp import read_network

    shipped = resolve_inp("pystorms:alpha")
    before = Path(shipped).read_bytes()
    assert read_network(shipped).threads == 4
    objective = FlowExceedance("W1", 0.0) + FlowExceedance("I5", 6.0)
    one = SWMMEnv("pystorms:alpha", ["Or1", "Or3"], objective, max_workers=0)
    own = SWMMEnv("pystorms:alpha", ["Or1", "Or3"], objective, max_workers=0, threads=None)
    assert one.inp == own.inp == own.run_inp == "pystorms:alpha"  # the user's file, as given
    assert read_network(one.run_inp).threads == 1 and one.run_inp != shipped  # the runs' private copy
    x = np.array([[0.3, 0.8]])
    assert one.values(x)[0] == own.values(x)[0]
    assert Path(shipped).read_bytes() == before
    with pytest.raises(ValueError, match="threads must be a positive integer"):
        SWMMEnv("pystorms:alpha", ["Or1"], objective, threads=0)


def test_swmm_error_surfaces_with_code(tmp_path):
    text = Path(resolve_inp("pystorms:theta")).read_text()
    broken = tmp_path / "broken.inp"
    broken.write_text(text.replace("[JUNCTIONS]", "[JUNCTIONS]\nJX  not-a-number  0  0", 1))
    env = SWMMEnv(broken, ["1", "2"], FlowExceedance("8", 0.5), max_workers=1)
    with pytest.raises(SimulationError, match="ERROR 211") as info:
        env([[0.5, 0.5], [0.4, 0.4]])
    assert info.value.code == 211
    assert info.value.settings == {"1": 0.5, "2": 0.5}
    env.close()


def test_killed_worker_is_an_error_and_the_next_call_works():
    env = Theta(max_workers=2)
    env([0.5, 0.5])  # workers up
    X = np.random.default_rng(0).random((200, 2))
    errors, first_done = [], threading.Event()

    def evaluate():
        try:
            env.evaluate(X, callback=lambda i, value, seconds: first_done.set())
        except SimulationError as exc:
            errors.append(exc)

    thread = threading.Thread(target=evaluate)
    thread.start()
    assert first_done.wait(timeout=60)
    victim = next(iter(env._workers.pool._processes))
    os.kill(victim, signal.SIGKILL)
    thread.join(timeout=60)
    assert not thread.is_alive(), "the caller hung on a dead worker"
    assert len(errors) == 1 and "worker process died" in str(errors[0])
    assert 0 < len(errors[0].completed) < len(X)  # finished rows are kept on the error
    assert env([0.5, 0.5]).shape == (1, 1)  # a new pool serves the next call
    env.close()


def test_any_executor_and_any_pool_size_give_identical_results(theta):
    X = np.random.default_rng(1).random((6, 2))
    expected = theta(X)
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        assert torch.equal(theta.evaluate(X, executor=pool), expected)
    with Theta(max_workers=1) as single:
        assert torch.equal(single(X), expected)
    inline = Theta(max_workers=0)  # in this process: no worker at all
    before = multiprocessing.active_children()
    assert torch.equal(inline(X), expected)
    assert multiprocessing.active_children() == before and inline._workers.pool is None
    with pytest.raises(ValueError, match="max_workers must be a non-negative integer"):
        Theta(max_workers=-1)


def test_no_temp_files_left_after_20_evaluations(tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    with Theta(max_workers=2) as env:  # its workers start with TMPDIR set
        assert env._workers.executor().submit(tempfile.gettempdir).result() == str(tmp_path)
        env(np.random.default_rng(2).random((20, 2)))  # ten runs in each worker
        assert env.evaluate(np.full((1, 2), 0.5)).shape == (1, 1)
    assert list(tmp_path.iterdir()) == []


def test_simulate_returns_the_series_of_the_objective(theta):
    x = [0.3, 0.8]
    frame = theta.simulate(x)
    assert {"flow 8", "flooding P1", "flooding P2", "depth P1", "depth P2"} <= set(frame.columns)
    assert frame.index.is_monotonic_increasing and frame.index.is_unique
    assert frame.attrs["performance"] == theta(x).item()
    assert frame.attrs["steps"] == len(frame) + 1  # the last step routes nothing
    assert frame["depth P1"].max() > 0
    # the frame holds every routed step: with the last one repeated, the objective is the env's
    series = {r: np.append(frame[r.label].to_numpy(), frame[r.label].iloc[-1]) for r in theta.objective.readings}
    assert theta.objective.value(series) == frame.attrs["performance"]
    assert theta.simulate().attrs["performance"] == theta.uncontrolled()


# --- settings SWMM would override; SWMM's report --------------------------------------------

FIRST_HOUR_RULE = "\n[CONTROLS]\nRULE FIRST_HOUR\nIF SIMULATION TIME < 1\nTHEN ORIFICE 1 SETTING = 0.5\n"


def _theta_hand_loop(inp, settings, reapply):
    """Theta's objective by a plain loop on the engine (not stormbo's run): the settings set
    after swmm_start and, if ``reapply``, again before every swmm_step (pystorms' loop)."""
    from swmm.toolkit import shared_enum, solver

    link, node = shared_enum.ObjectType.LINK.value, shared_enum.ObjectType.NODE.value
    with tempfile.TemporaryDirectory() as tmp:
        solver.swmm_open(str(inp), os.path.join(tmp, "r.rpt"), os.path.join(tmp, "r.out"))
        solver.swmm_start(0)
        targets = {solver.project_get_index(link, k): v for k, v in settings.items()}
        out = solver.project_get_index(link, "8")
        basins = [solver.project_get_index(node, n) for n in ("P1", "P2")]
        for i, v in targets.items():
            solver.link_set_target_setting(i, v)
        total, t = 0.0, 1.0
        while t > 0.0:
            if reapply:
                for i, v in targets.items():
                    solver.link_set_target_setting(i, v)
            t = solver.swmm_step()
            total += 10.0 * max(solver.link_get_result(out, shared_enum.LinkResult.FLOW) - 0.5, 0.0)
            total += sum(1e6 for b in basins if solver.node_get_result(b, shared_enum.NodeResult.FLOOD) > 0.0)
        solver.swmm_end()
        solver.swmm_close()
    return total


def test_a_rule_on_a_controlled_link_is_refused_naming_link_and_rule(tmp_path):
    inp = tmp_path / "theta_rule.inp"
    inp.write_text(Path(resolve_inp("pystorms:theta")).read_text() + FIRST_HOUR_RULE)
    objective = Theta().objective
    for overridden in (None, "refuse"):
        with pytest.raises(ValueError, match=r"link '1' is set by rule FIRST_HOUR of \[CONTROLS\] in theta_rule.inp"):
            SWMMEnv(inp, ["1", "2"], objective, overridden=overridden)
    with pytest.raises(ValueError, match="link '1' is set by rule FIRST_HOUR"):
        SWMMEnv(inp, ["2"], objective, fixed={"1": 1.0})  # a held fixed link too
    with pytest.raises(ValueError, match="overridden must be one of"):
        SWMMEnv(inp, ["1", "2"], objective, overridden="ignore")
    assert SWMMEnv(inp, ["2"], objective).reapply is False  # the rule acts on a link left alone
    assert Theta().reapply is False


def _pump_volume_hand_loop(inp, pump, setting, reapply):
    """Volume pumped by ``pump`` (flow x step length, the clock in whole seconds) by a plain loop
    on the engine: its setting set after swmm_start and, if ``reapply``, before every step."""
    import datetime

    from swmm.toolkit import shared_enum, solver

    with tempfile.TemporaryDirectory() as tmp:
        solver.swmm_open(str(inp), os.path.join(tmp, "r.rpt"), os.path.join(tmp, "r.out"))
        solver.swmm_start(0)
        link = solver.project_get_index(shared_enum.ObjectType.LINK, pump)
        start = datetime.datetime(*solver.simulation_get_datetime(shared_enum.TimeProperty.START_DATE))
        solver.link_set_target_setting(link, setting)
        volume, before, t = 0.0, 0.0, 1.0
        while t > 0.0:
            if reapply:
                solver.link_set_target_setting(link, setting)
            t = solver.swmm_step()
            clock = (datetime.datetime(*solver.simulation_get_current_datetime()) - start).total_seconds()
            volume += solver.link_get_result(link, shared_enum.LinkResult.FLOW) * (clock - before)
            before = clock
        solver.swmm_end()
        solver.swmm_close()
    return volume


#: The two basins with SU2 drained by a pump that SWMM switches on above 1 ft and off below
#: 0.5 ft (as beta's P0), 6 cfs at any depth, instead of the weir W1.
PUMP = """[PUMPS]
;;Name  From  To  Curve  Status  Startup  Shutoff
P1      SU2   J1  PC1    OFF     1        0.5

[CURVES]
;;Name  Type   Depth  Flow
PC1     PUMP4  0      6
PC1            8      6
"""


def test_a_pump_with_start_up_and_shut_off_depths_is_held(tmp_path):
    text = Path(TWO_BASINS).read_text()
    weir = text[text.index("[WEIRS]"):text.index("[XSECTIONS]")]
    inp = tmp_path / "pumped.inp"
    inp.write_text(text.replace(weir, PUMP).replace("W1      RECT_OPEN  4      3      0      0\n", ""))
    with pytest.raises(ValueError, match=r"pump 'P1' has start-up/shut-off depths 1/0.5 in \[PUMPS\]"):
        SWMMEnv(inp, ["P1"], FlowVolume("P1"), overridden="refuse")
    once = [_pump_volume_hand_loop(inp, "P1", s, reapply=False) for s in (0.2, 0.9)]
    assert once[0] == once[1] > 0.0  # set once, SWMM switches P1 off, then fully on: the setting does nothing
    with SWMMEnv(inp, ["P1"], FlowVolume("P1"), max_workers=0) as env:  # held by default
        assert env.reapply
        ours = env.values(np.array([[0.2], [0.9]])).tolist()
    hand = [_pump_volume_hand_loop(inp, "P1", s, reapply=True) for s in (0.2, 0.9)]
    assert ours == pytest.approx(hand, rel=1e-12, abs=0.0) and ours[1] > 2 * ours[0] > 0.0


def test_a_held_decision_beats_a_rule_where_held_once_it_did_nothing(tmp_path):
    inp = tmp_path / "theta_rule.inp"
    inp.write_text(Path(resolve_inp("pystorms:theta")).read_text() + FIRST_HOUR_RULE)
    X = [[0.2, 0.5], [0.9, 0.5]]
    once = [_theta_hand_loop(inp, {"1": a, "2": b}, reapply=False) for a, b in X]
    assert once[0] == once[1]  # set once, the rule's 0.5 is kept for the whole run: the decision did nothing
    with SWMMEnv(inp, ["1", "2"], Theta().objective, overridden="hold", max_workers=0) as env:
        assert env.reapply
        ours = env.values(np.array(X)).tolist()
    hand = [_theta_hand_loop(inp, {"1": a, "2": b}, reapply=True) for a, b in X]
    assert ours == pytest.approx(hand, rel=1e-12, abs=0.0)  # summed in another order
    assert abs(ours[0] - ours[1]) > 0.1  # the decision now matters


def _report_numbers(rpt_text):
    """The report's "Continuity Error (%)" values, in its order (runoff, flow routing[, quality])."""
    return [float(line.split()[-1]) for line in rpt_text.splitlines() if "Continuity Error (%)" in line]


def _engine_report(inp):
    """SWMM's own report of an uncontrolled run (the oracle), as text."""
    from swmm.toolkit import solver

    with tempfile.TemporaryDirectory() as tmp:
        rpt = os.path.join(tmp, "r.rpt")
        solver.swmm_open(str(inp), rpt, os.path.join(tmp, "r.out"))
        solver.swmm_start(0)
        while solver.swmm_step() > 0.0:
            pass
        solver.swmm_end()
        solver.swmm_close()
        return Path(rpt).read_text()


def test_report_gives_swmms_continuity_errors_and_warnings_and_flags_a_bad_run(tmp_path):
    from stormbo.engine.inp import set_option

    lines = Path(resolve_inp("pystorms:theta")).read_text().splitlines()
    coarse = tmp_path / "theta_coarse.inp"  # dynamic wave on 15-minute fixed steps: continuity is lost
    coarse.write_text("\n".join(set_option(set_option(lines, "ROUTING_STEP", "0:15:00"), "VARIABLE_STEP", "0")) + "\n")
    for inp, flagged in ((resolve_inp("pystorms:theta"), False), (coarse, True)):
        text = _engine_report(inp)
        runoff, routing = _report_numbers(text)
        warnings = [line.strip() for line in text.splitlines() if line.strip().startswith("WARNING")]
        with SWMMEnv(inp, ["1", "2"], Theta().objective, max_workers=0) as env:
            report = env.report()
            frame = env.simulate()
        errors = report["continuity"]
        assert errors["runoff"] == pytest.approx(runoff, abs=6e-4, rel=1e-6)
        assert errors["flow routing"] == pytest.approx(routing, abs=6e-4, rel=1e-6)
        assert errors["quality"] == 0.0  # theta has no pollutants (the report prints no quality line)
        assert report["warnings"] == warnings and report["flagged"] is flagged and report["threshold"] == 10.0
        assert frame.attrs["continuity"] == errors and frame.attrs["flagged"] is flagged
    assert routing < -1000.0 and warnings == ["WARNING 07: routing time step reduced to the wet weather time step"]
    with SWMMEnv(coarse, ["1", "2"], Theta().objective, max_workers=0, continuity_threshold=1e9) as env:
        assert env.report([0.5, 0.5])["flagged"] is False  # the threshold is the user's
    with pytest.raises(ValueError, match="continuity_threshold"):
        SWMMEnv(coarse, ["1", "2"], Theta().objective, continuity_threshold=-1.0)


def test_re_applying_cannot_beat_a_rule_whose_condition_always_holds(tmp_path):
    """Why a rule is refused by default: SWMM applies it inside each step, after the setting."""
    inp = tmp_path / "theta_always.inp"
    inp.write_text(Path(resolve_inp("pystorms:theta")).read_text()
                   + "\n[CONTROLS]\nRULE ALWAYS\nIF SIMULATION TIME > 0\nTHEN ORIFICE 1 SETTING = 0.5\n")
    with SWMMEnv(inp, ["1", "2"], Theta().objective, overridden="hold", max_workers=0) as env:
        held = env.values(np.array([[0.2, 0.5], [0.9, 0.5]])).tolist()
    assert held[0] == held[1] == pytest.approx(_theta_hand_loop(inp, {"1": 0.5, "2": 0.5}, reapply=False), rel=1e-12)


def test_one_simulation_gives_both_the_value_and_its_terms_which_sum_to_env_X_on_gamma_and_theta(theta, tmp_path):
    from stormbo.objectives import Objective
    from stormbo.scenarios import Gamma

    with cut(Gamma(), 12, tmp_path, max_workers=2) as gamma:  # its storm and 6 hours of draining
        assert gamma.term_names == tuple(f"{kind} {b}" for i in range(1, 5)
                                         for kind, b in (("FlowExceedance", f"O{i}"), ("Flooding", i),
                                                         ("FinalDepth", i)))
        cases = [(theta, np.array([[0.2, 0.9], [1.0, 1.0], [0.05, 0.0]])),
                 (gamma, np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0]]))]
        for env, X in cases:
            T = env.terms(X)
            assert T.shape == (len(X), len(env.term_names)) == (len(X), len(env.objective.terms))
            assert T.dtype == np.float64
            Y = env(X).squeeze(-1).numpy()  # the oracle: the scalar path
            assert [Objective.total(t) for t in T] == Y.tolist()  # left to right, exactly env(X)
            np.testing.assert_allclose(T.sum(axis=1), Y, rtol=1e-12, atol=0.0)
            assert (T >= 0).all() and (np.count_nonzero(T, axis=0) > 0).sum() >= 2  # more than one term at work
            results = {}
            values = env.values(X, result_callback=lambda i, r: results.update({i: r}))
            assert sorted(results) == list(range(len(X)))  # one simulation per decision carries both
            for i, r in results.items():
                assert r.value == values[i] == Y[i] and np.array_equal(r.terms, T[i])
        assert T[0, 2] > 0 and T[0, 0] == 0 and T[1, 0] > 0  # gamma closed leaves water in basin 1, open exceeds at O1


def test_a_timeout_stops_a_run_keeps_the_finished_evaluations_and_the_run_resumes(tmp_path):
    import time

    from stormbo.engine import SimulationTimeout
    from stormbo.optim import make_optimizer
    from tests.engine.test_policy import OBJECTIVE
    from tests.engine.test_pool import _network

    inp = _network(tmp_path, 4)  # about a second a run
    out = tmp_path / "run"
    with pytest.raises(ValueError, match="timeout must be a positive finite number"):
        SWMMEnv(inp, ["OR1", "W1"], OBJECTIVE, timeout=-1.0)
    with SWMMEnv(inp, ["OR1", "W1"], OBJECTIVE, max_workers=1) as env:
        t0 = time.perf_counter()
        make_optimizer("random", env, 2, 0, out=out, progress=False).run()
        untimed = (time.perf_counter() - t0) / 2
    with SWMMEnv(inp, ["OR1", "W1"], OBJECTIVE, max_workers=1, timeout=untimed / 10) as env:
        with pytest.raises(SimulationTimeout, match="evaluation 3 failed.*timeout of .* s.*2 evaluations are saved"):
            make_optimizer("random", env, 3, 0, out=out, resume=True, progress=False).run()
    assert len((out / "evaluations.csv").read_text().splitlines()) == 1 + 2  # header and the two finished
    with SWMMEnv(inp, ["OR1", "W1"], OBJECTIVE, max_workers=1) as env:
        result = make_optimizer("random", env, 3, 0, out=out, resume=True, progress=False).run()
    assert len(result.history) == 3


def test_a_batch_bo_run_on_a_dask_cluster_is_the_run_on_the_envs_own_processes(dask_client):
    from stormbo.optim import BayesianOptimization

    options = {"budget": 9, "seed": 3, "q": 2, "num_restarts": 2, "raw_samples": 32, "progress": False}
    with Theta(executor=dask_client) as env:
        on_dask = BayesianOptimization(env, **options).run().history
    with Theta(max_workers=2) as env:
        own = BayesianOptimization(env, **options).run().history
    assert len(on_dask) == 9
    assert on_dask.drop(columns="seconds").equals(own.drop(columns="seconds"))  # bit for bit


def test_a_scheduler_that_goes_away_mid_run_is_an_error_and_the_run_resumes(dask_processes, tmp_path):

    from distributed import Client

    from stormbo.optim import RandomSearch

    address, _ = dask_processes
    scheduler = _scheduler_process(address)
    out = tmp_path / "run"
    with Client(address, timeout="60s") as client, Theta(executor=client) as env:
        killer = _once_saved(out, lambda: os.kill(scheduler, signal.SIGKILL))
        with pytest.raises(SimulationError, match=r"cancelled by the executor.*evaluations are saved in .*resume"):
            RandomSearch(env, budget=60, seed=5, out=out, progress=False).run()
        killer.join()
    with Theta(max_workers=0) as env:
        resumed = RandomSearch(env, budget=60, seed=5, out=out, resume=True, progress=False).run().history
        fresh = RandomSearch(env, budget=60, seed=5, progress=False).run().history
    assert resumed.drop(columns="seconds").equals(fresh.drop(columns="seconds"))


def _scheduler_process(address):
    """The pid of the `dask scheduler` process listening at ``address`` (tcp://HOST:PORT)."""
    port = address.rsplit(":", 1)[1]
    for entry in Path("/proc").iterdir():
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"scheduler" in argv and port.encode() in argv:
            return int(entry.name)
    raise LookupError(f"no dask scheduler process at {address}")


def test_on_a_cluster_the_workers_need_not_read_the_network_file(dask_client, tmp_path):
    import shutil

    from stormbo.optim import RandomSearch

    mine = tmp_path / "theta.inp"
    shutil.copy(resolve_inp("pystorms:theta"), mine)
    reference = Theta()
    with SWMMEnv(mine, reference.controls, reference.objective, executor=dask_client) as env:
        first = env.values(np.full((1, 2), 0.5))  # the env reads the network's text once
        mine.rename(tmp_path / "gone.inp")  # the runs get the text, not the path
        on_dask = RandomSearch(env, budget=3, seed=1, progress=False).run().history
    with Theta(max_workers=0) as env:
        here = RandomSearch(env, budget=3, seed=1, progress=False).run().history
        assert first.tolist() == env.values(np.full((1, 2), 0.5)).tolist()
    assert on_dask["y"].tolist() == here["y"].tolist()


def test_a_worker_lost_mid_run_is_retried_and_each_evaluation_logged_once(dask_processes, tmp_path):

    import pandas as pd
    from distributed import Client

    from stormbo.optim import RandomSearch

    address, workers = dask_processes
    out = tmp_path / "run"
    with Client(address, timeout="60s") as client, Theta(executor=client) as env:
        killer = _once_saved(out, lambda: workers[0].send_signal(signal.SIGKILL))
        history = RandomSearch(env, budget=40, seed=6, out=out, progress=False).run().history
        killer.join()
    assert workers[0].poll() is not None  # the worker was killed during the run
    log = pd.read_csv(out / "evaluations.csv")
    assert sorted(log["evaluation"]) == list(range(1, 41))  # every evaluation once: none lost, none twice
    with Theta(max_workers=0) as env:
        fresh = RandomSearch(env, budget=40, seed=6, progress=False).run().history
    assert history.drop(columns="seconds").equals(fresh.drop(columns="seconds"))


def _once_saved(out, action, rows=3):
    """A started thread that calls ``action()`` once the run in ``out`` has saved more than ``rows`` evaluations."""
    import time

    def wait_then_act():
        deadline = time.time() + 120
        while time.time() < deadline:
            log = out / "evaluations.csv"
            if log.exists() and len(log.read_text().splitlines()) > rows:
                break
            time.sleep(0.02)
        action()

    thread = threading.Thread(target=wait_then_act)
    thread.start()
    return thread
