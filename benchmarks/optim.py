"""BO's own time per iteration against one simulation of the problem, on the SWMM problems of the A/B suite.

    python benchmarks/optim.py [--problems gamma,epsilon-constant-flow,...] [--variants no-tr,tr,mc256]
                               [--repeats 3]

The rule BO's defaults are held to: an iteration (the fit and the acquisition's optimization)
takes at most half of one simulation of the problem, or 1.5 s where a simulation takes under
3 s. Per problem of ``suite.py``: the median of ``repeats`` simulations of decisions of a
committed run (in this process), then one ``BayesianOptimization.propose`` per variant of
``bo_ab.py`` on the run's first ``n`` evaluations (with their terms), for ``n`` at the start,
the middle and the end of a run of the problem's budget; their mean is the time of an
iteration over a whole run. Variants are interleaved, on one torch thread (as BO fits),
after an untimed proposal each (a process's first fit imports what it needs).
Times are the process's CPU seconds (``time.process_time``: on a quiet machine the wall
time of one-threaded work; beside other jobs, much less inflated than the wall time). The
evaluations: the A/B suite's table (``results/ab/suite``, variant ``no-tr``, seed 0), else
the closed-loop experiment's (``results/control``) or the comparison's (``results/gamma``,
``results/epsilon``) BO run of seed 0.
"""

import argparse
import time
from pathlib import Path

import numpy as np
from bo_ab import VARIANTS, options  # benchmarks/ is on sys.path when run as a script
from machine import header
from suite import PROBLEMS, make_problem

from stormbo.experiments.store import find, read, rows
from stormbo.optim.bo import BayesianOptimization, default_n_init

ROOT = Path(__file__).resolve().parents[1]
SWMM = [name for name, p in PROBLEMS.items() if p.kind != "synthetic" and not name.endswith("-64")]  # not the batch runs' copies


def limit(sim: float) -> float:
    """The most an iteration may take next to a simulation of ``sim`` seconds."""
    return 0.5 * sim if sim >= 3.0 else 1.5


def evaluations(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """``X`` (``n x d``), ``y`` (``n``), the terms (``n x n_terms``) of a committed run of
    the problem, and where they come from."""
    spec = PROBLEMS[name]
    policy = spec.policy or "static"
    sources = [("ab/suite", {"problem": name, "variant": "no-tr", "seed": 0}),
               ("ab/suite", {"problem": name, "variant": "default", "seed": 0}),
               ("control", {"problem": spec.scenario, "policy": policy, "optimizer": "bo", "seed": 0}),
               (spec.scenario, {"problem": spec.scenario, "optimizer": "bo", "seed": 0})]
    for where, key in sources:
        if not (ROOT / "results" / where / "runs.json").exists() or (where == spec.scenario and spec.policy):
            continue
        experiment = read(ROOT / "results" / where)
        try:
            record = find(experiment.runs, key)
        except KeyError:
            continue
        frame = rows(experiment, record["key"])
        X = frame[record["decision"]].to_numpy(dtype=np.float64)
        terms = frame[[f"term {t}" for t in record["terms"]]].to_numpy(dtype=np.float64)
        return X, frame["y"].to_numpy(dtype=np.float64), terms, f"results/{where}"
    raise LookupError(f"{name}: no committed BO run of seed 0 (run benchmarks/bo_ab.py on it first)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", default=",".join(SWMM))
    parser.add_argument("--variants", default="no-tr,tr,mc256")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    variants = args.variants.split(",")
    for v in variants:
        if v not in VARIANTS:
            parser.error(f"unknown variant {v!r}; one of {', '.join(VARIANTS)}")
    columns = "".join(f"{v + ' s':>14}{'x sim':>7}{'ok':>4}" for v in variants)
    print(f"{'problem':<22}{'d':>3}{'terms':>6}{'n':>13}{'sim s':>8}{'limit s':>8}{columns}   evaluations of")
    for name in args.problems.split(","):
        spec = PROBLEMS[name]
        try:
            X, y, terms, source = evaluations(name)
        except LookupError as error:
            print(error)
            continue
        with make_problem(name) as env:
            sims = []
            for k in range(args.repeats):
                t0 = time.process_time()
                env(X[k:k + 1])
                sims.append(time.process_time() - t0)
            sim = float(np.median(sims))
            ns = sorted({default_n_init(spec.budget), spec.budget // 2, min(spec.budget - 1, len(y))})
            bos = {v: BayesianOptimization(env, budget=spec.budget, seed=0, **options(v, env)) for v in variants}
            seconds = {v: [] for v in variants}
            for bo in bos.values():  # untimed: the first fit of a process imports sympy (0.7 s)
                bo.propose(X[:ns[0]], y[:ns[0]], q=1, iteration=0, **({"terms": terms[:ns[0]]} if bo.composite else {}))
            for n in ns:
                for v, bo in bos.items():
                    t0 = time.process_time()
                    bo.propose(X[:n], y[:n], q=1, iteration=n, **({"terms": terms[:n]} if bo.composite else {}))
                    seconds[v].append(time.process_time() - t0)
        cells = ""
        for v in variants:
            t = float(np.mean(seconds[v]))
            cells += f"{t:>14.2f}{t / sim:>7.2f}{'yes' if t <= limit(sim) else 'NO':>4}"
        n_label = ",".join(str(n) for n in ns)
        print(f"{name:<22}{spec.dim:>3}{terms.shape[1]:>6}{n_label:>13}{sim:>8.2f}{limit(sim):>8.2f}{cells}   {source}",
              flush=True)


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
