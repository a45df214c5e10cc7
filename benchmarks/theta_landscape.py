"""theta's static landscape near its optimum: a grid of both valves' settings.

    python benchmarks/theta_landscape.py [--step 0.002]

pystorms' theta scores ``10 * max(flow in link 8 - 0.5, 0)`` per routing step plus 1e6 per
flooding pond. Both valves nearly closed keep the outflow under 0.5 m3/s; a little more
closed and a pond floods. The grid (``--step 0.001``) shows that cliff: the score is 0.0 on a
patch of 11 cells of 0.001 (valve 1 at 0.039 - 0.042, valve 2 at 0.043 - 0.047: about 1e-5 of
the unit square), right beside settings that flood (valve 1 under 0.039, or valve 2 under
0.043), and rises linearly away from it (about 3 per 0.001). No run of 30 simulations has
found the patch: the best static value of any is 50.4 (the A/B run of ``results/ab/summary.csv``
of suite ``theta-closed-loop``, variant ``static-composite``, seed 1: 0.0409, 0.0503); ``stormbo optimize theta --optimizer cmaes
--budget 300 --seed 0`` ends at 259.6, ``--optimizer random --budget 1000`` at 401.8.
"""

import argparse

import numpy as np
from machine import header  # benchmarks/ is on sys.path when run as a script

from stormbo.scenarios import Theta


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--step", type=float, default=0.002)
    args = parser.parse_args()
    first = np.round(np.arange(0.030, 0.0521, args.step), 4)
    second = np.round(np.arange(0.034, 0.0601, args.step), 4)
    X = np.array([[a, b] for a in first for b in second])
    with Theta() as env:
        y = env.values(X).reshape(len(first), len(second))
    print("valve 1 \\ valve 2 " + " ".join(f"{b:>7.3f}" for b in second))
    for a, row in zip(first, y):
        print(f"{a:>17.3f} " + " ".join(f"{v:>7.1f}" if v < 1e6 else "  flood" for v in row))
    i, j = np.unravel_index(np.argmin(y), y.shape)
    print(f"lowest: {y[i, j]:.4g} at ({first[i]:.3f}, {second[j]:.3f}); {np.sum(y == 0)} of {y.size} cells at 0, "
          f"{np.sum(y >= 1e6)} flood")


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
