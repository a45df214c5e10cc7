import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import norm

from stormbo.experiments.uq import fit_model, predict, sampled_valves, uq_metrics, valve_grid
from stormbo.experiments.uq.metrics import Z95
from stormbo.models import MODELS


def _metrics_by_loop(prediction, outcomes, where=None):
    """std_error and coverage95 as the module docstring defines them, one opening at a time."""
    z = norm.ppf(0.975)
    gaps, stds, inside, total = [], [], 0, 0
    for i, row in enumerate(outcomes):
        if where is not None and not where[i]:
            continue
        s = math.sqrt(sum((x - sum(row) / len(row)) ** 2 for x in row) / len(row))
        gaps.append(abs(prediction["noise_std"][i] - s))
        stds.append(s)
        for x in row:
            inside += abs(x - prediction["mean"][i]) <= z * prediction["std"][i]
            total += 1
    return (sum(gaps) / len(gaps)) / (sum(stds) / len(stds)), inside / total


def test_z95_is_the_normal_quantile():
    assert Z95 == pytest.approx(norm.ppf(0.975), rel=1e-15)


def test_metrics_against_a_loop():
    rng = np.random.default_rng(0)
    outcomes = 2.0 + rng.gamma(1.5, 0.2, size=(15, 12))
    prediction = pd.DataFrame({"valve": valve_grid(15), "mean": 2.3 + 0.05 * rng.standard_normal(15),
                               "std": rng.uniform(0.05, 0.5, 15), "noise_std": rng.uniform(0.05, 0.4, 15)})
    std_error, coverage = _metrics_by_loop(prediction, outcomes)
    m = uq_metrics(prediction, outcomes)
    assert m["std_error"] == pytest.approx(std_error, rel=1e-12)
    assert m["coverage95"] == coverage and 0.1 < coverage < 0.9  # neither all in nor all out
    where = rng.random(15) < 0.5
    std_error, coverage = _metrics_by_loop(prediction, outcomes, where)
    m = uq_metrics(prediction, outcomes, where)
    assert m["std_error"] == pytest.approx(std_error, rel=1e-12) and m["coverage95"] == coverage


def test_the_true_noise_scores_zero_and_covers_95_percent():
    rng = np.random.default_rng(0)
    s = np.linspace(0.1, 1.0, 50)
    outcomes = 3.0 + s[:, None] * rng.standard_normal((50, 400))
    s_emp = outcomes.std(axis=1)
    exact = pd.DataFrame({"valve": np.linspace(0, 1, 50), "mean": 3.0, "std": s, "noise_std": s_emp})
    m = uq_metrics(exact, outcomes)
    assert m["std_error"] == 0.0
    # 20,000 Gaussian draws inside their own 95% interval: binomial sd 0.0015, bound at 4 sd
    assert abs(m["coverage95"] - 0.95) < 4 * math.sqrt(0.95 * 0.05 / outcomes.size)
    # one noise level for all: wrong by the mean absolute deviation of s, relative to its mean
    flat = exact.assign(noise_std=s_emp.mean())
    assert uq_metrics(flat, outcomes)["std_error"] == pytest.approx(
        np.mean(np.abs(s_emp - s_emp.mean())) / s_emp.mean(), rel=1e-12)


def test_metrics_refuse_bad_input_and_say_when_undefined():
    outcomes = np.ones((4, 3))
    prediction = pd.DataFrame({"valve": valve_grid(4), "mean": 1.0, "std": 0.1, "noise_std": 0.1})
    m = uq_metrics(prediction, outcomes)
    assert math.isnan(m["std_error"]) and m["coverage95"] == 1.0  # no spread anywhere: nothing to compare to
    with pytest.raises(ValueError, match="3 predictions for 4 valve positions"):
        uq_metrics(prediction.iloc[:3], outcomes)
    with pytest.raises(ValueError, match="non-empty mask"):
        uq_metrics(prediction, outcomes, np.zeros(4, dtype=bool))
    with pytest.raises(ValueError, match="non-empty mask"):
        uq_metrics(prediction, outcomes, np.ones(3, dtype=bool))


def test_sampled_valves_against_a_loop():
    valves = valve_grid(101)
    X = np.random.default_rng(5).beta(0.5, 2.0, size=60)
    covered = sampled_valves(valves, X[:, None])
    expected = [sum(abs(v - x) <= 0.02 + 1e-12 for x in X) >= 3 for v in valves]
    assert covered.tolist() == expected and 5 < sum(expected) < 100
    # an opening 0.02 from three samples is covered (the grid is decimal, the samples too)
    assert sampled_valves(valve_grid(11), np.array([0.48, 0.5, 0.52, 0.9])).tolist() == [
        v == 0.5 for v in valve_grid(11)]


def test_fit_model_takes_its_classes_from_the_models_table():
    rng = np.random.default_rng(0)
    X = rng.random((80, 1))
    y = 2.0 + 0.5 * X[:, 0] + 0.1 * rng.standard_normal(80)
    model = fit_model("gp", X, y, seed=0)
    assert type(model) is MODELS["gp"]
    p = predict(model, valve_grid(11))
    assert list(p.columns) == ["valve", "mean", "std", "noise_std"] and p["valve"].tolist() == valve_grid(11).tolist()
    # the noise std of 0.1 is learned: its MLE from 80 points has a relative sd of about 8%
    assert p["noise_std"].to_numpy() == pytest.approx(0.1, rel=0.3)
    assert np.allclose(p["mean"], 2.0 + 0.5 * p["valve"], atol=0.1)
    with pytest.raises(ValueError, match=r"model must be one of \['gp', 'mlhgp'"):
        fit_model("hgp", X, y)


def test_predict_adds_the_noise_to_the_latent_variance():
    import torch

    rng = np.random.default_rng(1)
    X = rng.random((100, 1))
    y = 1.0 + (0.02 + 0.3 * X[:, 0]) * rng.standard_normal(100)
    model = fit_model("mlhgp", X, y, seed=0)
    assert type(model) is MODELS["mlhgp"]
    valves = valve_grid(21)
    p = predict(model, valves)
    grid = torch.tensor(valves[:, None], dtype=torch.double)
    with torch.no_grad():
        latent = model.posterior(grid).variance.reshape(-1).numpy()  # BoTorch's posterior of f, without noise
    assert np.allclose(p["std"] ** 2 - p["noise_std"] ** 2, latent, rtol=1e-6, atol=1e-12)
    # the noise grows with the opening (sd 0.02 to 0.32): learned, not constant
    noise = p.set_index("valve")["noise_std"]
    assert noise[0.9] > 2.0 * noise[0.1]
