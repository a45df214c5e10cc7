import json
import math

import numpy as np
import pandas as pd
import pytest

from stormbo.cli import main
from stormbo.envs import UncertainTheta
from stormbo.uq.experiment import read_table
from stormbo.uq import (
    UQConfig,
    noise_dependence,
    plot_uq,
    risk_aware,
    run_uq,
    uq_metrics,
    valve_grid,
)

SMALL = UQConfig(n_valves=11, budget=20, n_uniform=20, seed=0)


# --- pure functions ---------------------------------------------------------------------------

def test_valve_grid():
    v = valve_grid(101)
    assert len(v) == 101 and v[0] == 0.0 and v[-1] == 1.0 and v[7] == 0.07
    with pytest.raises(ValueError):
        valve_grid(1)


def test_uq_metrics_on_known_predictions():
    rng = np.random.default_rng(0)
    s = np.linspace(0.1, 1.0, 50)
    outcomes = 3.0 + s[:, None] * rng.standard_normal((50, 400))
    s_emp = outcomes.std(axis=1)
    mean = outcomes.mean(axis=1)
    exact = pd.DataFrame({"valve": np.linspace(0, 1, 50), "mean": mean, "std": s_emp, "noise_std": s_emp})
    m = uq_metrics(exact, outcomes)
    assert m["std_error"] == 0.0
    assert 0.94 < m["coverage95"] < 0.96
    flat = exact.assign(noise_std=s_emp.mean(), std=s_emp.mean())
    m_flat = uq_metrics(flat, outcomes)
    expected = np.mean(np.abs(s_emp.mean() - s_emp)) / s_emp.mean()
    assert m_flat["std_error"] == pytest.approx(expected, rel=1e-12) and m_flat["std_error"] > 0.2
    assert m_flat["coverage95"] > 0.9  # too wide where the noise is small, too narrow where it is large
    with pytest.raises(ValueError):
        uq_metrics(exact.iloc[:10], outcomes)


def test_metrics_over_the_sampled_openings():
    from stormbo.uq import sampled_valves

    valves = valve_grid(11)
    covered = sampled_valves(valves, np.array([0.5, 0.5, 0.51, 0.9]), radius=0.02, min_samples=3)
    assert covered.tolist() == [v == 0.5 for v in valves]
    outcomes = valves[:, None] + np.array([[0.0, 1.0]])  # std 0.5 at every opening...
    outcomes[5] = [2.0, 4.0]  # ... but 1 at 0.5
    prediction = pd.DataFrame({"valve": valves, "mean": outcomes.mean(1), "std": np.full(11, 1.0),
                               "noise_std": np.full(11, 0.5)})
    assert uq_metrics(prediction, outcomes, covered) == {"std_error": 0.5, "coverage95": 1.0}
    assert uq_metrics(prediction, outcomes)["std_error"] == pytest.approx((0.5 / 11) / (6.0 / 11))
    with pytest.raises(ValueError, match="non-empty mask"):
        uq_metrics(prediction, outcomes, np.zeros(11, dtype=bool))


def test_risk_aware_finds_the_range_that_meets_every_storm():
    valves = valve_grid(11)
    outcomes = np.ones((11, 4))
    outcomes[:3] += np.array([[0.9, 0.5, 0.3, 0.2], [0.4, 0.2, 0.1, 0.05], [0.1, 0.0, 0.0, 0.0]])
    outcomes[6:] += np.linspace(0.01, 0.05, 5)[:, None] * np.array([0.0, 1.0, 2.0, 3.0])
    rec = risk_aware(valves, outcomes, quantile=0.95)
    assert rec.meets == [0.3, 0.4, 0.5] and rec.ranges == [[0.3, 0.5]]
    assert rec.valve in rec.meets and rec.value == 1.0 and rec.worst_deviation == 0.0
    assert rec.storms_met_at_valve == 4
    assert "Valve openings 0.30 to 0.50 keep the outflow below 1 m3/s without flooding" in rec.text
    assert "every wider one under at least 3" in rec.text
    # with a tolerance the wider openings that exceed a little are accepted
    loose = risk_aware(valves, outcomes, tolerance=math.log(1.05))
    assert loose.ranges == [[0.3, 0.6]]  # 0.6 exceeds by at most 3% < 5%
    assert loose.worst_deviation == pytest.approx(0.03 - 0.015)
    # nothing meets: said so
    none = risk_aware(valves, outcomes + 0.5)
    assert none.meets == [] and none.text.startswith("No valve opening")
    with pytest.raises(ValueError):
        risk_aware(valves, outcomes[:5])
    with pytest.raises(ValueError):
        risk_aware(valves, outcomes, quantile=1.0)
    with pytest.raises(ValueError):
        risk_aware(valves, outcomes, tolerance=-0.1)


def test_noise_dependence_flags_heteroscedastic_grids():
    valves = valve_grid(11)
    rng = np.random.default_rng(1)
    hetero = 1.0 + (0.01 + valves[:, None]) * rng.standard_normal((11, 30))
    homo = 1.0 + 0.3 * rng.standard_normal((11, 30))
    assert noise_dependence(valves, hetero)["levene_p"] < 1e-6
    assert noise_dependence(valves, homo)["levene_p"] > 1e-3
    assert noise_dependence(valves, hetero)["valve_of_std_max"] >= 0.8


def test_config_rejects_bad_sizes():
    for bad in [dict(budget=0), dict(n_uniform=1), dict(n_init=1), dict(n_valves=1), dict(seed=-1),
                dict(budget=3, n_init=5)]:
        with pytest.raises(ValueError):
            UQConfig(**bad).check()


# --- the experiment on the real engine ---------------------------------------------------

@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("uq")
    messages = []
    with UncertainTheta(n_storms=5) as env:
        result = run_uq(env, out=out, config=SMALL, log=messages.append, progress=False)
    return out, result, messages


def test_small_run_writes_its_files(small_run):
    out, result, messages = small_run
    empirical = pd.read_csv(out / "empirical.csv")
    assert list(empirical.columns) == ["valve", "mean", "std"] and len(empirical) == 11
    metrics = pd.read_csv(out / "metrics.csv")
    assert list(metrics.columns) == ["model", "sampling", "std_error", "coverage95"]
    assert sorted(zip(metrics["model"], metrics["sampling"])) == sorted(
        (m, s) for m in ("gp", "mlhgp") for s in ("bo", "uniform"))
    assert np.all(np.isfinite(metrics[["std_error", "coverage95"]].to_numpy()))
    assert metrics["coverage95"].between(0.0, 1.0).all()
    sampled = pd.read_csv(out / "metrics_sampled.csv")
    assert list(sampled.columns) == ["model", "sampling", "n_valves", "std_error", "coverage95"]
    assert sampled["n_valves"].between(1, 11).all()
    header, outcomes = read_table(out / "empirical_outcomes.csv")
    assert header == ["valve"] + [f"storm_{k:02d}" for k in range(5)] and outcomes.shape == (11, 6)
    assert np.array_equal(outcomes[:, 1:], result.outcomes)
    for name in ("fig6.png", "storms.png", "storms.csv", "recommendation.txt", "uq.json", "predictions.csv"):
        assert (out / name).stat().st_size > 0
    for sampling, n in (("bo", 20), ("uniform", 20)):
        samples = pd.read_csv(out / f"samples_{sampling}.csv")
        assert list(samples.columns) == ["valve", "storm", "y"] and len(samples) == n
        assert samples["storm"].between(0, 4).all()
    summary = json.loads((out / "uq.json").read_text())
    assert summary["config"]["budget"] == 20 and set(summary["seconds"]) == {"empirical", "bo", "uniform", "models"}
    assert any("simulations" in m for m in messages)


def test_samples_are_the_scenario_under_the_drawn_storm(small_run):
    _, result, _ = small_run
    with UncertainTheta(n_storms=5, max_workers=0) as env:
        s = result.samples["bo"].iloc[[0, 7, 19]]
        again = env.storm_values(s[["valve"]].to_numpy(), s["storm"].to_numpy())
    assert np.array_equal(again, s["y"].to_numpy())


def test_recommendation_meets_its_criterion_on_the_empirical_data(small_run):
    _, result, _ = small_run
    rec, outcomes, valves = result.recommendation, result.outcomes, result.valves
    upper = np.quantile(outcomes, rec.quantile, axis=1)
    assert rec.value == upper.min() and upper[list(valves).index(rec.valve)] == upper.min()
    for v in rec.meets:
        assert np.all(outcomes[list(valves).index(v)] <= 1.0)
    not_met = [v for v in valves if v not in rec.meets]
    assert all(np.any(outcomes[list(valves).index(v)] > 1.0) for v in not_met)
    assert rec.meets, "the default ensemble has openings that hold every storm"
    assert f"{rec.valve:.2f}" in rec.text
    assert rec.extra["mlhgp_bo"]["n_storms"] == 5


def test_noise_depends_on_the_valve_in_the_small_run(small_run):
    _, result, _ = small_run
    noise = result.noise
    assert noise["std_max"] > 3 * noise["std_median"]
    assert noise["std_min"] < noise["std_median"] / 4
    assert noise["valve_of_std_max"] < 0.1  # the closed valve floods by storm size


def test_rerun_reuses_the_grid_and_is_bit_identical(small_run, monkeypatch):
    out, first, _ = small_run
    messages = []
    with UncertainTheta(n_storms=5) as env:
        def refuse(*args, **kwargs):
            raise AssertionError("the cached grid should have been used")

        monkeypatch.setattr(env, "evaluate_storms", refuse)
        second = run_uq(env, out=out, config=SMALL, log=messages.append, progress=False)
    assert any("read from" in m for m in messages)
    assert np.array_equal(second.outcomes, first.outcomes)
    for sampling in ("bo", "uniform"):
        assert second.samples[sampling].equals(first.samples[sampling])
    assert second.metrics.equals(first.metrics)
    assert second.recommendation.text == first.recommendation.text


def test_read_uq_gives_back_the_run(small_run, tmp_path):
    from stormbo.uq import read_uq

    out, first, _ = small_run
    again = read_uq(out)
    assert np.array_equal(again.outcomes, first.outcomes) and np.array_equal(again.valves, first.valves)
    assert again.empirical.equals(first.empirical)
    for sampling in ("bo", "uniform"):
        assert np.array_equal(again.samples[sampling].to_numpy(), first.samples[sampling].to_numpy())
    for key, prediction in first.predictions.items():
        assert np.array_equal(again.predictions[key].to_numpy(), prediction.to_numpy())
    assert np.array_equal(again.metrics[["std_error", "coverage95"]].to_numpy(),
                          first.metrics[["std_error", "coverage95"]].to_numpy())
    assert again.recommendation.text == first.recommendation.text
    assert again.fits["bo"]["passes"] == first.fits["bo"]["passes"] >= 1
    assert np.allclose(again.metrics_sampled[["std_error", "coverage95"]].to_numpy(),
                       first.metrics_sampled[["std_error", "coverage95"]].to_numpy(), rtol=0, atol=1e-15)
    plot_uq(again)
    with pytest.raises(FileNotFoundError, match="uq.json is missing"):
        read_uq(tmp_path)


def test_other_ensemble_invalidates_the_cache(small_run, tmp_path):
    out, first, _ = small_run
    from stormbo.uq import empirical_outcomes

    messages = []
    with UncertainTheta(n_storms=5, seed=0, drain_hours=6.0) as env:
        grid = empirical_outcomes(env, valve_grid(3), tmp_path / "grid.csv", messages.append)
        assert grid.shape == (3, 5)
        again = empirical_outcomes(env, valve_grid(3), tmp_path / "grid.csv", messages.append)
    assert np.array_equal(grid, again) and "read from" in messages[-1] and "simulations" in messages[0]


def test_cli_uq(small_run, capsys):
    out, _, _ = small_run
    code = main(["uq", "--out", str(out), "--storms", "5", "--valves", "11", "--budget", "8", "--uniform", "6"])
    assert code == 0
    text = capsys.readouterr().out
    assert "std_error" in text and "mlhgp" in text and "read from" in text
    assert len(pd.read_csv(out / "samples_bo.csv")) == 8
    assert main(["uq", "--out", str(out), "--valves", "1"]) == 2
    assert "n_valves" in capsys.readouterr().err
