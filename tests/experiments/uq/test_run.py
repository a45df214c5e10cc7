import json
import shutil

import numpy as np
import pandas as pd
import pytest
from scipy.stats import norm

from stormbo.cli import main
from stormbo.experiments.store import read, rows
from stormbo.experiments.uq import UQConfig, plot_uq, read_table, read_uq, run_uq, valve_grid
from stormbo.models import MODELS
from stormbo.scenarios import UncertainTheta
from tests.experiments.uq.test_metrics import _metrics_by_loop
from tests.experiments.uq.test_recommendation import _quantile

SMALL = UQConfig(n_valves=11, budget=12, n_uniform=12, seed=0, risk_budget=6)  # BO after its 5 Sobol points
FILES = ("empirical.csv", "empirical_outcomes.csv", "samples_bo.csv", "samples_uniform.csv", "predictions.csv",
         "metrics.csv", "metrics_sampled.csv", "recommendation.txt")


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("uq")
    messages = []
    with UncertainTheta(n_storms=5) as env:
        result = run_uq(env, out=out, config=SMALL, log=messages.append, progress=False)
    return out, result, messages


def test_the_files_agree_with_each_other(small_run):
    out, result, messages = small_run
    header, table = read_table(out / "empirical_outcomes.csv")
    assert header == ["valve"] + [f"storm_{k:02d}" for k in range(5)]
    valves, outcomes = table[:, 0], table[:, 1:]
    assert valves.tolist() == valve_grid(11).tolist() and np.array_equal(outcomes, result.outcomes)
    predictions = pd.read_csv(out / "predictions.csv")
    assert list(predictions.columns) == ["model", "sampling", "valve", "mean", "std", "noise_std"]
    assert len(predictions) == len(MODELS) * 2 * 11
    samples = {s: pd.read_csv(out / f"samples_{s}.csv") for s in ("bo", "uniform")}
    for frame in samples.values():
        assert list(frame.columns) == ["valve", "storm", "y"] and len(frame) == 12
        assert set(frame["storm"]) <= set(range(5))
    # every metric is the loop's, on the predictions and outcomes written beside it
    metrics = pd.read_csv(out / "metrics.csv")
    assert sorted(zip(metrics["model"], metrics["sampling"])) == sorted(
        (m, s) for m in MODELS for s in ("bo", "uniform"))
    for row in metrics.itertuples():
        p = predictions[(predictions["model"] == row.model) & (predictions["sampling"] == row.sampling)]
        std_error, coverage = _metrics_by_loop(p.reset_index(drop=True), outcomes)
        assert row.std_error == pytest.approx(std_error, rel=1e-12) and row.coverage95 == coverage
    sampled = pd.read_csv(out / "metrics_sampled.csv")
    assert len(sampled) > 0  # BO's samples cover openings
    for row in sampled.itertuples():
        X = samples[row.sampling]["valve"].to_numpy()
        covered = [sum(abs(v - x) <= 0.02 + 1e-12 for x in X) >= 3 for v in valves]
        assert row.n_valves == sum(covered) > 0
        p = predictions[(predictions["model"] == row.model) & (predictions["sampling"] == row.sampling)]
        std_error, coverage = _metrics_by_loop(p.reset_index(drop=True), outcomes, covered)
        assert row.std_error == pytest.approx(std_error, rel=1e-12) and row.coverage95 == coverage
    summary = json.loads((out / "uq.json").read_text())
    assert summary["config"]["budget"] == 12 and set(summary["seconds"]) == {"empirical", "bo", "uniform", "models", "risk_bo"}
    assert (out / "recommendation.txt").read_text() == result.recommendation.text + "\n"
    assert "empirical grid: 55 simulations" in messages[0]


def test_risk_aware_bo_beside_the_grid(small_run):
    out, result, messages = small_run
    decision = result.recommendation.extra["risk_bo"]
    history = rows(read(out), {"approach": "risk-bo"})  # its run kept in the experiment's table
    assert len(history) == 6 and decision["simulations"] == 6
    assert decision["valve"] in history["1"].to_numpy()  # an evaluated opening (of valve 1)
    # CVaR_0.9 over 5 equiprobable storms is the worst storm's outcome (a tail of half a storm)
    with UncertainTheta(n_storms=5, max_workers=0) as env:
        truth = env.evaluate_storms(np.array([[decision["valve"]]]))[0]
    assert decision["empirical"] == pytest.approx(truth.max(), rel=1e-12)
    assert decision["storms_met"] == int((truth <= 1.0).sum())
    worst = result.outcomes.max(axis=1)
    assert decision["grid_best"] == pytest.approx(worst.min(), rel=1e-12)
    assert decision["grid_best_valve"] == result.valves[int(np.argmin(worst))]
    assert decision["gap"] == pytest.approx(truth.max() / worst.min() - 1.0, rel=1e-9)
    assert f"recommends {decision['valve']:.3f}" in (out / "recommendation.txt").read_text()
    assert read_uq(out).recommendation.extra["risk_bo"] == decision
    assert any(m.startswith("risk-aware BO (6 simulations)") for m in messages)


def test_samples_are_the_scenario_under_the_drawn_storm(small_run):
    _, result, _ = small_run
    with UncertainTheta(n_storms=5, max_workers=0) as env:
        for sampling in ("bo", "uniform"):
            s = result.samples[sampling].iloc[[0, 7, 11]]
            again = env.storm_values(s[["valve"]].to_numpy(), s["storm"].to_numpy())
            assert np.array_equal(again, s["y"].to_numpy())


def test_recommendations_against_the_outcomes(small_run):
    _, result, _ = small_run
    rec, outcomes, valves = result.recommendation, result.outcomes, list(result.valves)
    upper = [_quantile(row, rec.quantile) for row in outcomes]
    assert rec.value == pytest.approx(min(upper), rel=1e-14) and upper[valves.index(rec.valve)] == pytest.approx(rec.value)
    assert rec.meets == [v for v, row in zip(valves, outcomes) if all(x <= 1.0 for x in row)]
    assert rec.meets, "the default ensemble has openings that hold every storm"
    by_model = result.model_recommendation
    p = result.predictions[("mlhgp", "bo")]
    predicted = p["mean"] + norm.ppf(rec.quantile) * p["std"]
    assert by_model["valve"] == valves[int(np.argmin(predicted))]
    assert by_model["storms_met"] == sum(x <= 1.0 for x in outcomes[valves.index(by_model["valve"])])
    assert rec.extra["mlhgp_bo"] == by_model
    assert (f"The MLH-GP fitted to the 12 BO evaluations recommends {by_model['valve']:.2f} "
            f"(predicted 95% quantile {by_model['predicted_quantile']:.4f}; empirically "
            f"{by_model['empirical_quantile']:.4f}, meeting the objective under "
            f"{by_model['storms_met']} of 5 storms). Risk-aware BO") in rec.text


def test_noise_depends_on_the_valve_in_the_small_run(small_run):
    _, result, _ = small_run
    noise = result.noise
    assert noise["std_max"] > 3 * noise["std_median"]
    assert noise["std_min"] < noise["std_median"] / 4
    assert noise["valve_of_std_max"] < 0.1  # the closed valve floods by storm size


def test_rerun_reads_the_grid_and_writes_the_same_bytes(small_run):
    out, first, _ = small_run
    before = {name: (out / name).read_bytes() for name in FILES}
    stamp = (out / "empirical_outcomes.csv").stat().st_mtime_ns
    messages = []
    with UncertainTheta(n_storms=5) as env:
        run_uq(env, out=out, config=SMALL, log=messages.append, progress=False)
    assert "read from" in messages[0] and (out / "empirical_outcomes.csv").stat().st_mtime_ns == stamp
    for name in FILES:
        assert (out / name).read_bytes() == before[name], name


def test_read_uq_gives_back_the_run(small_run):
    out, first, _ = small_run
    again = read_uq(out)
    assert np.array_equal(again.outcomes, first.outcomes) and np.array_equal(again.valves, first.valves)
    assert again.empirical.equals(first.empirical)
    for sampling in ("bo", "uniform"):
        assert again.samples[sampling].equals(first.samples[sampling])
    assert list(again.predictions) == list(first.predictions)
    for key, prediction in first.predictions.items():
        assert again.predictions[key].equals(prediction)
    assert again.metrics.equals(first.metrics) and again.metrics_sampled.equals(first.metrics_sampled)
    assert again.recommendation == first.recommendation and again.fits == first.fits


def test_plot_uq_draws_each_model_and_sampling(small_run):
    import matplotlib.pyplot as plt

    _, result, _ = small_run
    fig = plot_uq(result)
    axes = fig.axes
    assert len(axes) == 2 * len(MODELS)
    metrics = result.metrics.set_index(["model", "sampling"])
    for ax, (model, sampling) in zip(axes, [(m, s) for m in MODELS for s in ("uniform", "bo")]):
        m = metrics.loc[(model, sampling)]
        assert ax.get_title().endswith(f"{sampling} sampling: std error {m['std_error']:.2f}, "
                                       f"coverage {m['coverage95']:.2f}")
        mean_line, points = ax.get_lines()
        assert np.array_equal(mean_line.get_ydata(), result.predictions[(model, sampling)]["mean"].to_numpy())
        assert np.array_equal(points.get_ydata(), result.samples[sampling]["y"].to_numpy())
    plt.close(fig)


def test_bad_input_is_refused_before_anything_runs(tmp_path):
    for bad in [dict(budget=0), dict(n_uniform=1), dict(n_init=1), dict(n_valves=1), dict(seed=-1),
                dict(budget=3, n_init=5), dict(quantile=1.0), dict(tolerance=-0.1), dict(input_warping=1),
                dict(risk_budget=1), dict(risk_alpha=1.0)]:
        field = next(iter(bad)) if "n_init" not in bad else "n_init"
        with pytest.raises(ValueError, match=field):
            run_uq(config=UQConfig(**bad), out=tmp_path / "never")
    assert not (tmp_path / "never").exists()
    with pytest.raises(TypeError, match="UncertainTheta"):
        run_uq(env="theta", out=tmp_path / "never")


def test_cli_uq(small_run, tmp_path, capsys):
    out, _, _ = small_run
    for name in ("empirical_outcomes.csv", "empirical_outcomes.json"):  # the grid of the small run, reused
        shutil.copy(out / name, tmp_path / name)
    code = main(["uq", "--out", str(tmp_path), "--storms", "5", "--valves", "11", "--budget", "8", "--uniform", "6",
                 "--risk-budget", "0"])
    assert code == 0
    text = capsys.readouterr().out
    assert "std_error" in text and "mlhgp" in text and "read from" in text
    assert len(pd.read_csv(tmp_path / "samples_bo.csv")) == 8 and len(pd.read_csv(tmp_path / "samples_uniform.csv")) == 6
    assert main(["uq", "--out", str(tmp_path), "--valves", "1"]) == 2
    assert "n_valves" in capsys.readouterr().err
