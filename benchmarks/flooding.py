"""Flooding terms: read per step in the one run, or re-run the simulation when a node flooded?

    nice -n 19 python benchmarks/flooding.py [--repeats 3]

Two ways to evaluate an objective with flooding terms, side by side, interleaved, on the same
random decisions (one process, one simulation at a time):

- per step: the flooding rate of every node the objective names is read in the one run (what
  ``stormbo.engine.run.run`` does: after every routing step in which SWMM's flooded volume grew);
- re-run: the run reads no flooding; a node that flooded anyway (SWMM's node statistics
  tell) makes the deterministic run be repeated with its flooding read every step. Its time
  is measured as a run of the objective without its flooding terms plus, when a node flooded,
  a run reading it per step (the two runs the strategy makes).

Random decisions (``--repeats`` for gamma and theta, and the all-closed decision, which floods
them as many of an optimizer's early decisions do; one for epsilon and beta: they are slow,
and every beta decision floods). Each decision is timed both ways twice (per step, re-run, re-run, per step);
the faster of the two is kept. Times are CPU seconds of this process (the machine is shared).
Prints a markdown table of median seconds and the ratio re-run / per step (> 1: per step wins).
"""

import argparse
import os
import time

import numpy as np
from machine import header  # benchmarks/ is on sys.path when run as a script
from swmm.toolkit import solver

from stormbo.engine.run import Task, run
from stormbo.objectives import Objective
from stormbo.scenarios import Beta, Epsilon, Gamma, Theta


def timed(task: Task) -> tuple[float, object]:
    """CPU seconds of one run in this process (the engine runs on this thread, THREADS 1),
    steadier than wall time on a shared machine."""
    t0 = time.process_time()
    result = run(task)
    return time.process_time() - t0, result


def measure(env, x):
    """Seconds of the two strategies for decision ``x``, and whether a node flooded."""
    task = env._task(np.asarray(x, dtype=float))
    if env.reapply:
        task = Task(task.inp, task.settings, task.objective, reapply=True)
    flooding = tuple(r for r in task.objective.readings if r.quantity == "flooding")
    dry = Objective([t for t in task.objective.terms if not any(r.quantity == "flooding" for r in t.readings)])
    eager = Task(task.inp, task.settings, task.objective, record=flooding, reapply=task.reapply)
    seconds, result = timed(eager)
    per_step, rerun = [seconds], []
    flooded = any(result.series[r].max() > 0.0 for r in flooding)
    for _ in range(2):  # per step, re-run, re-run, per step
        seconds = timed(Task(task.inp, task.settings, dry, reapply=task.reapply))[0]
        rerun.append(seconds + (timed(eager)[0] if flooded else 0.0))
    per_step.append(timed(eager)[0])
    return min(per_step), min(rerun), flooded


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; SWMM {solver.swmm_get_version()}\n")
    print("| scenario | decisions | flooded | per step | re-run | re-run / per step |")
    print("|---|---|---:|---:|---:|---:|")
    for make, slow in ((Gamma, False), (Epsilon, True), (Theta, False), (Beta, True)):
        env = make(max_workers=0)
        n = 1 if slow else args.repeats
        cases = [(f"random ({n})", rng.random((n, env.dim)))]
        if not slow:
            cases.append(("all closed", np.zeros((1, env.dim))))
        for label, X in cases:
            rows = [measure(env, x) for x in X]
            per_step, rerun = (float(np.median([r[k] for r in rows])) for k in (0, 1))
            print(f"| {env.name} | {label} | {sum(r[2] for r in rows)} | {per_step:.2f} s | {rerun:.2f} s "
                  f"| {rerun / per_step:.2f}x |", flush=True)


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
