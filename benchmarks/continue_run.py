"""Continue a committed BO run from its first N evaluations under a variant of BO, simulating.

    nice -n 19 python benchmarks/continue_run.py --from 41 --to 66 --variant tr \\
        [--experiment results/control] [--problem epsilon] [--policy constant-flow] [--seed 0]

The question it answers: where a run stalled (epsilon's constant-flow seed 0 of
``results/control`` found its best at evaluation 41 and nothing better in the 59 after it),
does a variant of BO get out from the same evaluations? The first N evaluations (decisions,
terms, values) are the run's; from there BO's ``propose`` (``q = 1``, iteration ``k - n_init``
as in BO's loop) and the problem's simulations continue to ``--to`` evaluations. Printed:
each new evaluation, its value and the best so far, BO's and the simulation's seconds.
"""

import argparse
import time
import warnings

import numpy as np
from bo_ab import VARIANTS, options  # benchmarks/ is on sys.path when run as a script
from machine import header
from proposals import add_run_arguments, committed_run

from stormbo.optim.bo import BayesianOptimization


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_run_arguments(parser)
    parser.add_argument("--from", dest="start", type=int, required=True)
    parser.add_argument("--to", type=int, required=True)
    parser.add_argument("--variant", default="tr", choices=list(VARIANTS))
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    record, X, y, T, env = committed_run(args)
    total = len(y)
    X, y, T = X[:args.start], y[:args.start], T[:args.start]
    if list(env.term_names) != record["terms"] or not np.allclose(T.sum(1), y, rtol=1e-9):
        raise SystemExit("the run's terms are not the problem's, or do not sum to its values")
    bo = BayesianOptimization(env, budget=args.to, seed=args.seed, **options(args.variant, env))
    print(f"{record['key']}: best of the first {args.start}: {y.min():.1f}; the run's best of "
          f"{total}: {record['result']['best_y']:.1f}")
    for k in range(args.start, args.to):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # BoTorch's optimization warnings
            x = bo.propose(X, y, 1, k - bo.n_init, terms=T)
        t1 = time.perf_counter()
        t = env.terms(x)
        X, T, y = np.vstack([X, x]), np.vstack([T, t]), np.append(y, t.sum())
        print(f"{k + 1}: y {y[-1]:.1f} best {y.min():.1f} (BO {t1 - t0:.1f} s, simulation {time.perf_counter() - t1:.1f} s)",
              flush=True)
    print(f"{args.variant} from {args.start} to {args.to}: best {y.min():.2f}")


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
