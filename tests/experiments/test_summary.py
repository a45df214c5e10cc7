import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import wilcoxon

from stormbo.experiments import summarize, summary_markdown


def evaluations(rng, runs):
    """A tidy evaluations frame: ``runs = {optimizer: [(seed, n evaluations), ...]}``, random
    performances, rows shuffled (summarize must not rely on the order)."""
    rows = []
    for optimizer, seeds in runs.items():
        for seed, n in seeds:
            for evaluation, y in enumerate(rng.lognormal(7.0, 0.8, n), start=1):
                rows.append({"optimizer": optimizer, "seed": seed, "evaluation": evaluation, "y": float(y)})
    frame = pd.DataFrame(rows)
    return frame.iloc[rng.permutation(len(frame))].reset_index(drop=True)


def bests(frame):
    """{optimizer: {seed: the lowest y}}, by a plain loop over the rows."""
    out = {}
    for row in frame.itertuples():
        seeds = out.setdefault(row.optimizer, {})
        seeds[row.seed] = min(seeds.get(row.seed, math.inf), row.y)
    return out


@pytest.mark.parametrize("seed", range(5))
def test_statistics_against_numpy_and_scipy(seed):
    rng = np.random.default_rng(seed)
    frame = evaluations(rng, {"bo": [(s, 6) for s in range(10)], "ga": [(s, 6) for s in range(10)],
                              "tpe": [(s, 4) for s in (1, 3, 4, 6, 7, 9)]})  # tpe: 6 of the seeds
    best = bests(frame)
    s = summarize(frame).set_index("optimizer")
    bo = np.array([best["bo"][k] for k in sorted(best["bo"])])
    for name, runs in best.items():
        values = np.array([runs[k] for k in sorted(runs)])
        row = s.loc[name]
        assert row["runs"] == len(values)
        assert row["mean"] == pytest.approx(np.mean(values), rel=1e-12)
        assert row["std"] == pytest.approx(np.std(values, ddof=1), rel=1e-12)
        assert row["median"] == pytest.approx(np.median(values), rel=1e-12)
        q25, q75 = np.quantile(values, [0.25, 0.75])
        assert (row["q25"], row["q75"]) == pytest.approx((q25, q75), rel=1e-12)
        assert row["iqr"] == pytest.approx(q75 - q25, rel=1e-12)
        if name == "bo":
            assert np.isnan(row["wilcoxon_p"]) and np.isnan(row["mean_vs_bo_pct"])
            continue
        assert row["mean_vs_bo_pct"] == pytest.approx(100 * (values.mean() / bo.mean() - 1), rel=1e-9)
        assert row["std_vs_bo_pct"] == pytest.approx(100 * (values.std(ddof=1) / bo.std(ddof=1) - 1), rel=1e-9)
        paired = sorted(runs)  # the seeds both ran
        expected = wilcoxon([runs[k] for k in paired], [best["bo"][k] for k in paired]).pvalue
        assert row["wilcoxon_p"] == pytest.approx(expected, rel=1e-12)


def test_no_reference_and_identical_runs_give_no_test():
    rng = np.random.default_rng(0)
    frame = evaluations(rng, {"ga": [(0, 3), (1, 3)], "random": [(0, 3), (1, 3)]})
    s = summarize(frame)
    assert s[["mean_vs_bo_pct", "std_vs_bo_pct", "wilcoxon_p"]].isna().all().all()  # no bo
    same = pd.concat([frame[frame["optimizer"] == "ga"], frame[frame["optimizer"] == "ga"].assign(optimizer="bo")])
    s = summarize(same).set_index("optimizer")
    assert s.loc["ga", "mean_vs_bo_pct"] == 0.0 and np.isnan(s.loc["ga", "wilcoxon_p"])  # no difference to test


def test_the_papers_percentages_from_its_means_and_stds():
    # Table 1 of the paper, gamma: BO 1875.89 +- 961.12, GA 3070.28 +- 2063.03, printed as
    # "63.67%" (mean) and "114.6%" (std). Two seeds each with exactly that mean and std.
    def two_seeds(mean, std):
        return [mean - std / math.sqrt(2), mean + std / math.sqrt(2)]

    rows = [{"optimizer": o, "seed": k, "evaluation": 1, "y": y}
            for o, (m, sd) in {"bo": (1875.89, 961.12), "ga": (3070.28, 2063.03)}.items()
            for k, y in enumerate(two_seeds(m, sd))]
    ga = summarize(pd.DataFrame(rows)).set_index("optimizer").loc["ga"]
    assert round(ga["mean_vs_bo_pct"], 2) == 63.67
    assert round(ga["std_vs_bo_pct"], 1) == 114.6


def test_markdown_table_rows_are_the_summary():
    rng = np.random.default_rng(3)
    frame = evaluations(rng, {"bo": [(s, 5) for s in range(6)], "ga": [(s, 5) for s in range(6)]})
    best = bests(frame)
    text = summary_markdown(summarize(frame), "my network", 5)
    lines = text.splitlines()
    assert lines[0] == "### my network: best performance after 5 simulations (lower is better)"
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]] for line in lines[4:]}
    assert sorted(rows) == ["bo", "ga"]
    bo, ga = (np.array([best[o][k] for k in sorted(best[o])]) for o in ("bo", "ga"))
    cells = rows["ga"]
    assert cells[:4] == ["6", f"{ga.mean():.6g}", f"{ga.std(ddof=1):.6g}", f"{np.median(ga):.6g}"]
    q25, q75 = np.quantile(ga, [0.25, 0.75])
    assert cells[4] == f"{q25:.6g} - {q75:.6g}"
    assert cells[5] == f"{100 * (ga.mean() / bo.mean() - 1):+.1f}%"
    assert cells[6] == f"{wilcoxon(ga, bo).pvalue:.3g}"
    assert rows["bo"][5:] == ["", ""]
