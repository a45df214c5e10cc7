"""The cost of holding a decision against SWMM's own switching: settings re-applied every step.

    nice -n 19 python benchmarks/reapply.py [--repeats 2]

``SWMMEnv`` sets the held settings again before every routing step when SWMM would switch a
link itself (beta's pump P0 has start-up/shut-off depths; ``overridden="hold"`` for a
``[CONTROLS]`` rule). This times one run of the same decision both ways, side by side,
alternating, the faster of ``--repeats`` kept, in CPU seconds of this process (SWMM runs in
it, THREADS 1; steadier than wall time on a shared machine): beta (3 settings) and
gamma (11: 4 controlled, 7 fixed open). The values differ on beta (that is the point) and are
identical on gamma (nothing switches there). Prints a markdown table.
"""

import argparse
import dataclasses
import os
import time

import numpy as np
from machine import header  # benchmarks/ is on sys.path when run as a script
from swmm.toolkit import solver

from stormbo.engine.run import run
from stormbo.scenarios import Beta, Gamma


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; SWMM {solver.swmm_get_version()}\n")
    print("| scenario | settings | steps | set once | re-applied every step | re-applied / once | same value |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for make in (Gamma, Beta):
        env = make(max_workers=0)
        task = env._task(rng.random(env.dim))
        tasks = {False: dataclasses.replace(task, reapply=False), True: dataclasses.replace(task, reapply=True)}
        seconds, results = {False: [], True: []}, {}
        for k in range(args.repeats):
            for reapply in ((False, True) if k % 2 == 0 else (True, False)):
                t0 = time.process_time()
                results[reapply] = run(tasks[reapply])
                seconds[reapply].append(time.process_time() - t0)
        once, every = min(seconds[False]), min(seconds[True])
        print(f"| {env.name} | {len(task.settings)} | {results[True].steps} | {once:.2f} s | {every:.2f} s "
              f"| {every / once:.3f}x | {results[False].value == results[True].value} |", flush=True)


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
