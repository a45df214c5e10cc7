"""BO's own cost per iteration (fit + acquisition) against one simulation.

    python benchmarks/optim.py [--repeats 3]

At n = 30 evaluations, d = 4 (gamma) and d = 11 (epsilon): the seconds of one
``BayesianOptimization.propose`` (model fit, then ``optimize_acqf`` of LogEI with its default
restarts and raw samples), for the homoscedastic GP and the MLH-GP, measured side by side
with one gamma simulation (``stormbo.engine.run.run``, in this process), on one torch
thread by default (as the CLI and the harness's workers fit: ``--threads`` to change it), and grey-box
(``composite=True``: the default with 128 MC samples, its joint fit to convergence, 256 MC
samples) BO against the scalar GP on the evaluations of BO's seed-0 runs in ``results/gamma`` and
``results/epsilon``, and the default's mean over the 25 iterations of a whole epsilon run. Data:
uniform decisions on the real scenarios (the
cache of ``benchmarks/outcome_transform.py`` when present, else simulated now).
"""

import argparse
import time
from pathlib import Path

import numpy as np
from machine import header  # benchmarks/ is on sys.path when run as a script
from outcome_transform import samples  # benchmarks/ is on sys.path when run as a script

from stormbo.engine.run import run
from stormbo.optim.bo import BayesianOptimization
from stormbo.scenarios import Epsilon, Gamma

ROOT = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1,
                        help="torch threads (default 1, as the CLI and the harness's workers fit)")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    print(f"torch threads: {torch.get_num_threads()}")
    gamma = Gamma()
    data = {}
    for env, n in ((gamma, 80), (Epsilon(), 60)):
        with env:
            X, y = samples(env, n)
        data[env.dim] = (X[:30], y[:30], env)
    sim = []
    for k in range(args.repeats):
        t0 = time.perf_counter()
        run(gamma._task(np.random.default_rng(k).random(4)))
        sim.append(time.perf_counter() - t0)
    sim = float(np.median(sim))
    print(f"one gamma simulation: {sim:.3f} s (median of {args.repeats})")
    print(f"{'d':>3} {'model':<7}{'s/iteration':>12}{'x gamma sim':>13}")
    for d, (X, y, env) in data.items():
        for model in ("gp", "mlhgp"):
            bo = BayesianOptimization(env, budget=31, seed=0, model=model, composite=False)  # the scalar GP
            times = []
            for k in range(args.repeats):
                t0 = time.perf_counter()
                bo.propose(X, y, q=1, iteration=k)
                times.append(time.perf_counter() - t0)
            t = float(np.median(times))
            print(f"{d:>3} {model:<7}{t:>12.3f}{t / sim:>13.2f}")
    composite_cost(args.repeats, sim)


def composite_cost(repeats: int, sim: float) -> None:
    """Grey-box BO's time per iteration against the scalar GP's, side by side (interleaved),
    at n = 30 on the evaluations (with their terms) of BO's seed-0 run of the committed
    comparison (``results/gamma``, ``results/epsilon``): composite BO (the default: its joint
    fit capped at 150 L-BFGS-B steps, 128 MC samples), fitted to convergence, with 256 MC samples."""
    from stormbo.experiments.store import read, rows
    from stormbo.scenarios import make_env

    for name in ("gamma", "epsilon"):
        if not (ROOT / "results" / name / "runs.json").exists():
            print(f"{name}: no committed comparison in results/{name} (make results makes it)")
            continue
        with make_env(name, max_workers=0) as env:
            frame = rows(read(ROOT / "results" / name), {"problem": name, "optimizer": "bo", "seed": 0}).head(30)
            X, y = frame[list(env.decision_names)].to_numpy(dtype=float), frame["y"].to_numpy()
            terms = frame[[f"term {n}" for n in env.term_names]].to_numpy(dtype=float)
            variants = {"gp": {"composite": False}, "composite, fit to end": {"composite": True, "composite_fit_steps": None},
                        "composite (default)": {"composite": True},
                        "composite, 256 MC": {"composite": True, "mc_samples": 256}}
            bos = {k: BayesianOptimization(env, budget=31, seed=0, **o) for k, o in variants.items()}
            times = {k: [] for k in bos}
            for k in range(repeats):
                for label, bo in bos.items():
                    t0 = time.perf_counter()
                    bo.propose(X, y, q=1, iteration=k, **({"terms": terms} if bo.composite else {}))
                    times[label].append(time.perf_counter() - t0)
            whole = [] if name != "epsilon" else run_mean(bos["composite (default)"], X, y, terms)
        t = {k: float(np.median(v)) for k, v in times.items()}
        for label in bos:
            if label != "gp":
                print(f"{env.dim:>3} {label:<21}{t[label]:>9.3f}{t[label] / sim:>13.2f}   "
                      f"({t[label] / t['gp']:.1f}x the scalar GP's {t['gp']:.3f} s; {terms.shape[1]} terms; {name})")
        if whole:
            print(f"{env.dim:>3} the default over a whole run: {np.mean(whole):.3f} s an iteration (mean of its "
                  f"{len(whole)} iterations, n = 5..29 evaluations seen; {name})")


def run_mean(bo: BayesianOptimization, X: np.ndarray, y: np.ndarray, terms: np.ndarray) -> list[float]:
    """Seconds of each of a 30-simulation run's 25 proposals, from the evaluations it had
    seen (n = 5..29): BO's time per iteration over a whole run, not only its last."""
    seconds = []
    for n in range(5, 30):
        t0 = time.perf_counter()
        bo.propose(X[:n], y[:n], q=1, iteration=n, terms=terms[:n])
        seconds.append(time.perf_counter() - t0)
    return seconds


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
