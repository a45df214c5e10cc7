"""Speed of one evaluation: stormbo vs pystorms' step loop vs the SWMM engine alone.

    nice -n 19 python benchmarks/envs.py [--repeats 3] [--scenarios gamma epsilon beta zeta]

Everything is measured side by side in one run, interleaved, on the same decisions, and
printed as ratios (the machine is noisy: compare the ratios, not the seconds):

- engine alone: ``swmm.toolkit.solver`` with the settings applied once and the run
  advanced by one ``swmm_stride`` call: no Python per step, no objective;
- stormbo: ``stormbo.engine.run.run`` (settings held, re-applied every step where the
  env does so, as beta's pump; objective read every step), in this process, and ``env(x)``
  through the env's worker pool (what users call);
- pystorms: its own scenario step loop (``env.step(actions)`` until done, logging on, as
  pystorms is used), timed inside a subprocess (pystorms runs one scenario per process), on
  the file the env runs (``env.run_inp``: beta's with ``THREADS 1``, as all three columns).

``--policy-only``: a closed-loop evaluation (``stormbo.control.DepthRule``, every 5 min)
against a static one of the same scenario, per routing step (``policy_overhead``).

Then eight gamma evaluations on a pool of 1 worker and of 2 workers (warm pools), with
their results compared bit for bit. Ends with the markdown rows of the README's table.
"""

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from machine import header  # benchmarks/ is on sys.path when run as a script
from swmm.toolkit import shared_enum, solver

from stormbo.engine.inp import resolve_inp
from stormbo.engine.run import run
from stormbo.scenarios import Beta, Epsilon, Gamma, Zeta

ORACLE = Path(__file__).resolve().parents[1] / "tests" / "oracles" / "pystorms_oracle.py"
SCENARIOS = {"gamma": Gamma, "epsilon": Epsilon, "beta": Beta, "zeta": Zeta}


def engine_alone(env, x):
    """Seconds of one run with the settings applied once and no Python per step."""
    settings = env._task(np.asarray(x, dtype=float)).settings
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        solver.swmm_open(resolve_inp(env.run_inp), os.path.join(tmp, "a.rpt"), os.path.join(tmp, "a.out"))
        solver.swmm_start(0)
        for link, s in settings.items():
            solver.link_set_target_setting(solver.project_get_index(shared_enum.ObjectType.LINK, link), s)
        while solver.swmm_stride(10**9) > 0:
            pass
        solver.swmm_end()
        solver.swmm_close()
        return time.perf_counter() - t0


def stormbo_run(env, x):
    task = dataclasses.replace(env._task(np.asarray(x, dtype=float)), reapply=env.reapply)
    t0 = time.perf_counter()
    run(task)
    return time.perf_counter() - t0


def stormbo_env(env, x):
    t0 = time.perf_counter()
    env.values(x)
    return time.perf_counter() - t0


def pystorms_loop(name, x, inp):
    actions = list(x) + [1.0] * (11 - len(x)) if name == "gamma" else list(x)
    out = subprocess.run(
        [sys.executable, str(ORACLE), name, ",".join(map(repr, actions)), resolve_inp(inp)],
        capture_output=True, text=True, check=True,
    )
    return json.loads(out.stdout)["seconds"]


def per_evaluation(env, name, repeats, rng):
    times = {"engine alone": [], "stormbo run": [], "stormbo env(x)": [], "pystorms loop": []}
    env.values(rng.random(env.dim))  # warm the pool
    for _ in range(repeats):
        x = rng.random(env.dim).tolist()
        times["engine alone"].append(engine_alone(env, x))
        times["stormbo run"].append(stormbo_run(env, x))
        times["stormbo env(x)"].append(stormbo_env(env, x))
        times["pystorms loop"].append(pystorms_loop(name, x, env.run_inp))
    med = {k: float(np.median(v)) for k, v in times.items()}
    print(f"\n{name}: median seconds per evaluation over {repeats} decisions")
    for k, v in med.items():
        print(f"  {k:<16} {v:7.3f} s")
    print(f"  pystorms loop / stormbo run    = {med['pystorms loop'] / med['stormbo run']:.2f}x faster")
    print(f"  pystorms loop / stormbo env(x) = {med['pystorms loop'] / med['stormbo env(x)']:.2f}x faster")
    print(f"  stormbo run / engine alone     = {med['stormbo run'] / med['engine alone']:.2f}x")
    print(f"  stormbo env(x) / engine alone  = {med['stormbo env(x)'] / med['engine alone']:.2f}x")
    return med


def parallel(repeats):
    X = np.random.default_rng(7).random((8, 4))
    out = {}
    for workers in (1, 2):
        with Gamma(max_workers=workers) as env:
            env.values(np.full((workers, 4), 0.5))  # start and warm every worker
            best, values = np.inf, None
            for _ in range(repeats):
                t0 = time.perf_counter()
                values = env.values(X)
                best = min(best, time.perf_counter() - t0)
            out[workers] = (best, values)
    same = np.array_equal(out[1][1], out[2][1])
    print(f"\ngamma, 8 evaluations: 1 worker {out[1][0]:.2f} s, 2 workers {out[2][0]:.2f} s "
          f"-> {out[1][0] / out[2][0]:.2f}x speed-up; identical results: {same}")
    return out[1][0] / out[2][0], same


def policy_overhead(names, repeats, control_step=300.0):
    """One closed-loop evaluation against a static one of the same scenario, interleaved, in
    this process (``run``): a ``DepthRule`` on every controlled link, reading the depth of the
    node upstream of it (gamma 4, epsilon 11 values), acting every ``control_step`` seconds.
    ``a == b`` gives the static run's hydraulics exactly (the same steps, the same value):
    the ratio is the control loop's own cost; a random rule is the case users run (its
    hydraulics differ: times are per routing step). Times are this process's CPU time
    (``time.process_time``: SWMM runs in it), steadier than wall time on a loaded machine."""
    from stormbo.control import DepthRule
    from stormbo.envs import SWMMEnv

    rng = np.random.default_rng(3)
    ratios = {}
    for name in names:
        static = SCENARIOS[name](max_workers=0)
        sensors = [static.network.link_nodes[c][0] for c in static.controls]
        env = SWMMEnv(static.inp, static.objective, policy=DepthRule(static.controls, sensors), fixed=static.fixed,
                      control_step=control_step, max_workers=0)
        times = {"static": [], "rule a == b": [], "random rule": []}
        run(static._task(np.ones(static.dim)))  # warm the files and the caches
        for _ in range(repeats):
            x = rng.random(static.dim)
            same = np.column_stack([x, x, rng.random(static.dim)]).ravel()
            for key, task in (("static", static._task(x)), ("rule a == b", env._task(same)),
                              ("random rule", env._task(rng.random(env.dim)))):
                t0 = time.process_time()
                result = run(task)
                times[key].append((time.process_time() - t0) / result.steps)
        med = {k: float(np.median(v)) for k, v in times.items()}
        ratios[name] = (med["rule a == b"] / med["static"], med["random rule"] / med["static"])
        print(f"\n{name}: DepthRule on {len(sensors)} links, {len(sensors)} depths observed, control every "
              f"{control_step:g} s; median CPU microseconds per routing step over {repeats} decisions")
        for k, v in med.items():
            print(f"  {k:<12} {v * 1e6:7.2f} us/step  ({v / med['static']:.3f}x static)")
    return ratios


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    parser.add_argument("--skip-parallel", action="store_true")
    parser.add_argument("--policy-only", action="store_true", help="only the closed-loop vs static ratio")
    args = parser.parse_args()
    if args.policy_only:
        print(f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")
        policy_overhead([n for n in args.scenarios if n in ("gamma", "epsilon")], args.repeats)
        return
    rng = np.random.default_rng(0)
    print(f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; SWMM {solver.swmm_get_version()}")
    rows = {}
    for name in args.scenarios:
        with SCENARIOS[name](max_workers=1) as env:
            rows[name] = per_evaluation(env, name, args.repeats, rng)
    if not args.skip_parallel:
        parallel(max(args.repeats, 2))
    print("\n| | engine alone (no Python per step) | stormbo `run` | stormbo `env(x)` | pystorms' step loop "
          "| pystorms / stormbo `env(x)` | stormbo `env(x)` / engine |\n|---|---:|---:|---:|---:|---:|---:|")
    for name, m in rows.items():
        print(f"| {name} | {m['engine alone']:.2f} s | {m['stormbo run']:.2f} s | {m['stormbo env(x)']:.2f} s "
              f"| {m['pystorms loop']:.2f} s | **{m['pystorms loop'] / m['stormbo env(x)']:.1f}x** "
              f"| **{m['stormbo env(x)'] / m['engine alone']:.2f}x** |")


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
