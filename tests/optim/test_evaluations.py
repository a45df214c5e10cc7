import json
import os
import signal
import subprocess
import sys
import time
from importlib.metadata import version

import numpy as np
import pandas as pd
import psutil
import pytest
import torch

from stormbo.optim import GeneticAlgorithm, Optimizer, RandomSearch, ResumeError
from stormbo.optim.log import environment, read_log
from stormbo.optim.objective import BatchObjective, BlackBox
from stormbo.scenarios import Theta
from tests.optim.conftest import BO_FAST, Branin, same_history


def test_persisted_run_and_refusal_to_overwrite(branin, tmp_path):
    result = GeneticAlgorithm(branin, budget=12, seed=1, out=tmp_path).run()
    on_disk = pd.read_csv(tmp_path / "history.csv")
    assert same_history(on_disk, result.history)
    saved = json.loads((tmp_path / "result.json").read_text())
    assert saved["best_y"] == result.best_y and saved["optimizer"] == "ga"
    assert saved["environment"]["packages"]["deap"] == version("deap")  # where it was computed
    assert saved["environment"]["torch_threads"] == torch.get_num_threads()
    with pytest.raises(ResumeError, match="already holds a run"):
        GeneticAlgorithm(branin, budget=12, seed=1, out=tmp_path).run()
    with pytest.raises(ResumeError, match="holds a different run.*seed"):
        GeneticAlgorithm(branin, budget=12, seed=2, out=tmp_path, resume=True).run()
    calls = branin.calls
    again = GeneticAlgorithm(branin, budget=12, seed=1, out=tmp_path, resume=True).run()
    assert branin.calls == calls  # everything answered from disk
    assert same_history(again.history, result.history)


def test_failing_objective_keeps_what_finished(branin, tmp_path):
    def flaky(X):
        if branin.calls >= 6:
            raise RuntimeError("the simulator broke")
        return branin(X)

    flaky.bounds = branin.bounds
    with pytest.raises(RuntimeError, match="simulator broke"):
        RandomSearch(flaky, budget=10, seed=0, batch_size=3, out=tmp_path).run()
    kept = pd.read_csv(tmp_path / "evaluations.csv")
    assert kept["evaluation"].tolist() == [1, 2, 3, 4, 5, 6]
    assert len(pd.read_csv(tmp_path / "history.csv")) == 6


RUN = """
import sys
from stormbo.scenarios import Theta
from stormbo.optim import GeneticAlgorithm
if __name__ == "__main__":
    GeneticAlgorithm(Theta(max_workers=1), budget=14, seed=3, out=sys.argv[1], resume=True).run()
"""


def test_killed_run_resumes_to_the_uninterrupted_history(tmp_path):
    out = tmp_path / "killed"
    script = tmp_path / "run.py"
    script.write_text(RUN)
    proc = subprocess.Popen([sys.executable, str(script), str(out)], cwd=os.getcwd())
    log = out / "evaluations.csv"
    deadline = time.time() + 120
    while time.time() < deadline and (not log.exists() or len(log.read_text().splitlines()) < 1 + 5):
        time.sleep(0.02)
    workers = psutil.Process(proc.pid).children(recursive=True)  # the env's pool
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    gone, alive = psutil.wait_procs(workers, timeout=60)  # they exit with their parent, no orphans
    assert workers and not alive
    on_disk = len(read_log(log, 2))
    assert 5 <= on_disk < 14
    with Theta() as env:
        resumed_opt = GeneticAlgorithm(env, budget=14, seed=3, out=out, resume=True)
        resumed = resumed_opt.run()
        simulated = resumed_opt.last_evaluations.n_simulated
        fresh = GeneticAlgorithm(env, budget=14, seed=3).run()
    assert simulated == 14 - on_disk  # nothing on disk was simulated again
    assert same_history(resumed.history, fresh.history)


@pytest.mark.parametrize("bad, shown", [(1.0 + 2**-52, "1.0000000000000002"), (float("nan"), "nan")])
def test_a_proposal_outside_the_bounds_is_an_error_naming_the_optimizer(branin, tmp_path, bad, shown):
    class Overshoot(Optimizer):  # an optimizer with a bug in its second decision
        name = "overshoot"

        def _optimize(self, evaluations):
            evaluations.evaluate([[0.5, 0.5]])
            evaluations.evaluate([[0.25, bad]])

    with pytest.raises(ValueError, match=rf"overshoot proposed x_1 = {shown} for evaluation 2, outside the bounds "
                                         r"\[0.0, 1.0\] \(decisions are never clipped"):
        Overshoot(branin, budget=3, out=tmp_path, progress=False).run()
    assert branin.calls == 1 and len(read_log(tmp_path / "evaluations.csv", 2)) == 1  # nothing else simulated


class Reversed:
    """A batch objective (``values(X, callback=...)``, as SWMMEnv has) that finishes its rows
    in reverse order and is no SWMMEnv."""

    name = "reversed"
    bounds = np.array([[0.0, 0.0], [1.0, 1.0]])

    def __init__(self):
        self.reported = []

    def __call__(self, X):  # pragma: no cover - the batch path is used
        raise AssertionError("values() should be used")

    def values(self, X, callback=None):
        y = np.asarray(X).sum(-1) ** 2
        for i in reversed(range(len(X))):
            self.reported.append(i)
            callback(i, float(y[i]), 0.0)
        return y


def test_a_batch_objective_is_persisted_row_by_row_in_completion_order(tmp_path):
    objective = Reversed()
    assert isinstance(objective, BatchObjective) and isinstance(Branin(), BlackBox)
    assert not isinstance(Branin(), BatchObjective) and isinstance(Theta(), BatchObjective)
    result = RandomSearch(objective, budget=6, seed=0, out=tmp_path, progress=False).run()
    assert objective.reported == [5, 4, 3, 2, 1, 0]
    log = pd.read_csv(tmp_path / "evaluations.csv")
    assert log["evaluation"].tolist() == [6, 5, 4, 3, 2, 1]  # as the rows finished
    X = result.history[["x_0", "x_1"]].to_numpy()
    assert np.array_equal(result.history["y"].to_numpy(), X.sum(-1) ** 2)  # in evaluation order


def test_a_resumed_bo_run_proposes_again_only_its_last_batch_on_disk(branin, tmp_path):
    from stormbo.optim import BayesianOptimization

    class Counting(BayesianOptimization):  # the real BO, its proposals counted
        calls = 0

        def propose(self, *args, **kwargs):
            type(self).calls += 1
            return super().propose(*args, **kwargs)

    options = dict(budget=10, seed=1, n_init=4, progress=False, **BO_FAST)
    full = BayesianOptimization(branin, out=tmp_path / "full", **options).run()
    lines = (tmp_path / "full" / "evaluations.csv").read_text().splitlines(keepends=True)
    fields = lines[8].split(",")
    changed = ",".join(fields[:3] + [repr(float(fields[3]) / 2)] + fields[4:])  # evaluation 8's x_0
    for name, kept in (("killed", lines[:9]), ("changed", lines[:8] + [changed])):
        (tmp_path / name).mkdir()
        (tmp_path / name / "run.json").write_bytes((tmp_path / "full" / "run.json").read_bytes())
        (tmp_path / name / "evaluations.csv").write_text("".join(kept))  # a run killed after 8 evaluations
    resumed = Counting(branin, out=tmp_path / "killed", resume=True, **options)
    assert same_history(resumed.run().history, full.history)
    assert Counting.calls == 3  # evaluation 8 (the last on disk, checked against it), then 9 and 10
    assert resumed.last_evaluations.n_simulated == 2
    with pytest.raises(ResumeError, match="evaluation 8 on disk was.*settings, software or machine changed"):
        BayesianOptimization(branin, out=tmp_path / "changed", resume=True, **options).run()  # a changed last batch

    # written elsewhere: the refusal names what differs from the environment.json on disk
    elsewhere = json.loads((tmp_path / "full" / "environment.json").read_text())
    assert elsewhere == environment() and elsewhere["cpu"]
    elsewhere["packages"]["botorch"], elsewhere["cpu"] = "0.1.0", "another CPU"
    (tmp_path / "changed" / "environment.json").write_text(json.dumps(elsewhere))
    with pytest.raises(ResumeError, match=r"environment changed.*'cpu': \('another CPU', .*"
                                          r"'packages.botorch': \('0.1.0', '" + version("botorch")):
        BayesianOptimization(branin, out=tmp_path / "changed", resume=True, **options).run()
    now = json.loads((tmp_path / "changed" / "environment.json").read_text())
    assert now == environment()  # the opening records where the run goes on


def test_a_run_with_a_large_continuity_error_is_flagged_in_the_history_and_old_logs_resume(tmp_path):
    from pathlib import Path as _Path

    from stormbo.engine.inp import resolve_inp, set_option
    from stormbo.envs import SWMMEnv

    lines = _Path(resolve_inp("pystorms:theta")).read_text().splitlines()
    coarse = tmp_path / "theta_coarse.inp"  # dynamic wave on 15-minute fixed steps: a large continuity error
    coarse.write_text("\n".join(set_option(set_option(lines, "ROUTING_STEP", "0:15:00"), "VARIABLE_STEP", "0")) + "\n")
    with SWMMEnv(coarse, ["1", "2"], Theta().objective, max_workers=0) as env, Theta(max_workers=0) as theta:
        result = RandomSearch(env, budget=2, seed=0, out=tmp_path / "run", progress=False).run()
        h = result.history
        errors = [env.report(x)["continuity"]["flow routing"] for x in h[["1", "2"]].to_numpy()]
        assert h["continuity_error"].tolist() == errors and h["flagged"].tolist() == [True, True]
        assert all(e < -1000.0 for e in errors)
        on_disk = pd.read_csv(tmp_path / "run" / "history.csv")
        assert on_disk["flagged"].tolist() == [True, True] and on_disk["continuity_error"].tolist() == errors
        fine = RandomSearch(theta, budget=2, seed=0, progress=False).run().history
        assert fine["flagged"].tolist() == [False, False] and (fine["continuity_error"].abs() < 1.0).all()
        # a log of other columns (here without continuity_error) is refused, nothing simulated
        old = tmp_path / "old"
        RandomSearch(env, budget=2, seed=0, out=old, progress=False).run()
        log = pd.read_csv(old / "evaluations.csv")
        log.drop(columns="continuity_error").to_csv(old / "evaluations.csv", index=False)
        with pytest.raises(ResumeError, match="has the columns .* a run of this objective writes"):
            RandomSearch(env, budget=3, seed=0, out=old, resume=True, progress=False).run()
    assert pd.read_csv(old / "evaluations.csv").equals(log.drop(columns="continuity_error"))  # left as it was
    assert "continuity_error" not in RandomSearch(Branin(), budget=2, seed=0, progress=False).run().history


def test_the_terms_of_each_simulation_are_stored_persisted_and_read_back_on_resume(tmp_path):
    from stormbo.objectives import Objective as SumOfTerms

    with Theta(max_workers=0) as theta:
        opt = RandomSearch(theta, budget=3, seed=1, out=tmp_path / "run", progress=False)
        result = opt.run()
        ev = opt.last_evaluations
        assert ev.term_names == theta.term_names and ev.terms.shape == (3, 3)
        # the oracle: the scalar value of the same simulation (and the env's own terms of the decisions)
        assert [SumOfTerms.total(t) for t in ev.terms] == result.history["y"].tolist()
        assert np.array_equal(ev.terms, theta.terms(ev.X))
        log = pd.read_csv(tmp_path / "run" / "evaluations.csv")
        assert list(log.columns) == (["evaluation", "y", "seconds", "1", "2"]  # the valves by link id
                                     + [f"term {n}" for n in theta.term_names] + ["continuity_error", "flooding_outside"])
        log = log.sort_values("evaluation")  # written in completion order
        assert np.array_equal(log[[f"term {n}" for n in theta.term_names]].to_numpy(), ev.terms)
        longer = RandomSearch(theta, budget=4, seed=1, out=tmp_path / "run", resume=True, progress=False)
        longer.run()
        back = longer.last_evaluations
        assert back.n_simulated == 1 and np.array_equal(back.terms[:3], ev.terms)  # from disk, bit for bit
        assert np.array_equal(back.terms[3], theta.terms(back.X[3:])[0])
        # a log without the term columns (or with another objective's) is refused
        old = tmp_path / "old"
        RandomSearch(theta, budget=2, seed=1, out=old, progress=False).run()
        frame = pd.read_csv(old / "evaluations.csv")
        frame.drop(columns=[f"term {n}" for n in theta.term_names]).to_csv(old / "evaluations.csv", index=False)
        with pytest.raises(ResumeError, match="columns"):
            RandomSearch(theta, budget=3, seed=1, out=old, resume=True, progress=False).run()
    assert len(read_log(old / "evaluations.csv", 2)) == 2  # its own columns: read as they are
    assert set(read_log(tmp_path / "run" / "evaluations.csv", 2, theta.term_names)) == {0, 1, 2, 3}
    with pytest.raises(ResumeError, match="columns"):  # another objective's terms are not read as these
        read_log(tmp_path / "run" / "evaluations.csv", 2, term_names=("FlowExceedance 9",))


def test_a_plain_objective_with_terms_has_them_recorded_and_one_without_has_none(branin):
    class TwoTerms(Branin):
        term_names = ("branin", "offset")

        def terms(self, X):
            X = torch.as_tensor(X)
            return np.column_stack([Branin.__call__(self, X).squeeze(-1).numpy(), np.full(len(X), 2.0)])

        def __call__(self, X):
            return super().__call__(X) + 2.0

    f = TwoTerms()
    opt = RandomSearch(f, budget=4, seed=0, progress=False)
    opt.run()
    ev = opt.last_evaluations
    assert ev.terms.shape == (4, 2) and np.allclose(ev.terms.sum(1), ev.y, rtol=1e-12) and (ev.terms[:, 1] == 2).all()
    opt = RandomSearch(branin, budget=2, seed=0, progress=False)
    opt.run()
    assert opt.last_evaluations.term_names == () and opt.last_evaluations.terms.shape == (2, 0)
