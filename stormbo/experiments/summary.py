r"""Statistics of a comparison: the best at the budget, per optimizer, against BO."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.stats import wilcoxon


def summarize(evaluations: pd.DataFrame, reference: str = "bo") -> pd.DataFrame:
    r"""One row per optimizer: the best performance at the budget over seeds.

    Columns: ``optimizer``, ``runs``, ``mean``, ``std`` (sample, ddof = 1), ``median``,
    ``q25``, ``q75``, ``iqr``, ``mean_vs_bo_pct`` and ``std_vs_bo_pct`` (the paper's "% better":
    ``100 (mean - mean_BO) / mean_BO``, likewise for the std; positive means worse than
    BO), and ``wilcoxon_p``: the two-sided paired Wilcoxon signed-rank p-value of the
    optimizer's best against BO's over the seeds both ran (NaN for BO itself, or without
    BO).

    Args:
        evaluations: The tidy DataFrame of :func:`stormbo.experiments.compare`.
        reference: The optimizer the others are compared with.
    """
    best = evaluations.groupby(["optimizer", "seed"], sort=False)["y"].min().rename("best").reset_index()
    ref = best[best["optimizer"] == reference].set_index("seed")["best"]
    rows = []
    for optimizer, group in best.groupby("optimizer", sort=False):
        values = group["best"].to_numpy()
        q25, q50, q75 = np.percentile(values, [25, 50, 75])
        row = {"optimizer": optimizer, "runs": len(values), "mean": values.mean(),
               "std": values.std(ddof=1) if len(values) > 1 else np.nan, "median": q50,
               "q25": q25, "q75": q75, "iqr": q75 - q25}
        row["mean_vs_bo_pct"] = row["std_vs_bo_pct"] = row["wilcoxon_p"] = np.nan
        if len(ref) and optimizer != reference:
            row["mean_vs_bo_pct"] = 100 * (row["mean"] - ref.mean()) / ref.mean()
            if len(ref) > 1 and len(values) > 1:
                row["std_vs_bo_pct"] = 100 * (row["std"] - ref.std(ddof=1)) / ref.std(ddof=1)
            paired = group.set_index("seed")["best"].to_frame("other").join(ref.rename("bo"), how="inner")
            diff = paired["other"] - paired["bo"]
            if len(paired) >= 2 and (diff != 0).any():
                row["wilcoxon_p"] = float(wilcoxon(paired["other"], paired["bo"]).pvalue)
        rows.append(row)
    return pd.DataFrame(rows)


def summary_markdown(summary: pd.DataFrame, scenario: str, budget: int) -> str:
    """A table like the paper's Table 1 (Markdown).

    Args:
        summary: :func:`summarize`'s frame (one row per optimizer).
        scenario: Scenario name, for the heading.
        budget: Simulations per run, for the heading.

    Returns:
        The Markdown text: a heading and one table row per optimizer.
    """
    lines = [
        f"### {scenario}: best performance after {budget} simulations (lower is better)",
        "",
        "| optimizer | runs | mean | std | median | IQR | mean vs BO | Wilcoxon p vs BO |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in summary.itertuples():
        vs = "" if np.isnan(r.mean_vs_bo_pct) else f"{r.mean_vs_bo_pct:+.1f}%"
        p = "" if np.isnan(r.wilcoxon_p) else f"{r.wilcoxon_p:.3g}"
        lines.append(f"| {r.optimizer} | {r.runs} | {r.mean:.6g} | {r.std:.6g} | {r.median:.6g} | "
                     f"{r.q25:.6g} - {r.q75:.6g} | {vs} | {p} |")
    return "\n".join(lines) + "\n"
