"""BO in batches: the best value so far against rounds and simulations, for each batch size q.

    nice -n 19 python benchmarks/bo_ab.py --variants default,q2,q4,q8 --problems gamma-64 --seeds 1000-1009 \\
        --jobs 1 --out results/batch                                       # the runs (resumable)
    nice -n 19 python benchmarks/bo_ab.py --variants default,q2,q4,q8 --problems epsilon-64 --seeds 1000-1004 \\
        --jobs 1 --out results/batch
    python benchmarks/batch.py [--out results/batch] [--figure docs/img/batch.png]

A round is one batch simulated together: the initial Sobol design (its ``n_init`` decisions),
then ``q`` acquired decisions a round (fewer in the last if the budget says so). From the runs
of ``OUT``'s table (``bo_ab.py``'s variants ``default`` = q 1, ``q2``, ``q4``, ``q8``; seeds
from 1000 on, which no A/B uses), writes ``OUT/summary.csv``: one row per problem, q and number
of rounds so far (problem, q, rounds, simulations, runs, median, mean, std of the best so far
over the runs), prints the rounds each q needs to reach q = 1's median best after 30
simulations, and draws the median best so far against rounds, a panel per problem.
"""

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from stormbo.experiments.store import read, rows

ROOT = Path(__file__).resolve().parents[1]
Q = {"default": 1, "q2": 2, "q4": 4, "q8": 8}


def rounds_of(n: int, n_init: int, q: int) -> np.ndarray:
    """The round (1-based) of each of ``n`` evaluations: the design first, then ``q`` a round."""
    i = np.arange(n)
    return np.where(i < n_init, 1, 2 + (i - n_init) // q)


def summary(out: Path) -> pd.DataFrame:
    """The table of ``OUT/summary.csv`` from the runs of ``out``'s table."""
    experiment = read(out)
    records = []
    for record in experiment.runs:
        key, run = record["key"], record.get("run") or {}
        q = Q.get(key.get("variant"))
        if q is None or record.get("result") is None:  # another variant, or a run under way
            continue
        y = rows(experiment, key)["y"].to_numpy(dtype=np.float64)
        best = np.minimum.accumulate(y)
        r = rounds_of(len(y), int(run.get("n_init", 5)), q)
        for k in range(1, int(r[-1]) + 1):
            last = np.nonzero(r == k)[0][-1]
            records.append({"problem": key["problem"], "q": q, "rounds": k, "simulations": int(last + 1),
                            "seed": key["seed"], "best": best[last]})
    runs = pd.DataFrame(records)
    if runs.empty:
        return pd.DataFrame(columns=["problem", "q", "rounds", "simulations", "runs", "median", "mean", "std"])
    grouped = runs.groupby(["problem", "q", "rounds"])
    table = grouped.agg(simulations=("simulations", "max"), runs=("seed", "nunique"), median=("best", "median"),
                        mean=("best", "mean"), std=("best", "std")).reset_index()
    return table.sort_values(["problem", "q", "rounds"]).reset_index(drop=True)


def rounds_to_match(table: pd.DataFrame, problem: str, simulations: int = 30) -> dict[int, int | None]:
    """For each q, the first round whose median best is at or below q = 1's after ``simulations``."""
    one = table[(table["problem"] == problem) & (table["q"] == 1) & (table["simulations"] >= simulations)]
    if one.empty:
        return {}
    target = float(one.iloc[0]["median"])
    out = {}
    for q, rows_q in table[table["problem"] == problem].groupby("q"):
        reached = rows_q[rows_q["median"] <= target]
        out[int(q)] = int(reached.iloc[0]["rounds"]) if len(reached) else None
    return out


def figure(table: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    problems = sorted(table["problem"].unique())
    fig, axes = plt.subplots(1, len(problems), figsize=(5 * len(problems), 3.6), squeeze=False)
    for ax, problem in zip(axes[0], problems):
        for q, rows_q in table[table["problem"] == problem].groupby("q"):
            ax.plot(rows_q["rounds"], rows_q["median"], marker="o", ms=3, label=f"q = {q}")
        ax.set(title=f"{problem}: median best so far", xlabel="rounds (batches simulated together)",
               ylabel="best so far", yscale="log")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "results" / "batch"))
    parser.add_argument("--figure", default=str(ROOT / "docs" / "img" / "batch.png"))
    args = parser.parse_args()
    out = Path(args.out)
    table = summary(out)
    table.to_csv(out / "summary.csv", index=False)
    for problem in sorted(table["problem"].unique()):
        print(f"{problem}: rounds to reach q = 1's median best after 30 simulations: {rounds_to_match(table, problem)}")
    if not table.empty:
        figure(table, Path(args.figure))
    print(f"wrote {out / 'summary.csv'} ({len(table)} rows)" + (f" and {args.figure}" if not table.empty else ""))


if __name__ == "__main__":
    main()
