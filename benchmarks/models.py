"""How long do the surrogates take to fit?

    python benchmarks/models.py [--repeats 5]

Times ``HomoscedasticGP(...).fit()`` and ``MostLikelyHeteroscedasticGP(...).fit()`` side by
side on the synthetic heteroscedastic data of ``tests/models`` (noise std 0.02 + x_1^2 in
1-D; 0.02 + 0.5 x_1^2 + 0.3 x_2 in d = 11) at n = 200, d = 1 and at n = 30, d = 11 (a BO
run's data on epsilon). After one untimed warm-up fit, prints the median and the fastest of
``--repeats`` fits, the MLH-GP passes of Algorithm 2, and the ratio MLH-GP / GP of the
medians. The target is 3 s per MLH-GP fit on a 2-core machine.
"""

import argparse
import math
import statistics
import time

import torch
from machine import header  # benchmarks/ is on sys.path when run as a script

from stormbo.models import HomoscedasticGP, MostLikelyHeteroscedasticGP

CASES = [(200, 1), (30, 11)]


def data(n, d, seed=0):
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(n, d, dtype=torch.double, generator=g)
    if d == 1:
        f, sd = torch.sin(2 * math.pi * X), 0.02 + X**2
    else:
        f = torch.sin(2 * math.pi * X[:, :1]) + torch.cos(3 * X[:, 1:2]) + X[:, 2:3] ** 2
        sd = 0.02 + 0.5 * X[:, :1] ** 2 + 0.3 * X[:, 1:2]
    return X, f + sd * torch.randn(n, 1, dtype=torch.double, generator=g)


def timed(cls, X, Y, repeats):
    cls(X, Y).fit()  # warm-up: lazy initializations of torch/gpytorch
    seconds, model = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        model = cls(X, Y).fit()
        seconds.append(time.perf_counter() - start)
    return seconds, model


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1,
                        help="torch threads of the fits (default 1: a process per core; the models leave it to the caller)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, fits on {torch.get_num_threads()} thread(s)")
    header = (f"{'n':>4} {'d':>3} | {'GP median':>9} {'min':>6} | {'MLH-GP median':>13} "
              f"{'min':>6} {'passes':>6} | {'ratio':>5}")
    print(header)
    print("-" * len(header))
    for n, d in CASES:
        X, Y = data(n, d)
        gp_s, _ = timed(HomoscedasticGP, X, Y, args.repeats)
        mlh_s, mlh = timed(MostLikelyHeteroscedasticGP, X, Y, args.repeats)
        gp_med, mlh_med = statistics.median(gp_s), statistics.median(mlh_s)
        print(f"{n:>4} {d:>3} | {gp_med:>8.3f}s {min(gp_s):>5.3f}s | {mlh_med:>12.3f}s "
              f"{min(mlh_s):>5.3f}s {mlh.n_iterations_:>6} | {mlh_med / gp_med:>5.1f}")


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
