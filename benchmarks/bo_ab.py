"""A/B of BO variants on full optimization runs over the development suite, paired by seed.

    nice -n 19 python benchmarks/bo_ab.py --variants default,mc256 [--problems gamma,theta-depth-rule,...]
                                          [--seeds 0-9] [--jobs 2] [--out results/ab/suite] [--table-only]

A variant is a set of options of ``BayesianOptimization`` (or a function of the problem
that returns them, e.g. a warm start at the centre of its bounds); the first one named is
the baseline. The suite (``suite.py``): static decisions and closed-loop policies on
pystorms' networks and synthetic problems with penalty cliffs, d = 2 to 13; each problem
has its budget and its number of seeds (``--seeds`` overrides them for all).

Runs go into one table in ``OUT`` (:mod:`stormbo.experiments.store`: ``evaluations.csv.gz``
and ``runs.json``, keyed by problem, variant and seed) as each finishes; a run under way
lives in ``OUT/runs/PROBLEM/VARIANT/seed-S`` and is resumed from there (or from the table)
when the command is repeated. The tables (one per problem, markdown): the best value after
the budget over seeds (median, mean, std), the share of seeds within 2x of the best value
any run found on that problem, the paired two-sided Wilcoxon signed-rank p against the
baseline and the wins / losses / ties against it seed by seed; then one table of the
whole suite, on the ratios of each run's best to the baseline's of the same problem and
seed (a variant wins on the suite, not on one problem). Each worker process runs one torch
thread and simulates in-process.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import multiprocessing
import signal
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
from suite import DEFAULT_SUITE, EXPENSIVE, PROBLEMS, make_problem
from synthetic import SYNTHETIC, SYNTHETIC_TERMS

from stormbo.validation import seed_list

# --- variants ---------------------------------------------------------------------------


def _centre_open(problem: Any) -> dict:
    lower, upper = np.asarray(problem.bounds, dtype=np.float64)
    return {"initial_X": np.stack([(lower + upper) / 2, upper]).tolist()}


#: variant -> options of BayesianOptimization, or a function of the problem returning them.
VARIANTS: dict[str, dict | Callable[[Any], dict]] = {
    "default": {},  # BO's defaults as they are
    "mc256": {"mc_samples": 256},  # 256 quasi-MC samples in the acquisition (composite BO's first default)
    "mc512": {"mc_samples": 512},
    "tr": {"trust_region": True},  # the acquisition over TuRBO-1's trust region around the best evaluation
    "no-tr": {"trust_region": False},  # over the whole box
    # BO in batches: q decisions an iteration (qLogEI), simulated together (benchmarks/batch.py)
    **{f"q{q}": {"q": q} for q in (2, 4, 8)},
    # less work an iteration (the time rule of benchmarks/optim.py): half the fit's steps, half the restarts and raw samples
    "tr-lean": {"trust_region": True, "composite_fit_steps": 75, "num_restarts": 5, "raw_samples": 256,
                "acquisition_maxiter": 50},
    "base": {"model_options": {"priors": None}, "composite": False},  # BO's default until the MAP A/B
    "map": {"model_options": {"priors": "dim-scaled"}, "composite": False},  # the default until composite
    "centre-open": lambda p: {**_centre_open(p), "composite": False},
    "map-centre-open": lambda p: {**_centre_open(p), "model_options": {"priors": "dim-scaled"}, "composite": False},
    "ts": {"acquisition": "ts"},
    # grey-box: one GP per term, qLogEI of their known sum (MAP priors), the joint fit to convergence
    "composite": {"composite": True, "composite_fit_steps": None},
    "composite-cap150": {"composite": True, "composite_fit_steps": 150},  # capped at 150 steps (256 MC samples)
    # the same with 128 quasi-MC samples of the terms' posterior in qLogEI instead of 256: BO's default
    "composite-mc128": {"composite": True, "composite_fit_steps": 150, "mc_samples": 128},
}
#: variants that need an objective made of terms (``term_names``); skipped on other problems.
NEEDS_TERMS = {"composite", "composite-cap150", "composite-mc128"}


def has_terms(problem: str) -> bool:
    """Whether the problem is a known sum of terms: every SWMM scenario, and the synthetic
    problems of :data:`SYNTHETIC_TERMS`."""
    return problem not in SYNTHETIC or problem in SYNTHETIC_TERMS


def applies(variant: str, problem: str) -> bool:
    return variant not in NEEDS_TERMS or has_terms(problem)


def options(variant: str, problem: Any) -> dict:
    spec = VARIANTS[variant]
    return dict(spec(problem) if callable(spec) else spec)


# --- running ------------------------------------------------------------------------------

_PROBLEMS: dict[str, Any] = {}


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)


def run_one(task: tuple[str, str, int, str]) -> tuple[str, str, int, float, float]:
    """Run (or resume) one (variant, problem, seed) in its directory; its best value."""
    import warnings

    from stormbo.optim import BayesianOptimization

    variant, problem_name, seed, where = task
    if problem_name not in _PROBLEMS:
        _PROBLEMS[problem_name] = make_problem(problem_name)
    problem = _PROBLEMS[problem_name]
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # third-party warnings would flood the log of a long A/B
        result = BayesianOptimization(problem, budget=PROBLEMS[problem_name].budget, seed=seed, out=where,
                                      resume=True, progress=False, **options(variant, problem)).run()
    return variant, problem_name, seed, result.best_y, time.perf_counter() - t0


def run_dir(out: Path, problem: str, variant: str, seed: int) -> Path:
    return out / "runs" / problem / variant / f"seed-{seed}"


def key(problem: str, variant: str, seed: int) -> dict:
    return {"problem": problem, "variant": variant, "optimizer": "bo", "seed": seed}


class Stored:
    """The runs of ``OUT``'s table: their results by (problem, variant, seed)."""

    def __init__(self, out: Path):
        from stormbo.experiments import store

        self.out, self.store = out, store
        runs = store.read(out).runs if (out / store.RUNS).exists() else []
        self.result = {(r["key"]["problem"], r["key"]["variant"], r["key"]["seed"]): r["result"] for r in runs}

    def has(self, problem: str, variant: str, seed: int) -> bool:
        return (problem, variant, seed) in self.result

    def best(self, problem: str, variant: str, seed: int) -> float | None:
        result = self.result.get((problem, variant, seed))
        return None if result is None else float(result["best_y"])

    def seconds_per_iteration(self, problem: str, variant: str, seed: int) -> float | None:
        """A finished run's mean wall time of one BO iteration (fit and acquisition), if known."""
        seconds = self.result[(problem, variant, seed)]["info"]["seconds_per_iteration"]
        return None if seconds is None else float(seconds)

    def save(self, problem: str, variant: str, seed: int) -> None:
        """Pack a run's directory into the table (in place of its old rows); a finished run's
        directory is removed."""
        import fcntl
        import shutil

        where = run_dir(self.out, problem, variant, seed)
        with open(where / "run.json") as f:
            dim = int(json.load(f)["dim"])
        self.out.mkdir(parents=True, exist_ok=True)
        with open(self.out / ".lock", "w") as lock:  # two A/Bs may share a table (e.g. epsilon's beside the rest)
            fcntl.flock(lock, fcntl.LOCK_EX)
            self.store.save(self.out, [(where, key(problem, variant, seed), _logged_names(where, dim))])
            self.__init__(self.out)
        if (where / "result.json").exists():
            shutil.rmtree(where)

    def unpack(self, problem: str, variant: str, seed: int) -> None:
        """Write an unfinished run of the table back into its directory, to be resumed."""
        self.store.unpack(self.out, key(problem, variant, seed), run_dir(self.out, problem, variant, seed))


def reuse(stored: Stored, source: Path, problem: str, variant: str, seeds: list[int]) -> list[int]:
    """Put into the table, as runs of ``variant``, the finished BO runs of another experiment's
    table (``source``: e.g. ``results/control``, keyed by problem, policy, optimizer, seed) of the
    same problem and seeds whose settings are the variant's (``run.json`` but for the budget),
    cut to the suite's budget: BO's first ``b`` evaluations are its run of budget ``b`` (the same
    design of 5 points, the same seed at every iteration). Their seconds per iteration are not
    known for the cut run (None). Returns the seeds taken."""

    from stormbo.experiments import store
    from stormbo.optim import BayesianOptimization

    spec = PROBLEMS[problem]
    if not spec.scenario or not (source / store.RUNS).exists():
        return []
    experiment, taken = _read(source), []
    for seed in seeds:
        if stored.has(problem, variant, seed):
            continue
        wanted = {"problem": spec.scenario, "optimizer": "bo", "seed": seed}
        found = [r for r in experiment.runs if all(r["key"].get(k) == v for k, v in wanted.items())
                 and r["key"].get("policy", "static") == (spec.policy or "static")]  # a comparison has no policy
        if len(found) != 1:
            continue
        record = found[0]
        if problem not in _PROBLEMS:
            _PROBLEMS[problem] = make_problem(problem)
        env = _PROBLEMS[problem]
        asked = BayesianOptimization(env, budget=spec.budget, seed=seed, **options(variant, env)).config()
        saved = dict(record["run"])
        if record["result"] is None or saved.pop("budget") < spec.budget or {**saved, "budget": spec.budget} != asked:
            continue
        rows = store.rows(experiment, record["key"]).head(spec.budget)
        best = int(rows["y"].to_numpy().argmin())
        result = {"best_y": float(rows["y"].iloc[best]), "best_x": rows[record["decision"]].iloc[best].tolist(),
                  "info": {"seconds_per_iteration": None},
                  "cut_from": {"experiment": source.as_posix(), "key": record["key"], "budget": record["run"]["budget"]}}
        new_key = key(problem, variant, seed)
        new = {**record, "key": new_key, "path": run_dir(Path("."), problem, variant, seed).as_posix(),
               "run": asked, "result": result}
        frame = rows.copy()
        for name, value in reversed(list(new_key.items())):
            frame.insert(0, name, value)
        old = store.read(stored.out) if (stored.out / store.RUNS).exists() else None
        merged = store.merge((old.frame, old.runs), (frame, [new])) if old is not None else (frame, [new])
        store.write(stored.out, *merged, old.invocations if old is not None else [])
        stored.__init__(stored.out)
        taken.append(seed)
    return taken


@functools.lru_cache(maxsize=None)
def _read(source: Path):
    """Another experiment's table, read once however many problems take runs from it."""
    from stormbo.experiments import store

    return store.read(source)


def _logged_names(where: Path, dim: int) -> list[str]:
    """The decision's column names as the run's log has them."""
    import pandas as pd

    return pd.read_csv(where / "evaluations.csv", nrows=0).columns.tolist()[3:3 + dim]


# --- tables -------------------------------------------------------------------------------


def table(stored: Stored, problem: str, variants: list[str], seeds: list[int]) -> str:
    from scipy.stats import wilcoxon

    best = {v: {s: stored.best(problem, v, s) for s in seeds} for v in variants}
    known = min((y for v in variants for y in best[v].values() if y is not None), default=None)
    base = variants[0]
    spec = PROBLEMS[problem]
    lines = [f"### {problem} ({spec.kind}, d = {spec.dim}, budget {spec.budget}; best value found by any run: "
             f"{'-' if known is None else f'{known:.6g}'})", "",
             "| variant | seeds | median | mean | std | within 2x of best | Wilcoxon p vs " + base
             + " | wins / losses / ties vs " + base + " | s / BO iteration (median of runs) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for v in variants:
        ys = np.array([y for y in best[v].values() if y is not None])
        if not len(ys):
            lines.append(f"| {v} | 0 | | | | | | | |")
            continue
        spi = [t for s in seeds if best[v][s] is not None
               for t in [stored.seconds_per_iteration(problem, v, s)] if t is not None]
        within = f"{np.mean(ys <= 2 * known):.0%}" if known is not None and known > 0 else ""
        p = wl = ""
        if v != base:
            pairs = [(best[v][s], best[base][s]) for s in seeds if best[v][s] is not None and best[base][s] is not None]
            if pairs:
                a, b = np.array(pairs).T
                rel = np.isclose(a, b, rtol=1e-9, atol=0.0)
                wl = f"{int(np.sum((a < b) & ~rel))} / {int(np.sum((a > b) & ~rel))} / {int(np.sum(rel))}"
                if np.any(~rel):
                    p = f"{wilcoxon(a, b).pvalue:.2g}"
        std = ys.std(ddof=1) if len(ys) > 1 else 0.0
        lines.append(f"| {v} | {len(ys)} | {np.median(ys):.6g} | {ys.mean():.6g} | {std:.6g} | {within} | {p} | {wl} "
                     f"| {np.median(spi) if spi else float('nan'):.3g} |")
    return "\n".join(lines)


def suite_table(stored: Stored, problems: list[str], variants: list[str], seeds: dict[str, list[int]]) -> str:
    """Every (problem, seed) pair of the suite at once: the ratio of each variant's best to
    the baseline's (the problems' scales differ by orders of magnitude, ratios do not)."""
    from scipy.stats import wilcoxon

    base = variants[0]
    lines = [f"### the suite: {', '.join(problems)} (pairs of runs with the same problem and seed)", "",
             f"| variant | pairs | median ratio to {base} | geometric mean ratio | wins / losses / ties | "
             "Wilcoxon p (log ratios) | problems won / lost (median) |", "|---|---:|---:|---:|---:|---:|---:|"]
    for v in variants[1:]:
        logs, won, lost = [], 0, 0
        for p in problems:
            mine = []
            for s in seeds[p]:
                a, b = stored.best(p, v, s), stored.best(p, base, s)
                if a is not None and b is not None and a > 0 and b > 0:
                    mine.append(math.log10(a / b))
            logs.extend(mine)
            if mine:
                won, lost = won + (np.median(mine) < 0), lost + (np.median(mine) > 0)
        if not logs:
            lines.append(f"| {v} | 0 | | | | | |")
            continue
        r = np.array(logs)
        tie = np.abs(r) < 1e-9
        p = f"{wilcoxon(r[~tie]).pvalue:.2g}" if np.sum(~tie) else ""
        lines.append(f"| {v} | {len(r)} | {10 ** np.median(r):.3g} | {10 ** r.mean():.3g} | "
                     f"{int(np.sum((r < 0) & ~tie))} / {int(np.sum((r > 0) & ~tie))} / {int(np.sum(tie))} | {p} | "
                     f"{won} / {lost} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", default="default,mc256")
    parser.add_argument("--problems", default=",".join(DEFAULT_SUITE),
                        help=f"comma-separated (default: the cheap suite; {', '.join(EXPENSIVE)} when named)")
    parser.add_argument("--seeds", default=None, help="e.g. 0-9 (default: each problem's own count)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default="results/ab/suite")
    parser.add_argument("--table-only", action="store_true")
    parser.add_argument("--reuse", default=None,
                        help="other experiments' tables (e.g. results/control,results/gamma) whose finished BO runs "
                             "with the first variant's settings are taken as its runs, cut to the budget")
    parser.add_argument("--pack", action="store_true",
                        help="pack the runs under way (OUT/runs/...) into the table, to commit them, and stop")
    args = parser.parse_args()
    variants, problems = args.variants.split(","), args.problems.split(",")
    for name in variants:
        if name not in VARIANTS:
            parser.error(f"unknown variant {name!r}; one of {', '.join(VARIANTS)}")
    for name in problems:
        if name not in PROBLEMS:
            parser.error(f"unknown problem {name!r}; one of {', '.join(PROBLEMS)}")
    seeds = {p: seed_list(args.seeds) if args.seeds else list(range(PROBLEMS[p].seeds)) for p in problems}
    out = Path(args.out)
    for v in variants:
        for p in problems:
            if not applies(v, p):
                print(f"skipping {v} on {p}: the problem has no terms", flush=True)
    stored = Stored(out)
    if args.pack:
        for where in sorted((out / "runs").glob("*/*/seed-*/run.json")):
            problem, variant, seed = where.parts[-4], where.parts[-3], int(where.parts[-2][len("seed-"):])
            stored.save(problem, variant, seed)
            print(f"packed {problem} {variant} seed {seed}")
        return
    if args.reuse:  # no simulation: runs read from another table
        import fcntl

        out.mkdir(parents=True, exist_ok=True)
        with open(out / ".lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            stored.__init__(out)
            for source in args.reuse.split(","):
                for p in problems:
                    taken = reuse(stored, Path(source), p, variants[0], seeds[p])
                    if taken:
                        print(f"{p} {variants[0]}: seeds {taken} taken from {source}", flush=True)
    # seeds outermost: whatever is finished when the run is stopped is paired across variants
    order = sorted({s for p in problems for s in seeds[p]})
    tasks = [(v, p, s, str(run_dir(out, p, v, s))) for s in order for p in problems if s in seeds[p]
             for v in variants if stored.best(p, v, s) is None and applies(v, p)]
    for v, p, s, where in tasks:  # an unfinished run of the table, not on disk: resumed from the table
        if stored.has(p, v, s) and not (Path(where) / "run.json").exists():
            stored.unpack(p, v, s)
    if tasks and not args.table_only:
        # killed (SIGTERM), the pool's workers go too: no orphan goes on writing into a run's directory
        signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
        print(f"{len(tasks)} runs to do", flush=True)
        t0 = time.perf_counter()
        with multiprocessing.get_context("spawn").Pool(args.jobs, initializer=_init_worker) as pool:
            for k, (v, p, s, y, secs) in enumerate(pool.imap_unordered(run_one, tasks), 1):
                stored.save(p, v, s)
                print(f"[{k}/{len(tasks)} {time.perf_counter() - t0:.0f} s] {p} {v} seed {s}: {y:.6g} "
                      f"({secs:.0f} s)", flush=True)
    for p in problems:
        print()
        print(table(stored, p, variants, seeds[p]))
    if len(variants) > 1:
        print()
        print(suite_table(stored, problems, variants, seeds))


if __name__ == "__main__":
    main()
