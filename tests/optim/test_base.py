import json

import numpy as np
import pandas as pd
import pytest
import torch

from stormbo.optim import RandomSearch, ResumeError, make_optimizer
from stormbo.scenarios import Theta
from tests.optim.conftest import BO_FAST, Branin, same_history


def test_history_has_every_evaluation(branin):
    result = RandomSearch(branin, budget=17, seed=4, batch_size=5, progress=False).run()
    h = result.history
    assert list(h.columns) == ["evaluation", "y", "best_so_far", "x_0", "x_1", "seconds"]
    assert h["evaluation"].tolist() == list(range(1, 18)) and branin.calls == 17
    X = h[["x_0", "x_1"]].to_numpy()
    assert np.allclose(h["y"], Branin()(torch.as_tensor(X)).squeeze(-1).numpy(), rtol=1e-12)  # each row's own y
    running = [min(h["y"].iloc[: k + 1]) for k in range(17)]
    assert h["best_so_far"].tolist() == running
    assert result.best_y == min(h["y"]) and np.array_equal(result.best_x, X[int(np.argmin(h["y"]))])
    assert result.info["recommendation"] == {"rule": "best evaluated", "evaluation": int(np.argmin(h["y"])) + 1,
                                             "y": result.best_y}


@pytest.mark.parametrize(
    "kwargs, message",
    [({"budget": 0}, "budget must be a positive integer"), ({"seed": -1}, "seed must be a non-negative"),
     ({"budget": 2.5}, "budget must be a positive integer")],
)
def test_bad_arguments(branin, kwargs, message):
    with pytest.raises(ValueError, match=message):
        RandomSearch(branin, **kwargs)


def test_objective_needs_bounds():
    with pytest.raises(ValueError, match="needs a `bounds` attribute"):
        RandomSearch(lambda X: X.sum(-1, keepdim=True), budget=3)


# (name, options, k, k + m, does the extended run equal a straight run of k + m?)
EXTENSIONS = [
    ("random", {"batch_size": 4}, 7, 13, True),  # one stream of draws, row after row
    ("ga", {}, 8, 16, True),  # a generation cut by the budget is a prefix of the uncut one
    ("ga-paper", {}, 12, 20, True),
    ("tpe", {}, 6, 12, True),  # one decision at a time, from what it has seen
    ("bo", BO_FAST, 6, 8, True),  # q = 1: one decision at a time
    ("bo", {**BO_FAST, "q": 2}, 6, 9, False),  # the k-run's last batch (1 of q = 2) is replayed as it was
]


@pytest.mark.parametrize("name, options, k, total, straight", EXTENSIONS, ids=[f"{e[0]}-{e[2]}-{e[3]}" for e in EXTENSIONS])
def test_a_finished_run_extends_to_a_larger_budget(branin, tmp_path, name, options, k, total, straight):
    short = make_optimizer(name, branin, k, 1, out=tmp_path, progress=False, **options).run()
    extended_opt = make_optimizer(name, branin, total, 1, out=tmp_path, resume=True, progress=False, **options)
    extended = extended_opt.run()
    assert extended_opt.last_evaluations.n_simulated == total - k  # the first k answered from disk
    assert same_history(extended.history.iloc[:k], short.history)
    assert len(pd.read_csv(tmp_path / "history.csv")) == total
    assert json.loads((tmp_path / "run.json").read_text())["earlier_budgets"] == [k]
    uninterrupted = make_optimizer(name, branin, total, 1, progress=False, **options).run()
    assert same_history(extended.history, uninterrupted.history) == straight
    with pytest.raises(ResumeError, match=f"holds a run of budget {total}.*not cut to {k}"):
        make_optimizer(name, branin, k, 1, out=tmp_path, resume=True, progress=False, **options).run()


def test_an_extension_keeps_the_initial_design_the_run_started_with(branin, tmp_path):
    short = make_optimizer("bo", branin, 3, 0, out=tmp_path, progress=False, **BO_FAST).run()  # n_init 2
    extended = make_optimizer("bo", branin, 8, 0, out=tmp_path, resume=True, progress=False, **BO_FAST).run()
    assert json.loads((tmp_path / "run.json").read_text())["n_init"] == 2
    assert same_history(extended.history.iloc[:3], short.history)
    with pytest.raises(ResumeError, match="n_init"):  # set by the user, it must match
        make_optimizer("bo", branin, 9, 0, out=tmp_path, resume=True, n_init=4, progress=False, **BO_FAST).run()


class _Counting:
    """A 2-D objective that counts its calls (nothing may be simulated on a bad warm start)."""

    bounds = np.array([[0.0, -1.0], [1.0, 1.0]])
    name = "counting"

    def __init__(self):
        self.calls = 0

    def __call__(self, X):
        self.calls += len(X)
        return (X**2).sum(-1, keepdim=True)


@pytest.mark.parametrize("initial_X, message", [
    ([[0.5, 0.0, 1.0]], r"initial_X must be k x d = k x 2, got shape \(1, 3\)"),
    ([[0.5, 2.0]], r"initial_X\[0, 1\] = 2.0 is outside the bounds \[-1.0, 1.0\]"),
    ([[0.5, float("nan")]], r"initial_X\[0, 1\] = nan is outside"),
    ([[0.5, 0.0]] * 4, "initial_X has 4 decisions, more than the budget 3"),
])
def test_a_bad_initial_x_is_refused_before_any_simulation(initial_X, message):
    from stormbo.optim import BayesianOptimization

    f = _Counting()
    with pytest.raises(ValueError, match=message):
        BayesianOptimization(f, budget=3, initial_X=initial_X).run()
    assert f.calls == 0


def test_an_optimizer_that_cannot_learn_from_initial_x_refuses_it():
    with pytest.raises(ValueError, match="cmaes does not take initial_X"):
        make_optimizer("cmaes", _Counting(), 3, 0, initial_X=[[0.5, 0.0]])


WARM = np.array([[0.25, 0.5], [0.75, 0.125]])


class _UnitCounting(_Counting):
    bounds = np.array([[0.0, 0.0], [1.0, 1.0]])  # the paper's GA needs the unit square


@pytest.mark.parametrize("name", ["random", "ga", "ga-paper", "tpe", "optuna-gp", "hebo", "ax"])
def test_a_warm_start_is_evaluated_first_once_and_reproducibly(name):
    f = _UnitCounting()
    budget = 4 if name in ("hebo", "ax") else 8  # a few seconds a decision for those two
    result = make_optimizer(name, f, budget, 1, initial_X=WARM, progress=False).run()
    X = result.history.filter(like="x_").to_numpy()
    assert f.calls == budget and len(X) == budget
    np.testing.assert_array_equal(X[:2], WARM)
    if name != "ga-paper":  # the paper's GA re-simulates what it has lost, by design; the others never repeat
        assert not any((X[2:] == w).all(1).any() for w in WARM)
    again = make_optimizer(name, _UnitCounting(), budget, 1, initial_X=WARM, progress=False).run()
    assert same_history(result.history, again.history)


def test_random_search_continues_its_own_stream_after_a_warm_start():
    warm = RandomSearch(_Counting(), budget=6, seed=4, initial_X=WARM, progress=False).run()
    plain = RandomSearch(_Counting(), budget=4, seed=4, progress=False).run()  # the oracle: the stream alone
    np.testing.assert_array_equal(warm.history.filter(like="x_").to_numpy()[2:], plain.history.filter(like="x_").to_numpy())


def test_the_ga_puts_the_warm_start_in_its_initial_population():
    """The warm start takes the first places of the initial population: the rest of it is
    the plain run's initial population without its first k members (the oracle: a plain run
    of the same seed), so the population keeps its size."""
    warm_opt = make_optimizer("ga", _Counting(), 30, 5, initial_X=WARM, progress=False)
    size = warm_opt.params["population"]
    warm, plain = warm_opt.run(), make_optimizer("ga", _Counting(), 30, 5, progress=False).run()
    Xw, Xp = (r.history.filter(like="x_").to_numpy() for r in (warm, plain))
    np.testing.assert_array_equal(Xw[:2], WARM)
    np.testing.assert_array_equal(Xw[2:size], Xp[2:size])
    assert not np.array_equal(Xw[size:], Xp[size:])  # the offspring differ: the warm start was a parent


def test_optuna_samplers_are_told_the_warm_start():
    """The study learns the warm start: TPE past its start-up (n_startup = 2 warm trials)
    proposes what a study told the same two trials by hand proposes (the oracle: Optuna)."""
    import optuna

    f = _Counting()
    run = make_optimizer("tpe", f, 3, 7, n_startup=2, initial_X=WARM, progress=False).run()
    lower, upper = f.bounds
    space = {f"x_{j}": optuna.distributions.FloatDistribution(float(lower[j]), float(upper[j])) for j in range(2)}
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=7, n_startup_trials=2))
    for x, y in zip(WARM, run.history["y"][:2]):
        study.add_trial(optuna.trial.create_trial(params={"x_0": x[0], "x_1": x[1]}, distributions=space, value=y))
    trial = study.ask()
    expected = [trial.suggest_float(f"x_{j}", float(lower[j]), float(upper[j])) for j in range(2)]
    np.testing.assert_array_equal(run.history.filter(like="x_").to_numpy()[2], expected)


def test_initial_x_is_part_of_the_run_identity(tmp_path):
    from stormbo.optim import BayesianOptimization

    fast = {"num_restarts": 2, "raw_samples": 16, "progress": False}
    BayesianOptimization(_Counting(), budget=4, out=tmp_path, initial_X=[[0.5, 0.0]], **fast).run()
    assert json.loads((tmp_path / "run.json").read_text())["initial_X"] == [[0.5, 0.0]]
    with pytest.raises(ResumeError, match="initial_X"):
        BayesianOptimization(_Counting(), budget=4, out=tmp_path, resume=True, initial_X=[[0.2, 0.0]], **fast).run()
    f = _Counting()  # the same warm start resumes from disk: nothing simulated again
    BayesianOptimization(f, budget=4, out=tmp_path, resume=True, initial_X=[[0.5, 0.0]], **fast).run()
    assert f.calls == 0


def test_two_policies_of_one_width_are_told_apart_on_resume(tmp_path):
    from stormbo.control import DepthRule, Schedule
    from stormbo.envs import SWMMEnv

    with Theta(max_workers=0) as theta:
        inp, objective = theta.run_inp, theta.objective
    rule, schedule = DepthRule(["1", "2"], ["P1", "P2"]), Schedule(["1", "2"], windows=3)
    assert rule.n_params == schedule.n_params == 6
    with SWMMEnv(inp, objective, policy=rule, name="theta", max_workers=0) as env:
        RandomSearch(env, budget=2, seed=0, out=tmp_path, progress=False).run()
        saved = json.loads((tmp_path / "run.json").read_text())
        assert saved["policy"] == repr(rule) and saved["control_step"] == 900.0
    with SWMMEnv(inp, objective, policy=schedule, name="theta", max_workers=0) as env:
        with pytest.raises(ResumeError, match="differences.*policy"):
            RandomSearch(env, budget=2, seed=0, out=tmp_path, resume=True, progress=False).run()
    with SWMMEnv(inp, objective, policy=rule, name="theta", control_step=300.0, max_workers=0) as env:
        with pytest.raises(ResumeError, match="control_step"):
            RandomSearch(env, budget=2, seed=0, out=tmp_path, resume=True, progress=False).run()
    with Theta(max_workers=0) as env:  # a static run's record names no policy (today's run.json)
        RandomSearch(env, budget=2, seed=0, out=tmp_path / "static", progress=False).run()
        assert "policy" not in json.loads((tmp_path / "static" / "run.json").read_text())
