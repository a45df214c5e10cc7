"""A/B of BO variants on full optimization runs over a development suite, paired by seed.

    nice -n 19 python benchmarks/bo_ab.py [--variants base,map,composite-mc128] [--problems gamma,theta,...]
                                          [--seeds 0-9] [--jobs 2] [--out results/ab] [--table-only]

A variant is a set of options of ``BayesianOptimization`` (or a function of the problem
that returns them, e.g. a warm start at the centre of its bounds); the first one named is
the baseline. The suite: the paper's gamma (budget 30), pystorms' theta (cheap, 2 valves,
budget 20), and three synthetic problems written here in plain numpy that share what makes
the stormwater objectives hard: penalty plateaus (a region where the objective is a large
constant, like a flooded basin), step penalties (water left at the end) and values over
many orders of magnitude, in 5 to 8 dimensions. Their minimizers are not at the centre of
the box or at its upper corner (the "all open" decision of a network), so a variant that
only helps on gamma because of where gamma's optimum lies shows it here.

Every (variant, problem, seed) run is persisted by the optimizer itself
(``OUT/PROBLEM/VARIANT/seed-S``: ``run.json``, ``evaluations.csv``, ``history.csv``,
``result.json``); a run with a ``result.json`` is skipped, a killed one resumed. The tables
(one per problem, markdown): the best value after the budget over seeds (median, mean,
std), the share of seeds within 2x of the best value any run found on that problem, the
paired two-sided Wilcoxon signed-rank p against the baseline and the wins / losses / ties
against it seed by seed; then one table of the whole suite, on the ratios of each run's
best to the baseline's of the same problem and seed (a variant wins on the suite, not on
one problem). Each worker process runs one torch thread and simulates in-process.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from stormbo.validation import seed_list

# --- synthetic problems (plain numpy; minimize; bounds [0, 1]^d) ---------------------------


class Synthetic:
    """``f(X)``: ``n x d`` in ``[0, 1]^d`` -> ``n x 1`` (lower is better), numpy only."""

    def __init__(self, name: str, d: int, f: Callable[[np.ndarray], np.ndarray]):
        self.name, self.f = name, f
        self.bounds = np.stack([np.zeros(d), np.ones(d)])

    def __call__(self, X: Any) -> np.ndarray:
        return self.f(_array(X)).reshape(-1, 1)


class SyntheticTerms(Synthetic):
    """A :class:`Synthetic` that is a known sum of named terms (``term_names``,
    ``terms(X) -> n x n_terms``), as an ``SWMMEnv`` is; ``f(X)`` is unchanged (the terms sum
    to it up to float rounding), so runs of variants that ignore the terms are the same."""

    def __init__(self, name: str, d: int, f: Callable[[np.ndarray], np.ndarray],
                 terms: Callable[[np.ndarray], np.ndarray], term_names: tuple[str, ...]):
        super().__init__(name, d, f)
        self._terms, self.term_names = terms, tuple(term_names)

    def terms(self, X: Any) -> np.ndarray:
        return self._terms(_array(X))


def _array(X: Any) -> np.ndarray:
    return np.atleast_2d(np.asarray(X.detach().cpu() if hasattr(X, "detach") else X, dtype=np.float64))


def _basins_flow(X: np.ndarray):
    """Per basin of :func:`basins`: its release and the excess over its capacity (``n x 6``
    each; the excess > 0 where the basin floods)."""
    load = np.array([0.8, 0.6, 0.9, 0.5, 0.7, 0.6])
    cap = np.array([0.9, 0.8, 1.0, 0.8, 1.0, 1.2])
    release, excess = np.zeros_like(X), np.zeros_like(X)
    upstream = np.zeros(len(X))
    for i in range(X.shape[1]):
        inflow = load[i] + upstream
        release[:, i] = np.minimum(3.0 * X[:, i], inflow)
        excess[:, i] = inflow - release[:, i] - cap[i]
        upstream = release[:, i]
    return release, excess


def basins(X: np.ndarray) -> np.ndarray:
    """Six basins in series (d = 6), a caricature of gamma: basin i holds inflow ``load_i``
    plus what basin i-1 releases; opening x_i releases up to ``3 x_i`` units. Release above
    0.5 costs 100 per unit (a hinge, the flow exceedance); storage above capacity floods (1e4
    per unit plus a plateau of 1e6 per flooded basin); an opening under 0.12 leaves water
    (a 1e3 step). 6% of uniform decisions flood nothing; the best of 4e5 uniform draws is
    54.5 (openings 0.16 - 0.25), the centre 521, the upper corner 1031."""
    release, excess = _basins_flow(X)
    total = np.zeros(len(X))
    for i in range(X.shape[1]):
        flood = np.maximum(excess[:, i], 0.0)
        total += 100.0 * np.maximum(release[:, i] - 0.5, 0.0) + 1e4 * flood + 1e6 * (flood > 0)
        total += 1e3 * (X[:, i] < 0.12)
    return total + 1.0


def basins_terms(X: np.ndarray) -> np.ndarray:
    """The terms of :func:`basins`, ``n x 7``: one per basin (its exceedance, flooding,
    flooded plateau and water-left step, as gamma's three terms per basin) and the offset 1."""
    release, excess = _basins_flow(X)
    flood = np.maximum(excess, 0.0)
    terms = np.ones((len(X), X.shape[1] + 1))  # the last column: the offset 1
    terms[:, :-1] = 100.0 * np.maximum(release - 0.5, 0.0) + 1e4 * flood + 1e6 * (flood > 0) + 1e3 * (X < 0.12)
    return terms


def basins_penalty_terms(X: np.ndarray) -> np.ndarray:
    """:func:`basins` as ``n x 13`` terms: per basin its costs (exceedance, flooding per
    unit, the water-left step), then per basin its flooded plateau (1e6: a penalty), then
    the offset 1; the same sum."""
    release, excess = _basins_flow(X)
    flood = np.maximum(excess, 0.0)
    costs = 100.0 * np.maximum(release - 0.5, 0.0) + 1e4 * flood + 1e3 * (X < 0.12)
    return np.hstack([costs, 1e6 * (flood > 0), np.ones((len(X), 1))])


_SHIFT5 = np.array([0.31, 0.62, 0.27, 0.71, 0.44])


def ackley_plateau(X: np.ndarray) -> np.ndarray:
    """Shifted Ackley in d = 5 (minimum 0 at ``_SHIFT5``, on [-5, 5] scaled to the box), plus
    a flooding-like plateau 1e5 + 1e5 * depth where ``x_0 + x_1 < 0.7`` (about a quarter of
    the box; the minimizer lies 0.23 from its edge)."""
    Z = 10.0 * (X - _SHIFT5)
    d = X.shape[1]
    a = -20.0 * np.exp(-0.2 * np.sqrt((Z**2).sum(1) / d)) - np.exp(np.cos(2 * np.pi * Z).sum(1) / d) + 20.0 + math.e
    depth = np.maximum(0.7 - X[:, 0] - X[:, 1], 0.0)
    return np.maximum(a, 0.0) + (depth > 0) * (1e5 + 1e5 * depth)


_SHIFT8 = np.array([0.23, 0.58, 0.81, 0.36, 0.64, 0.19, 0.47, 0.72])


def levy_heavy(X: np.ndarray) -> np.ndarray:
    """Shifted Levy in d = 8 (minimum at ``_SHIFT8``) through ``10 ** (levy / 10)``: values
    from 1 to ~1e7 (a heavy tail), plus a plateau of 1e9 where the sum of the first three
    inputs exceeds 2.1 (the minimizer's sum is 1.62)."""
    W = 1.0 + 10.0 * (X - _SHIFT8) / 4.0
    levy = (np.sin(np.pi * W[:, 0]) ** 2
            + (((W[:, :-1] - 1) ** 2) * (1 + 10 * np.sin(np.pi * W[:, :-1] + 1) ** 2)).sum(1)
            + (W[:, -1] - 1) ** 2 * (1 + np.sin(2 * np.pi * W[:, -1]) ** 2))
    return 10.0 ** (levy / 10.0) + 1e9 * (X[:, :3].sum(1) > 2.1)


def ackley_terms(X: np.ndarray) -> np.ndarray:
    """:func:`ackley_plateau` as ``n x 2`` terms: the Ackley part, then the plateau."""
    depth = np.maximum(0.7 - X[:, 0] - X[:, 1], 0.0)
    return np.stack([ackley_plateau(X) - (depth > 0) * (1e5 + 1e5 * depth), (depth > 0) * (1e5 + 1e5 * depth)], 1)


def levy_terms(X: np.ndarray) -> np.ndarray:
    """:func:`levy_heavy` as ``n x 2`` terms: the Levy part, then the 1e9 plateau."""
    plateau = 1e9 * (X[:, :3].sum(1) > 2.1)
    return np.stack([levy_heavy(X) - plateau, plateau], 1)


SYNTHETIC = {"basins6": (basins, 6), "ackley5": (ackley_plateau, 5), "levy8": (levy_heavy, 8),
             "basins6c": (basins, 6), "ackley5c": (ackley_plateau, 5), "levy8c": (levy_heavy, 8)}
#: synthetic problem -> (its terms, their names): those that are a known sum of terms.
SYNTHETIC_TERMS = {"basins6": (basins_terms, tuple(f"basin {i + 1}" for i in range(6)) + ("offset",))}
#: synthetic problem -> (terms, names): the same functions as sums of terms, their penalty
#: plateaus terms of their own (the suite of the composite variants).
SYNTHETIC_TERMS.update({
    "basins6c": (basins_penalty_terms, tuple(f"basin {i + 1}" for i in range(6))
                 + tuple(f"flooded {i + 1}" for i in range(6)) + ("offset",)),
    "ackley5c": (ackley_terms, ("ackley", "plateau")),
    "levy8c": (levy_terms, ("levy", "plateau")),
})

#: problem -> budget.
PROBLEMS = {"gamma": 30, "theta": 20, "basins6": 30, "ackley5": 30, "levy8": 30,
            "basins6c": 30, "ackley5c": 30, "levy8c": 30,  # the composite suite: --problems ...
            "epsilon": 30}  # epsilon (d = 11, ~7 s a simulation) only when named: --problems epsilon
DEFAULT_SUITE = ["gamma", "theta", "basins6", "ackley5", "levy8"]


def make_problem(name: str) -> Any:
    if name in SYNTHETIC:
        f, d = SYNTHETIC[name]
        if name in SYNTHETIC_TERMS:
            return SyntheticTerms(name, d, f, *SYNTHETIC_TERMS[name])
        return Synthetic(name, d, f)
    from stormbo.scenarios import make_env

    return make_env(name, max_workers=0)  # simulate in the worker process itself


# --- variants ---------------------------------------------------------------------------


def _centre_open(problem: Any) -> dict:
    lower, upper = np.asarray(problem.bounds, dtype=np.float64)
    return {"initial_X": np.stack([(lower + upper) / 2, upper]).tolist()}


#: variant -> options of BayesianOptimization, or a function of the problem returning them.
VARIANTS: dict[str, dict | Callable[[Any], dict]] = {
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
    """Run (or resume) one (variant, problem, seed) into its directory; its best value."""
    import warnings

    from stormbo.optim import BayesianOptimization

    variant, problem_name, seed, out = task
    if problem_name not in _PROBLEMS:
        _PROBLEMS[problem_name] = make_problem(problem_name)
    problem = _PROBLEMS[problem_name]
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # third-party warnings would flood the log of a long A/B
        result = BayesianOptimization(problem, budget=PROBLEMS[problem_name], seed=seed, out=out, resume=True,
                                      progress=False, **options(variant, problem)).run()
    return variant, problem_name, seed, result.best_y, time.perf_counter() - t0


def run_dir(out: Path, problem: str, variant: str, seed: int) -> Path:
    return out / problem / variant / f"seed-{seed}"


def seconds_per_iteration(path: Path) -> float:
    """A finished run's mean wall time of one BO iteration (fit and acquisition), from its
    ``result.json``."""
    return float(json.loads((path / "result.json").read_text())["info"]["seconds_per_iteration"])


def best_of(path: Path) -> float | None:
    result = path / "result.json"
    return json.loads(result.read_text())["best_y"] if result.exists() else None


# --- tables -------------------------------------------------------------------------------


def table(out: Path, problem: str, variants: list[str], seeds: list[int]) -> str:
    from scipy.stats import wilcoxon

    best = {v: {s: best_of(run_dir(out, problem, v, s)) for s in seeds} for v in variants}
    known = min((y for v in variants for y in best[v].values() if y is not None), default=None)
    base = variants[0]
    lines = [f"### {problem} (budget {PROBLEMS[problem]}; best value found by any run: "
             f"{'-' if known is None else f'{known:.6g}'})", "",
             "| variant | seeds | median | mean | std | within 2x of best | Wilcoxon p vs " + base
             + " | wins / losses / ties vs " + base + " | s / BO iteration (median of runs) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for v in variants:
        ys = np.array([y for y in best[v].values() if y is not None])
        if not len(ys):
            lines.append(f"| {v} | 0 | | | | | | | |")
            continue
        spi = [seconds_per_iteration(run_dir(out, problem, v, s)) for s in seeds if best[v][s] is not None]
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
                     f"| {np.median(spi):.3g} |")
    return "\n".join(lines)


def suite_table(out: Path, problems: list[str], variants: list[str], seeds: list[int]) -> str:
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
            for s in seeds:
                a, b = best_of(run_dir(out, p, v, s)), best_of(run_dir(out, p, base, s))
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
    parser.add_argument("--variants", default="map,composite-mc128")
    parser.add_argument("--problems", default=",".join(DEFAULT_SUITE))
    parser.add_argument("--seeds", default="0-9")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default="results/ab")
    parser.add_argument("--table-only", action="store_true")
    args = parser.parse_args()
    variants, problems, seeds = args.variants.split(","), args.problems.split(","), seed_list(args.seeds)
    for name in variants:
        if name not in VARIANTS:
            parser.error(f"unknown variant {name!r}; one of {', '.join(VARIANTS)}")
    for name in problems:
        if name not in PROBLEMS:
            parser.error(f"unknown problem {name!r}; one of {', '.join(PROBLEMS)}")
    out = Path(args.out)
    for v in variants:
        for p in problems:
            if not applies(v, p):
                print(f"skipping {v} on {p}: the problem has no terms", flush=True)
    # seeds outermost: whatever is finished when the run is stopped is paired across variants
    tasks = [(v, p, s, str(run_dir(out, p, v, s))) for s in seeds for p in problems for v in variants
             if best_of(run_dir(out, p, v, s)) is None and applies(v, p)]
    if tasks and not args.table_only:
        print(f"{len(tasks)} runs to do", flush=True)
        t0 = time.perf_counter()
        with multiprocessing.get_context("spawn").Pool(args.jobs, initializer=_init_worker) as pool:
            for k, (v, p, s, y, secs) in enumerate(pool.imap_unordered(run_one, tasks), 1):
                print(f"[{k}/{len(tasks)} {time.perf_counter() - t0:.0f} s] {p} {v} seed {s}: {y:.6g} "
                      f"({secs:.0f} s)", flush=True)
    for p in problems:
        print()
        print(table(out, p, variants, seeds))
    if len(variants) > 1:
        print()
        print(suite_table(out, problems, variants, seeds))


if __name__ == "__main__":
    main()
