"""Tune the real-coded GA for a 30-evaluation budget, honestly: on standard test functions,
not on the scenarios it is later compared on.

    python benchmarks/ga_tuning.py [--seeds 20] [--budget 30]

Grid over population size, SBX and polynomial-mutation indices and tournament size; each
configuration runs every seed on Rosenbrock, Ackley, Levy and Styblinski-Tang in d = 4 and
d = 11 (the dimensions of gamma and epsilon), scaled to [0, 1]^d. Score: the mean over the
8 problems of the configuration's rank by median best value (lower is better). Prints the
table, best first; ``PRESETS["real"]`` in ``stormbo/optim/ga.py`` holds the winner.
"""

import argparse
import itertools

import numpy as np
import torch
from machine import header  # benchmarks/ is on sys.path when run as a script

from stormbo.optim import GeneticAlgorithm


def _scaled(f, low, high, d):
    def objective(X):
        return f(low + (high - low) * X).unsqueeze(-1)

    objective.bounds = torch.stack([torch.zeros(d), torch.ones(d)]).double()
    return objective


def rosenbrock(z):
    return (100 * (z[:, 1:] - z[:, :-1] ** 2) ** 2 + (1 - z[:, :-1]) ** 2).sum(-1)


def ackley(z):
    d = z.shape[-1]
    return (-20 * torch.exp(-0.2 * torch.sqrt((z**2).sum(-1) / d)) - torch.exp(torch.cos(2 * np.pi * z).sum(-1) / d)
            + 20 + np.e)


def levy(z):
    w = 1 + (z - 1) / 4
    head = torch.sin(np.pi * w[:, 0]) ** 2
    mid = ((w[:, :-1] - 1) ** 2 * (1 + 10 * torch.sin(np.pi * w[:, :-1] + 1) ** 2)).sum(-1)
    tail = (w[:, -1] - 1) ** 2 * (1 + torch.sin(2 * np.pi * w[:, -1]) ** 2)
    return head + mid + tail


def styblinski_tang(z):
    return 0.5 * (z**4 - 16 * z**2 + 5 * z).sum(-1) + 39.166166 * z.shape[-1]


PROBLEMS = {
    "rosenbrock": (rosenbrock, -2.048, 2.048),
    "ackley": (ackley, -32.768, 32.768),
    "levy": (levy, -10.0, 10.0),
    "styblinski-tang": (styblinski_tang, -5.0, 5.0),
}

GRID = {
    "population": [4, 6, 10],
    "eta_crossover": [1.0, 2.0, 10.0],
    "eta_mutation": [1.0, 5.0, 20.0],
    "tournsize": [2, 3],
}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--budget", type=int, default=30)
    args = parser.parse_args()
    configs = [dict(zip(GRID, values)) for values in itertools.product(*GRID.values())]
    problems = [(name, d) for name in PROBLEMS for d in (4, 11)]
    medians = np.zeros((len(configs), len(problems)))
    for j, (name, d) in enumerate(problems):
        f, low, high = PROBLEMS[name]
        objective = _scaled(f, low, high, d)
        for i, config in enumerate(configs):
            best = [GeneticAlgorithm(objective, args.budget, seed, progress=False, **config).run().best_y
                    for seed in range(args.seeds)]
            medians[i, j] = np.median(best)
    ranks = medians.argsort(axis=0).argsort(axis=0) + 1
    score = ranks.mean(axis=1)
    print(f"mean rank over {len(problems)} problems (d = 4 and 11), {args.seeds} seeds, budget {args.budget}")
    print("  ".join(f"{k:>13}" for k in GRID) + f"  {'mean rank':>9}")
    for i in np.argsort(score)[:10]:
        print("  ".join(f"{configs[i][k]:>13}" for k in GRID) + f"  {score[i]:>9.2f}")


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
