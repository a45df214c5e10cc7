import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stormbo.experiments.uq import (
    UQConfig,
    UQResult,
    empirical_summary,
    read_table,
    read_uq,
    risk_aware,
    sampled_valves,
    samples_frame,
    uq_metrics,
    valve_grid,
    write_table,
    write_uq,
)
from stormbo.experiments.uq.figure import write_figures
from stormbo.scenarios import UncertainTheta
from stormbo.storms.ensemble import StormEnsemble

RESULTS = Path(__file__).resolve().parents[3] / "results" / "uq"

# floats whose shortest repr is long, subnormal, huge, negative zero, or not a short decimal
AWKWARD = np.array([0.1 + 0.2, 1 / 3, math.pi, np.nextafter(1.0, 2.0), 5e-324, 1e-300, 1.7976931348623157e308,
                    1e16, 123456789012345678.0, -0.0, 1.2345678901234567e-7, 0.07])


def test_tables_read_back_bit_for_bit(tmp_path):
    values = np.column_stack([AWKWARD, AWKWARD[::-1], np.random.default_rng(0).standard_normal(len(AWKWARD))])
    write_table(tmp_path / "t.csv", ["a", "b", "storm_00"], values)
    header, back = read_table(tmp_path / "t.csv")
    assert header == ["a", "b", "storm_00"] and back.dtype == np.float64
    assert back.tobytes() == values.tobytes()  # the bits, signed zero included


def test_read_table_names_the_file_it_cannot_read(tmp_path):
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(ValueError, match="empty.csv is empty"):
        read_table(tmp_path / "empty.csv")
    (tmp_path / "words.csv").write_text("valve,storm_00\n0.1,high\n")
    with pytest.raises(ValueError, match="words.csv: not a numeric table"):
        read_table(tmp_path / "words.csv")


def _random_result(n_valves=6, n_storms=4, n=7, seed=0):
    """A UQResult of random floats (AWKWARD ones among them), as run_uq would assemble it."""
    rng = np.random.default_rng(seed)
    valves = valve_grid(n_valves)
    outcomes = 1.0 + rng.gamma(0.5, 0.1, (n_valves, n_storms))
    outcomes[0, : min(n_storms, 3)] = AWKWARD[:3]
    samples = {}
    for s in ("bo", "uniform"):
        y = 1.0 + rng.random(n)
        y[:3] = AWKWARD[:3]
        samples[s] = samples_frame(rng.random((n, 1)), rng.integers(0, n_storms, n), y)
    predictions = {(m, s): pd.DataFrame({"valve": valves, "mean": rng.random(n_valves), "std": rng.random(n_valves),
                                         "noise_std": rng.random(n_valves) / 3})
                   for s in ("uniform", "bo") for m in ("gp", "mlhgp")}
    metrics = pd.DataFrame([{"model": m, "sampling": s, **uq_metrics(p, outcomes)} for (m, s), p in predictions.items()])
    metrics_sampled = pd.DataFrame(
        [{"model": m, "sampling": s, "n_valves": 2, **uq_metrics(p, outcomes, np.arange(n_valves) < 2)}
         for (m, s), p in predictions.items()])
    rec = risk_aware(valves, outcomes)
    rec.extra["mlhgp_bo"] = {"valve": 0.2, "predicted_quantile": 1.1, "empirical_quantile": 1.2, "storms_met": 1,
                             "n_storms": n_storms}
    fits = {s: {"passes": 3, "converged": True, "changes": [0.3, 0.1, 0.01]} for s in ("uniform", "bo")}
    return UQResult(valves, outcomes, empirical_summary(valves, outcomes), samples, predictions, metrics,
                    {"std_min": 0.0, "levene_p": 0.5}, rec, rec.extra["mlhgp_bo"],
                    {"empirical": 1.5, "bo": 2.0, "uniform": 0.5, "models": 3.0}, fits, metrics_sampled)


def test_write_then_read_gives_back_the_result_bit_for_bit(tmp_path):
    result = _random_result()
    with UncertainTheta(n_storms=4) as env:  # nothing is simulated: only its storms and names are written
        write_table(tmp_path / "empirical_outcomes.csv", ["valve", *env.storms.names],
                    np.column_stack([result.valves, result.outcomes]))
        write_uq(tmp_path, result, UQConfig(n_valves=6), env)
        write_figures(tmp_path, result, env)
    back = read_uq(tmp_path)
    assert back.valves.tobytes() == result.valves.tobytes() and back.outcomes.tobytes() == result.outcomes.tobytes()
    for name in ("empirical", "metrics", "metrics_sampled"):
        assert getattr(back, name).equals(getattr(result, name)), name
    assert back.samples.keys() == result.samples.keys()
    for sampling, frame in result.samples.items():
        assert back.samples[sampling].equals(frame)
    assert list(back.predictions) == list(result.predictions)
    for key, frame in result.predictions.items():
        assert back.predictions[key].equals(frame), key
    assert back.recommendation == result.recommendation
    assert back.model_recommendation == result.model_recommendation
    assert back.noise == result.noise and back.seconds == result.seconds and back.fits == result.fits
    summary = json.loads((tmp_path / "uq.json").read_text())
    assert summary["config"]["n_valves"] == 6 and summary["scenario"].startswith("UncertainTheta(")
    assert (tmp_path / "recommendation.txt").read_text() == result.recommendation.text + "\n"
    for name in ("fig6.png", "storms.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_read_uq_names_the_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="uq.json is missing"):
        read_uq(tmp_path)
    (tmp_path / "uq.json").write_text("{}")
    with pytest.raises(FileNotFoundError, match="empirical_outcomes.csv is missing"):
        read_uq(tmp_path)


@pytest.mark.skipif(not (RESULTS / "uq.json").exists(), reason="results/uq is not in this checkout")
def test_the_committed_results_read_back_and_agree_with_themselves():
    result = read_uq(RESULTS)
    summary = json.loads((RESULTS / "uq.json").read_text())
    n_valves, n_storms = result.outcomes.shape
    assert n_valves == summary["config"]["n_valves"]
    assert n_storms == StormEnsemble.from_csv(RESULTS / "storms.csv").n_storms
    assert result.valves.tolist() == valve_grid(n_valves).tolist()
    for sampling in ("bo", "uniform"):
        assert len(result.samples[sampling]) == summary["config"]["budget" if sampling == "bo" else "n_uniform"]
    # the metrics on disk are the metrics of the predictions and outcomes on disk
    for row in result.metrics.itertuples():
        again = uq_metrics(result.predictions[(row.model, row.sampling)], result.outcomes)
        assert again == {"std_error": row.std_error, "coverage95": row.coverage95}
    for row in result.metrics_sampled.itertuples():
        covered = sampled_valves(result.valves, result.samples[row.sampling]["valve"].to_numpy())
        assert covered.sum() == row.n_valves
        again = uq_metrics(result.predictions[(row.model, row.sampling)], result.outcomes, covered)
        assert again == {"std_error": row.std_error, "coverage95": row.coverage95}
    # the empirical summary and the recommendation on disk are those of the outcomes on disk
    # (to the last bits: numpy's reductions round differently from machine to machine)
    for i, row in enumerate(result.outcomes):
        mean = math.fsum(row) / len(row)
        assert result.empirical["mean"][i] == pytest.approx(mean, rel=1e-14)
        assert result.empirical["std"][i] == pytest.approx(math.sqrt(math.fsum((row - mean) ** 2) / len(row)), rel=1e-13)
    rec = risk_aware(result.valves, result.outcomes, summary["config"]["quantile"], summary["config"]["tolerance"])
    assert (rec.valve, rec.value, rec.meets, rec.ranges) == (result.recommendation.valve, result.recommendation.value,
                                                            result.recommendation.meets, result.recommendation.ranges)
    assert result.recommendation.text.startswith(
        f"{rec.text} The MLH-GP fitted to the {summary['config']['budget']} BO evaluations")
