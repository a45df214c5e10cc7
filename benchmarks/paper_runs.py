"""The paper's own BO runs, as its code committed them: the best value of each GPyOpt run.

    git clone https://github.com/kLabUM/BaeOpt /tmp/baeopt
    python benchmarks/paper_runs.py /tmp/baeopt > results/paper/committed_runs.csv

The paper's code (kLabUM/BaeOpt, GPyOpt's GP and EI) committed one GPyOpt report per run
under ``scenarios/Generalizability/{epsilon,gamma4}/*/SEED_ITERS_*_report.txt``: its number
of samples (5 initial Sobol-free random points plus ``ITERS`` acquisitions) and its
"Value at minimum", the best simulated performance. gamma4 is our ``gamma`` (the four
basins' objective, facts.md), epsilon is pystorms' epsilon. One CSV row per report:
``scenario, folder, seed, samples, best, commit``. ``benchmarks/results.py`` sets them
beside the paper's Table 1 and our runs (30 samples: the table's budget).
"""

import re
import subprocess
import sys
from pathlib import Path

import pandas as pd

SCENARIOS = {"epsilon": "epsilon", "gamma4": "gamma"}  # the repository's folder -> our scenario


def report(path: Path) -> dict:
    """The samples and the best value of one GPyOpt report file."""
    text = path.read_text()
    samples = re.search(r"(\d+) samples collected", text)
    best = re.search(r"Value at minimum:\s+(\S+)", text)
    if not samples or not best:
        raise ValueError(f"{path}: not a finished GPyOpt report (no samples collected / value at minimum)")
    return {"samples": int(samples.group(1)), "best": float(best.group(1))}


def main() -> None:
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    repo = Path(sys.argv[1])
    commit = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True,
                            check=True).stdout.strip()
    rows = []
    for folder, scenario in SCENARIOS.items():
        for path in sorted((repo / "scenarios" / "Generalizability" / folder).rglob("*_report.txt")):
            seed = int(path.name.split("_")[0])
            rows.append({"scenario": scenario, "folder": str(path.parent.relative_to(repo)), "seed": seed,
                         **report(path), "commit": commit})
    pd.DataFrame(rows).to_csv(sys.stdout, index=False)


if __name__ == "__main__":
    main()
