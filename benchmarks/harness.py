"""Speed-up of the comparison harness with 2 Dask workers over 1, side by side.

    python benchmarks/harness.py [--seeds 4] [--budget 30]

Runs the same small gamma comparison (ga and random, ``--seeds`` seeds each) on an embedded
cluster of 1 worker and of 2 workers, fresh output directories, and prints both wall times,
their ratio and whether the two tables are identical (they must be: same seeds).
"""

import argparse
import tempfile

from machine import header  # benchmarks/ is on sys.path when run as a script

from stormbo.experiments import compare


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--budget", type=int, default=30)
    args = parser.parse_args()
    walls, frames = {}, {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as out:
            evaluations, _ = compare("gamma", ["ga", "random"], args.seeds, args.budget, workers=workers, out=out)
        walls[workers] = evaluations.attrs["wall_seconds"]
        frames[workers] = evaluations.drop(columns="seconds")
    same = frames[1].equals(frames[2])
    print(f"gamma, ga + random, {args.seeds} seeds x {args.budget} simulations: "
          f"1 worker {walls[1]:.1f} s, 2 workers {walls[2]:.1f} s -> {walls[1] / walls[2]:.2f}x; identical: {same}")


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
