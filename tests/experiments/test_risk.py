"""The risk experiment: each approach's run kept in the experiment's table, its decision under
every storm in ``truth.csv``, resumed (and skipped when done) from those two alone."""

import csv
import itertools
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import wilcoxon

from stormbo.experiments import risk
from stormbo.experiments.store import read


def test_runs_land_in_the_table_and_truth_and_a_second_call_runs_nothing(tmp_path, monkeypatch):
    out = tmp_path / "risk"
    truth = risk.run("theta", [0], ["risk-bo"], budget=6, out=out)
    assert len(truth) == 1 and not (out / "theta" / "risk-bo-0").exists()  # a finished run lives in the table
    row = truth.iloc[0]
    outcomes = row[[f"storm_{k:02d}" for k in range(int(row["n_storms"]))]].to_numpy(dtype=float)
    worst = np.sort(outcomes)[::-1][: int(np.ceil(0.1 * len(outcomes) - 1e-9))]  # CVaR_0.9 of 20 storms: the worst 2
    assert abs(row["cvar"] - worst.mean()) <= 1e-12 * worst.mean()
    experiment = read(out)
    (record,) = experiment.runs
    assert record["key"] == {"problem": "uncertain-theta", "approach": "risk-bo", "optimizer": "risk-bo", "seed": 0}
    assert record["decision"] == ["1", "storm"] and len(experiment.frame) == 6
    assert row["1"] == record["result"]["recommended_x"][0]
    monkeypatch.setattr(risk, "run_one", lambda *args, **kwargs: (_ for _ in ()).throw(AssertionError("ran")))
    again = risk.run("theta", [0], ["risk-bo"], budget=6, out=out)
    assert again.equals(pd.read_csv(out / risk.TRUTH)) and len(again) == 1


# --- the reading and the tables of the committed experiment (results/risk, results/uq) ---------------------------

RESULTS = Path(__file__).resolve().parents[2] / "results"
RISK, UQ = RESULTS / "risk", RESULTS / "uq"
STORMS = [f"storm_{k:02d}" for k in range(20)]


def _cvar90(outcomes):
    """CVaR_0.9 of 20 equiprobable storms by hand: the mean of the worst 10%, i.e. of the worst 2."""
    worst = sorted(outcomes, reverse=True)[:2]
    return (worst[0] + worst[1]) / 2


def _truth(problem):
    truth = pd.read_csv(RISK / risk.TRUTH)
    assert not truth.duplicated(["problem", "approach", "seed"]).any()  # one row a run: no averaging hides in a pivot
    return truth[truth.problem == problem].reset_index(drop=True)


def _pairs(rows, approach):
    """risk-bo's and ``approach``'s empirical CVaR on the seeds both ran, by a loop over the seeds."""
    cvar = {(r.approach, r.seed): r.cvar for r in rows.itertuples()}
    seeds = sorted(s for (a, s) in cvar if a == "risk-bo" and ("risk-bo", s) in cvar and (approach, s) in cvar)
    return [cvar["risk-bo", s] for s in seeds], [cvar[approach, s] for s in seeds]


def _reach_by_loop(frame, truth, grid, outcomes):
    """``sims_to_reach`` as its docstring says, one evaluation at a time."""
    cvar = [_cvar90(row) for row in outcomes]
    best = min(cvar)
    good = [c <= 1.01 * best and sum(v <= 1.0 for v in row) >= 0.95 * len(row) for c, row in zip(cvar, outcomes)]
    found = []
    for r in truth.itertuples():
        run = frame[(frame.problem == r.problem) & (frame.approach == r.approach) & (frame.seed == r.seed)]
        if r.approach == "mlhgp-bo" or run.empty:
            found.append(math.nan)
            continue
        per = len(outcomes[0]) if r.approach == "mean-bo" else 1
        reached = math.inf
        for i, x in enumerate(run.sort_values("evaluation")["1"]):
            nearest = min(range(len(grid)), key=lambda j: abs(x - grid[j]))
            if good[nearest]:
                reached = (i + 1) * per
                break
        found.append(reached)
    return found


def test_read_theta_grid_is_the_committed_101_openings_by_20_storms():
    """The grid read as the csv module reads it: openings 0, 0.01, ..., 1 and one column a storm;
    the risk experiment's fresh simulations of mlhgp-bo's grid decisions reproduce its rows exactly."""
    grid, outcomes = risk.read_theta_grid(UQ)
    with open(UQ / "empirical_outcomes.csv", newline="") as f:
        header, *lines = list(csv.reader(f))
    assert header == ["valve"] + STORMS
    assert np.array_equal(grid, [float(line[0]) for line in lines])
    assert np.array_equal(outcomes, [[float(v) for v in line[1:]] for line in lines])
    assert outcomes.shape == (101, 20) and np.allclose(grid, np.arange(101) / 100, rtol=0, atol=1e-12)
    mlhgp = _truth("uncertain-theta").query("approach == 'mlhgp-bo'")
    assert len(mlhgp) > 0
    for _, r in mlhgp.iterrows():
        j = int(np.argmin(np.abs(grid - r["1"])))  # column "1": the opening of P1
        assert abs(grid[j] - r["1"]) < 1e-12
        assert np.array_equal(outcomes[j], r[STORMS].to_numpy(dtype=float))


def test_read_theta_grid_drops_the_valve_column_wherever_it_is(tmp_path):
    """A hand-written table with the openings in the middle column: they are the grid, the rest the outcomes."""
    (tmp_path / "empirical_outcomes.csv").write_text("storm_00,valve,storm_01\n3.5,0.0,4.0\n1.25,0.5,2.0\n")
    grid, outcomes = risk.read_theta_grid(tmp_path)
    assert grid.tolist() == [0.0, 0.5] and outcomes.tolist() == [[3.5, 4.0], [1.25, 2.0]]


def test_paired_counts_the_seeds_risk_bo_wins_and_is_scipys_wilcoxon_on_the_pairs():
    """Every approach of both scenarios against risk-bo: "k/n" by a loop over the seeds and the p of
    scipy's paired Wilcoxon on those pairs (NaN when every pair is tied)."""
    checked = 0
    for problem in ("uncertain-theta", "uncertain-gamma"):
        rows = _truth(problem)
        for approach in sorted(set(rows.approach) - {"risk-bo"}):
            a, b = _pairs(rows, approach)
            wins = sum(y > x for x, y in zip(a, b))
            tied = all(x == y for x, y in zip(a, b))
            expected = math.nan if len(a) < 2 or tied else wilcoxon(a, b).pvalue
            text, p = risk.paired(rows, approach)
            assert text == f"{wins}/{len(a)}"
            assert p == pytest.approx(expected, rel=1e-12, nan_ok=True)
            checked += 1
    assert checked == 8


def test_paired_p_is_the_exact_signed_rank_tail_when_risk_bo_wins_every_seed():
    """n pairs all of one sign, no ties: the exact two-sided signed-rank p is 2 / 2^n (the one
    arrangement of signs as extreme, on either side). Gamma's nominal-bo loses all 10 seeds."""
    a, b = _pairs(_truth("uncertain-gamma"), "nominal-bo")
    assert len(a) == 10 and all(y > x for x, y in zip(a, b))
    assert len({abs(y - x) for x, y in zip(a, b)}) == 10  # no tied differences: the exact distribution applies
    assert _exact_signed_rank_p(a, b) == 2 / 2**10
    assert risk.paired(_truth("uncertain-gamma"), "nominal-bo") == ("10/10", 2 / 2**10)


def test_paired_without_a_comparison_is_empty_or_nan():
    """risk-bo against itself, a frame without risk-bo, one shared seed, identical decisions: no p."""
    frame = pd.DataFrame({"approach": ["risk-bo", "risk-bo", "a", "a", "b"], "seed": [0, 1, 0, 1, 0],
                          "cvar": [1.0, 2.0, 1.0, 2.0, 5.0]})
    text, p = risk.paired(frame, "risk-bo")
    assert text == "" and math.isnan(p)
    text, p = risk.paired(frame[frame.approach != "risk-bo"], "a")
    assert text == "" and math.isnan(p)
    text, p = risk.paired(frame, "a")  # identical on both seeds
    assert text == "0/2" and math.isnan(p)
    text, p = risk.paired(frame, "b")  # one seed in common
    assert text == "1/1" and math.isnan(p)


def test_sims_to_reach_on_a_hand_made_grid():
    """Four openings, two storms (CVaR_0.9 of two: the worse one), only 0.5 good (lowest CVaR, 0.95, and met
    under both; 0.25 is met too but its 0.96 is 1.05% above): a run reaches it at its first evaluation
    nearest 0.5; mean-bo's evaluation costs every storm; a run that never gets there is inf; mlhgp-bo and
    a run missing from the table are NaN."""
    grid = np.array([0.0, 0.25, 0.5, 1.0])
    outcomes = np.array([[3.0, 0.5], [0.5, 0.96], [0.9, 0.95], [2.0, 2.0]])
    frame = pd.DataFrame({"problem": "p", "approach": ["risk-bo"] * 4 + ["mean-bo"] * 2 + ["risk-bo-random"] * 2,
                          "seed": 0, "evaluation": [4, 1, 3, 2, 1, 2, 1, 2],
                          "1": [0.45, 0.9, 0.74, 0.2, 0.1, 0.6, 0.0, 1.0]})
    truth = pd.DataFrame({"problem": "p", "approach": ["risk-bo", "mean-bo", "risk-bo-random", "mlhgp-bo", "risk-bo"],
                          "seed": [0, 0, 0, 0, 1]})
    found = risk.sims_to_reach(frame, truth, grid, outcomes)
    # risk-bo in evaluation order: 0.9, 0.2 (nearest 0.25), 0.74 (nearest 0.5: the 3rd), 0.45
    assert found[:3] == [3.0, 2 * 2.0, math.inf] and math.isnan(found[3]) and math.isnan(found[4])


def test_sims_to_reach_on_the_committed_theta_runs_matches_a_plain_loop():
    """Every theta run of results/risk, against a loop over its evaluations and a hand CVaR of the grid."""
    grid, outcomes = risk.read_theta_grid(UQ)
    frame, rows = read(RISK).frame.query("problem == 'uncertain-theta'"), _truth("uncertain-theta")
    found = risk.sims_to_reach(frame, rows, grid, outcomes)
    expected = _reach_by_loop(frame, rows, grid, outcomes)
    assert len(found) == len(rows) and set(rows.approach) >= {"risk-bo", "mean-bo", "mlhgp-bo"}
    np.testing.assert_array_equal(found, expected)  # NaN (mlhgp-bo) equal to NaN, inf to inf
    reached = [v for v in found if np.isfinite(v)]
    assert reached and all(v >= 1 for v in reached)


def _theta_rows():
    """Theta's truth with the columns the theta table reads, each computed here by hand."""
    rows = _truth("uncertain-theta")
    grid, outcomes = risk.read_theta_grid(UQ)
    best = min(_cvar90(row) for row in outcomes)
    met = [sum(v <= 1.0 for v in row) for row in rows[STORMS].to_numpy()]
    assert rows.storms_met.tolist() == met  # the committed count agrees with the committed outcomes
    rows["within_1pct"] = [c <= 1.01 * best for c in rows.cvar]
    rows["meets_95pct"] = [m >= 0.95 * len(STORMS) for m in met]
    rows["sims_to_reach"] = _reach_by_loop(read(RISK).frame, rows, grid, outcomes)
    return rows


def _check_table(table, rows, theta):
    approaches = sorted(set(rows.approach))
    assert table.index.tolist() == approaches
    for approach in approaches:
        mine = rows[rows.approach == approach]
        row = table.loc[approach]
        assert row["seeds"] == len(mine)
        assert row["simulations"] == np.median(mine.simulations)
        assert row["cvar_median"] == pytest.approx(np.median(mine.cvar), rel=1e-15)
        assert row["cvar_max"] == max(mine.cvar)
        a, b = _pairs(rows, approach)
        if approach == "risk-bo":
            assert row["risk_bo_lower"] == "" and math.isnan(row["p_vs_risk_bo"])
        else:
            assert row["risk_bo_lower"] == f"{sum(y > x for x, y in zip(a, b))}/{len(a)}"
            tied = all(x == y for x, y in zip(a, b))
            assert row["p_vs_risk_bo"] == pytest.approx(math.nan if tied else wilcoxon(a, b).pvalue, nan_ok=True)
        if theta:
            assert row["storms_met_median"] == np.median(mine.storms_met)
            reached = sorted(v for v in mine.sims_to_reach if not math.isnan(v))  # inf (never) sorts last
            if not reached:  # mlhgp-bo: no run
                assert math.isnan(row["sims_to_reach_median"])
            else:
                k = len(reached) // 2
                middle = reached[k] if len(reached) % 2 else (reached[k - 1] + reached[k]) / 2
                assert row["sims_to_reach_median"] == middle
            assert row["within_1pct_and_meets_95pct"] == sum(w and m for w, m in zip(mine.within_1pct,
                                                                                     mine.meets_95pct))


def test_risk_table_theta_rows_are_the_approaches_medians_maxima_and_pairs():
    """Theta's table, row by row, against the medians, maxima and counts of each approach's rows."""
    rows = _theta_rows()
    table = risk.risk_table(rows, theta=True)
    assert table.columns.tolist() == ["seeds", "simulations", "cvar_median", "cvar_max", "storms_met_median",
                                      "sims_to_reach_median", "within_1pct_and_meets_95pct", "risk_bo_lower",
                                      "p_vs_risk_bo"]
    _check_table(table, rows, theta=True)


def test_risk_table_gamma_has_no_theta_columns():
    """Gamma's objective has no mark of 1: no storms met, no sims_to_reach, the rest as for theta."""
    rows = _truth("uncertain-gamma")
    table = risk.risk_table(rows, theta=False)
    assert table.columns.tolist() == ["seeds", "simulations", "cvar_median", "cvar_max", "risk_bo_lower",
                                      "p_vs_risk_bo"]
    _check_table(table, rows, theta=False)


def _exact_signed_rank_p(a, b):
    """The exact two-sided Wilcoxon signed-rank p of pairs with distinct nonzero differences, by
    enumerating the 2^n sign patterns of the ranks."""
    d = [y - x for x, y in zip(a, b)]
    ranks = {v: k + 1 for k, v in enumerate(sorted(abs(v) for v in d))}
    w = sum(ranks[abs(v)] for v in d if v > 0)
    every = [sum(r for r, s in zip(range(1, len(d) + 1), signs) if s) for signs in itertools.product([0, 1], repeat=len(d))]
    return min(1.0, 2 * min(sum(v <= w for v in every), sum(v >= w for v in every)) / len(every))


def test_risk_table_takes_counts_medians_and_maxima_on_a_hand_made_truth():
    """Uneven simulations and CVaRs (the committed runs of an approach all share their budget): each
    row's median and maximum, and the exact signed-rank p of its pairs with risk-bo."""
    truth = pd.DataFrame({"approach": ["risk-bo"] * 3 + ["other"] * 4, "seed": [0, 1, 2, 0, 1, 2, 3],
                          "simulations": [100, 100, 400, 20, 20, 20, 80], "cvar": [1.0, 2.0, 3.0, 2.0, 5.0, 1.0, 9.0]})
    table = risk.risk_table(truth, theta=False)
    assert table.index.tolist() == ["other", "risk-bo"]
    assert table.loc["risk-bo", ["seeds", "simulations", "cvar_median", "cvar_max"]].tolist() == [3, 100, 2.0, 3.0]
    assert table.loc["other", ["seeds", "simulations", "cvar_median", "cvar_max"]].tolist() == [4, 20, 3.5, 9.0]
    assert table.loc["other", "risk_bo_lower"] == "2/3"  # seed 3: no risk-bo run to pair with
    assert _exact_signed_rank_p([1.0, 2.0, 3.0], [2.0, 5.0, 1.0]) == 0.75  # W+ = 1 + 3 = 4 of 6; P(W+ >= 4) = 3/8
    assert table.loc["other", "p_vs_risk_bo"] == pytest.approx(0.75, rel=1e-12)
    assert table.loc["risk-bo", "risk_bo_lower"] == "" and math.isnan(table.loc["risk-bo", "p_vs_risk_bo"])


def test_risk_figure_draws_the_grids_cvar_and_each_runs_gp_near_it():
    """The first line is the grid's CVaR_0.9 by hand; one line a risk-bo run (the first ``runs`` seeds),
    labelled with its seed and its simulations, over the grid; each GP, fitted on 100 simulations that
    gather near the best opening, puts its minimum within 0.02 of the grid's and within 1% of its value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid, outcomes = risk.read_theta_grid(UQ)
    frame = read(RISK).frame.query("problem == 'uncertain-theta' and approach == 'risk-bo'")
    empirical = np.array([_cvar90(row) for row in outcomes])
    fig = risk.risk_figure(frame, grid, outcomes, runs=2)
    try:
        (ax,) = fig.axes
        assert ax.get_yscale() == "log"
        first, *runs = ax.get_lines()
        assert len(runs) == 2
        assert np.array_equal(first.get_xdata(), grid)
        assert np.allclose(first.get_ydata(), empirical, rtol=1e-14, atol=0)
        best = int(np.argmin(empirical))
        for seed, line in zip([0, 1], runs):
            n = int((frame.seed == seed).sum())
            assert n == 100 and line.get_label() == f"predicted by risk-bo-{seed}'s GP ({n} simulations)"
            assert np.array_equal(line.get_xdata(), grid)
            predicted = np.asarray(line.get_ydata())
            assert np.isfinite(predicted).all() and (predicted > 0).all()
            assert abs(grid[int(np.argmin(predicted))] - grid[best]) <= 0.02 + 1e-12
            assert abs(predicted[best] / empirical[best] - 1) < 0.01
    finally:
        plt.close(fig)
