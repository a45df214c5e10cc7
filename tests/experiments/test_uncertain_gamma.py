"""The UncertainGamma experiment's steps (nominal, robust, report, figure) on two of its 20 storms
and budgets of 3: the same files as ``results/uncertain-gamma``, in seconds."""

import csv
import json

import numpy as np
import pytest

from stormbo.experiments import uncertain_gamma as ug
from stormbo.experiments.store import read, rows
from stormbo.scenarios.uncertain_gamma import UncertainGamma, gamma_storms, nominal_storm

TWO = gamma_storms()[[3, 6]]


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    """The three steps into one directory: BO on the design storm (seed 0, 3 simulations), BO on
    the CVaR over two storms (3 decisions), the report of both under the two storms."""
    out = tmp_path_factory.mktemp("uncertain-gamma")
    ug.run_nominal([0], budget=3, out=out)
    ug.run_robust(3, 0, out=out, storms=TWO)
    return out, ug.report(out=out, storms=TWO)


def test_cvar_is_the_mean_of_the_worst_outcomes():
    Z = np.random.default_rng(0).lognormal(size=(5, 20))
    for alpha, k in [(0.9, 2), (0.95, 1), (0.5, 10), (0.83, 4)]:  # k = ceil((1 - alpha) 20)
        assert ug.cvar(Z, alpha) == pytest.approx([np.mean(sorted(row)[-k:]) for row in Z], rel=1e-14)
    assert ug.cvar(Z, 0.0) == pytest.approx(Z.mean(axis=1), rel=1e-14)  # the whole ensemble: the mean
    assert np.array_equal(ug.cvar(Z, 0.99), Z.max(axis=1))  # a tail under one storm: the worst


def test_the_nominal_run_is_in_the_table_and_a_second_call_runs_nothing(experiment):
    out, _ = experiment
    run = rows(read(out), {"approach": "nominal-bo", "seed": 0})
    assert len(run) == 3 and not (out / "nominal-bo-0").exists()  # packed, its scratch directory gone
    with UncertainGamma(storms=nominal_storm(), max_workers=0) as env:  # the design storm, afresh
        again = env(run[list(env.decision_names)].to_numpy()).numpy().ravel()
    assert np.array_equal(again, run["y"].to_numpy())
    stamp = (out / "evaluations.csv.gz").stat().st_mtime_ns
    ug.run_nominal([0], budget=3, out=out)
    assert (out / "evaluations.csv.gz").stat().st_mtime_ns == stamp


def test_the_robust_search_logs_each_decisions_outcomes_and_their_cvar(experiment):
    out, _ = experiment
    with open(out / "robust_outcomes.csv", newline="") as f:
        header, *logged = list(csv.reader(f))
    assert header == ["O1", "O2", "O3", "O4", "cvar", *TWO.names]
    logged = np.array(logged, dtype=np.float64)
    assert len(logged) == 3
    with UncertainGamma(storms=TWO, max_workers=0) as env:  # each storm on its own
        for k in range(2):
            assert np.array_equal(env.storm_values(logged[:, :4], k), logged[:, 5 + k])
    assert np.array_equal(logged[:, 4], logged[:, 5:].max(axis=1))  # CVaR_0.9 of two storms: the worse
    run = rows(read(out), {"approach": "robust-bo"})
    assert np.array_equal(run["y"].to_numpy(), logged[:, 4])
    x, z, n = ug.robust_best(out)
    best = int(np.argmin(logged[:, 4]))
    assert np.array_equal(x, logged[best, :4]) and np.array_equal(z, logged[best, 5:]) and n == len(logged)


def test_the_report_puts_both_decisions_under_every_storm(experiment):
    out, summary = experiment
    assert json.loads((out / "summary.json").read_text()) == summary
    assert summary["n_storms"] == 2 and summary["robust_decisions_searched"] == 3
    robust, nominal = summary["rows"]
    assert (robust["approach"], nominal["approach"], nominal["seed"]) == ("robust-bo", "nominal-bo", 0)
    assert robust["x"] == ug.robust_best(out)[0].tolist()
    design = rows(read(out), {"approach": "nominal-bo", "seed": 0})["y"]
    assert nominal["design_storm"] == design.min()  # its decision is its best under the design storm
    for row in summary["rows"]:
        z = np.array(row["outcomes"])
        assert (row["cvar"], row["mean"], row["worst"]) == (z.max(), pytest.approx(z.mean(), rel=1e-14), z.max())
        flooded = np.array(row["flooded_steps"])
        assert row["storms_met"] == int((flooded == 0).sum())
        assert row["flooded_storms"] == [TWO.names[k] for k in np.flatnonzero(flooded > 0)]
        assert row["storms_drained"] == row["basins_left_wet"].count(0)
    text = (out / "summary.md").read_text()
    assert "over the 2 storms" in text and "worst 1 outcomes" in text
    assert "3 decisions x 2 storms = 6 simulations" in text and text.count("/2 |") == 4


def test_the_figure_of_the_storms_is_a_png(tmp_path):
    path = ug.figure(tmp_path / "storms.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
