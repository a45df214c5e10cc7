"""Where BO's next decision lies, re-proposed on a committed run's evaluations under variants of BO.

    python benchmarks/proposals.py [--experiment results/control] [--problem epsilon] [--policy constant-flow]
                                   [--seed 0] [--n 20,41,60,80] [--variants no-tr,mc256,mc512,tr]

No simulation: at each ``n``, each variant of ``bo_ab.py`` proposes from the run's first
``n`` evaluations (with their terms, on one torch thread). Printed per variant and ``n``: the
share of the candidate's coordinates on a bound of the box and its largest distance (in
the unit box) to the best of those evaluations. The question it answers: which option
changes what BO proposes where a run stalls (a candidate on the faces of the box, far
from the best, is exploration of the corners).
"""

import argparse
import warnings

import numpy as np
from bo_ab import VARIANTS, options  # benchmarks/ is on sys.path when run as a script
from machine import header

from stormbo.experiments.control import PolicyProblem
from stormbo.experiments.store import find, read, rows
from stormbo.optim.bo import BayesianOptimization


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The options that name a committed BO run: its experiment, problem, policy and seed."""
    parser.add_argument("--experiment", default="results/control")
    parser.add_argument("--problem", default="epsilon")
    parser.add_argument("--policy", default="constant-flow", help="'' for a comparison's static run")
    parser.add_argument("--seed", type=int, default=0)


def committed_run(args: argparse.Namespace):
    """The run named by :func:`add_run_arguments`: its record, ``X`` (``n x d``), ``y`` (``n``),
    its terms (``n x n_terms``) and the problem's env (simulating in this process)."""
    experiment = read(args.experiment)
    key = {"problem": args.problem, "optimizer": "bo", "seed": args.seed}
    if args.policy:
        key["policy"] = args.policy
    record = find(experiment.runs, key)
    frame = rows(experiment, record["key"])
    X = frame[record["decision"]].to_numpy(dtype=np.float64)
    y = frame["y"].to_numpy(dtype=np.float64)
    terms = frame[[f"term {t}" for t in record["terms"]]].to_numpy(dtype=np.float64)
    env = PolicyProblem(args.problem, args.policy or "static")(max_workers=0)
    return record, X, y, terms, env


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_run_arguments(parser)
    parser.add_argument("--n", default="20,41,60,80")
    parser.add_argument("--variants", default="no-tr,mc256,mc512,tr")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    record, X, y, terms, env = committed_run(args)
    lower, upper = np.asarray(env.bounds, dtype=np.float64)
    print(f"{args.experiment}: {record['key']}, d = {X.shape[1]}, {len(y)} evaluations")
    print(f"{'variant':<10}{'n':>5}{'at bounds':>11}{'to best':>9}{'best so far':>13}")
    for v in args.variants.split(","):
        if v not in VARIANTS:
            parser.error(f"unknown variant {v!r}; one of {', '.join(VARIANTS)}")
        bo = BayesianOptimization(env, budget=len(y) + 1, seed=args.seed, **options(v, env))
        for n in (int(k) for k in args.n.split(",")):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # BoTorch's optimization warnings, counted by the share below
                x = bo.propose(X[:n], y[:n], q=1, iteration=n, **({"terms": terms[:n]} if bo.composite else {}))[0]
            unit, best = (x - lower) / (upper - lower), (X[np.argmin(y[:n])] - lower) / (upper - lower)
            on_bound = np.mean((unit < 1e-6) | (unit > 1 - 1e-6))
            print(f"{v:<10}{n:>5}{on_bound:>11.2f}{np.abs(unit - best).max():>9.2f}{y[:n].min():>13.1f}", flush=True)


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
