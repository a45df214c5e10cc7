"""The closed-loop experiment of issue 14 (results/control/): BO tuning policies against
static BO, over seeds and budgets; resumable (repeat the command to continue or extend).

    nice -n 19 python benchmarks/control.py --out results/control [--seeds 10] [--workers 2]
    python benchmarks/control.py --out /tmp/c --seeds 1 --budgets 3 --only theta   # a smoke run
    python benchmarks/control.py --out results/control --only epsilon --seeds 5 \
        --policies equal-filling,constant-flow,static   # one policy's seeds first

Writes ``OUT/summary.csv`` (scenario, policy, optimizer, budget, runs, median, mean, std: the
best of the first ``budget`` simulations over the seeds) and each pair's ``compare`` output in
``OUT/SCENARIO/POLICY/``. Prints the summary and, for epsilon, the pystorms authors' values.
"""

import argparse
import json
from pathlib import Path

import stormbo.control
from stormbo.experiments.control import run_experiment

#: scenario -> (policies, budgets): the issue's experiments.
EXPERIMENTS = {
    "epsilon": (["static", "constant-flow", "equal-filling"], [30, 100]),
    "theta": (["static", "depth-rule"], [30]),
    "gamma": (["static", "schedule", "depth-rule"], [30, 60, 120]),
}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--optimizers", default="bo")
    parser.add_argument("--budgets", default=None, help="comma-separated; default: each scenario's own")
    parser.add_argument("--only", default=None, help="comma-separated scenarios (default: all)")
    parser.add_argument("--policies", default=None,
                        help="comma-separated, run in this order (default: each scenario's own)")
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    only = args.only.split(",") if args.only else list(EXPERIMENTS)
    budgets = {name: [int(b) for b in args.budgets.split(",")] if args.budgets else EXPERIMENTS[name][1]
               for name in only}
    policies = {name: args.policies.split(",") if args.policies else EXPERIMENTS[name][0] for name in only}
    summary = run_experiment(args.out, policies,
                             optimizers=args.optimizers.split(","), seeds=args.seeds, budgets=budgets,
                             workers=args.workers)
    print(summary.to_string(index=False))
    tuned = json.loads((Path(stormbo.control.__file__).parent / "epsilon_tuned.json").read_text())
    if "epsilon" in only:
        print("pystorms authors (epsilon, ~450-570 simulations of tuning): constant-flow "
              f"{tuned['constant-flow']['2025-02-20']['reported']['1.00']:.1f} at their tuned heads, "
              f"{tuned['constant-flow']['2025-01-29']['reported']['0.99']:.1f} at their earlier heads x 0.99; "
              f"equal-filling {tuned['equal-filling']['2025-02-20']['reported']['1.00']:.4g}, "
              f"{tuned['equal-filling']['2025-01-29']['reported']['0.99']:.1f} (see epsilon_tuned.json)")


if __name__ == "__main__":
    main()
