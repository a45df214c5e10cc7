"""Which outcome transform makes the GP usable on penalized stormwater objectives?

    python benchmarks/outcome_transform.py [--n 80] [--n-epsilon 60] [--splits 20]

Draws uniform random decisions on gamma and epsilon (seeded; simulations cached in
``benchmarks/cache/``), then over random splits fits ``HomoscedasticGP`` to 25 of them, the
size of a BO run's data, under each transform and scores the held-out rest:

- Spearman: rank correlation of the predicted mean with the true performance (what the
  acquisition needs is the order of decisions);
- pick ratio: true performance of the held-out decision the model ranks best, over the
  best held-out performance (1 is perfect);
- fit failures.

Printed side by side; the README quotes the table.
"""

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from machine import header  # benchmarks/ is on sys.path when run as a script
from scipy.stats import spearmanr

from stormbo.models import HomoscedasticGP
from stormbo.optim.bo import TRANSFORMS
from stormbo.scenarios import Epsilon, Gamma

CACHE = Path(__file__).with_name("cache")


def samples(env, n, seed=0):
    path = CACHE / f"{env.name}_uniform_{n}_{seed}.csv"
    if path.exists():
        frame = pd.read_csv(path)
        return frame[[f"x_{j}" for j in range(env.dim)]].to_numpy(), frame["y"].to_numpy()
    X = np.random.default_rng(seed).random((n, env.dim))
    y = env.values(X)
    CACHE.mkdir(exist_ok=True)
    frame = pd.DataFrame(X, columns=[f"x_{j}" for j in range(env.dim)])
    frame["y"] = y
    frame.to_csv(path, index=False)
    return X, y


def score(X, y, transform, splits, n_train=25):
    rng = np.random.default_rng(1)
    rhos, picks, failures = [], [], 0
    for _ in range(splits):
        idx = rng.permutation(len(y))
        tr, te = idx[:n_train], idx[n_train:]
        train_Y = torch.tensor(-TRANSFORMS[transform](y[tr])).unsqueeze(-1)
        try:
            model = HomoscedasticGP(torch.tensor(X[tr]), train_Y, bounds=torch.tensor([[0.0] * X.shape[1], [1.0] * X.shape[1]])).fit()
        except Exception:
            failures += 1
            continue
        with torch.no_grad():
            mean = -model.posterior(torch.tensor(X[te])).mean.squeeze(-1).numpy()
        rhos.append(spearmanr(mean, y[te]).statistic)
        picks.append(y[te][np.argmin(mean)] / y[te].min())
    return np.nanmedian(rhos), np.median(picks), failures


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=80)
    parser.add_argument("--n-epsilon", type=int, default=60)
    parser.add_argument("--splits", type=int, default=20)
    args = parser.parse_args()
    print(f"{'scenario':<9}{'transform':<11}{'Spearman':>10}{'pick ratio':>12}{'failures':>10}   (medians over splits)")
    for env, n in ((Gamma(), args.n), (Epsilon(), args.n_epsilon)):
        with env:
            X, y = samples(env, n)
        print(f"{env.name}: y from {y.min():.4g} to {y.max():.4g}, median {np.median(y):.4g}")
        for transform in TRANSFORMS:
            rho, pick, failures = score(X, y, transform, args.splits)
            print(f"{env.name:<9}{transform:<11}{rho:>10.3f}{pick:>12.3g}{failures:>10}")


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
