"""Render docs/results.md from the committed experiments (``make results`` runs it all).

    python benchmarks/results.py results/gamma results/epsilon results/heldout/gamma results/heldout/epsilon results/uq results/control results/risk > docs/results.md

Every statement in the output is computed from the experiments' tables
(``stormbo.experiments.store``: ``evaluations.csv.gz`` and ``runs.json`` per directory, risk's
``truth.csv``, uq's tables): the tables, the paper's numbers beside ours, which of the paper's
claims hold, the best value known of each objective over every committed run, and a wall time
only where ``runs.json`` attributes one to the rows it made. Each table compares its rows on
the seeds they all finished; rows with more seeds get a table of their own. The figures are
drawn into ``docs/results/``.
"""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
from results_sections import (  # benchmarks/ is on sys.path when run as a script
    RESULTS,
    control_section,
    risk_section,
    save_convergence,
    tiers,
    uq_section,
)

from stormbo.experiments.store import read
from stormbo.experiments.summary import summarize
from stormbo.optim import OPTIMIZERS

PAPER = {  # Table 1 of the paper: mean and std of the best after 30 simulations, 30 seeds
    "gamma": {"bo": (1875.89, 961.12), "ga": (3070.28, 2063.03)},
    "epsilon": {"bo": (1008.35, 573.83), "ga": (2619.65, 1351.98)},
}
COMMITTED = RESULTS / "paper" / "committed_runs.csv"  # benchmarks/paper_runs.py


def committed_lines(scenario: str, bo: pd.Series, budget: int) -> list[str]:
    """The paper's own code's committed BO runs of ``scenario`` at ``budget`` samples
    (``benchmarks/paper_runs.py``) beside our BO's best per seed ``bo``, or nothing."""
    if not COMMITTED.exists():
        return []
    from scipy.stats import mannwhitneyu

    runs = pd.read_csv(COMMITTED)
    runs = runs[(runs.scenario == scenario) & (runs.samples == budget)].drop_duplicates(["seed"])
    if runs.empty:
        return []
    theirs = runs["best"]
    p = mannwhitneyu(bo.to_numpy(), theirs.to_numpy(), alternative="two-sided").pvalue
    return [f"- The paper's own code, as committed (kLabUM/BaeOpt at {runs.commit.iloc[0][:7]}, GPyOpt's GP and EI, "
            f"{budget} samples; `results/paper/committed_runs.csv` by `benchmarks/paper_runs.py`): "
            f"{len(runs)} seeds, mean {theirs.mean():.2f} +- {theirs.std():.2f}, median {theirs.median():.2f}, "
            f"against the {PAPER[scenario]['bo'][0]:.2f} +- {PAPER[scenario]['bo'][1]:.2f} of its Table 1. "
            f"Our BO: {bo.mean():.2f} +- {bo.std():.2f}, median {bo.median():.2f} "
            f"({'lower' if bo.mean() < theirs.mean() else 'higher'} mean, "
            f"{'lower' if bo.median() < theirs.median() else 'higher'} median; Mann-Whitney p = {p:.2g}, "
            f"different seeds)."]


def finished(root: Path) -> tuple[pd.DataFrame, list[dict]]:
    """The evaluations of the finished runs of the experiment in ``root`` (a table still
    being computed shows what is done), each with its ``best_so_far``, and every run's record."""
    experiment = read(root)
    done = {tuple(r["key"].values()) for r in experiment.runs if r["result"] is not None}
    names = list(experiment.runs[0]["key"])
    frame = experiment.frame
    frame = frame[[k in done for k in zip(*(frame[n] for n in names))]].copy()
    frame["best_so_far"] = frame.groupby(names, sort=False)["y"].cummin()
    order = {name: k for k, name in enumerate(OPTIMIZERS)}  # the registry's order: bo first
    frame = frame.sort_values(["optimizer", "seed", "evaluation"], kind="stable",
                              key=lambda c: c.map(order) if c.name == "optimizer" else c)
    return frame.reset_index(drop=True), experiment.runs


def objective_of(run: dict) -> tuple | None:
    """What identifies one objective across experiments: ``run.json``'s ``objective`` (the
    env's name) and ``dim``, for a static decision (no ``policy``); None for a policy's run."""
    return None if "policy" in run else (run["objective"], int(run["dim"]))


def best_known(objective: tuple) -> list[dict]:
    """Every committed run's lowest evaluation of ``objective`` (see :func:`objective_of`):
    the experiments under ``results/`` and the A/B runs of ``results/ab/summary.csv``."""
    found = []
    for where in sorted(RESULTS.glob("**/runs.json")):  # heldout/gamma, ab/suite too
        experiment = read(where.parent)
        names = list(experiment.runs[0]["key"])
        frame = experiment.frame
        lowest = frame.loc[frame.groupby(names, sort=False)["y"].idxmin()].set_index(names)
        for r in experiment.runs:
            key = tuple(r["key"].values())
            if objective_of(r["run"]) == objective and key in lowest.index:
                at = lowest.loc[key]
                found.append({"y": float(at["y"]), "optimizer": r["key"]["optimizer"], "seed": r["key"]["seed"],
                              "evaluation": int(at["evaluation"]),
                              "root": where.parent.relative_to(RESULTS).as_posix(), "path": r["path"]})
    ab = pd.read_csv(RESULTS / "ab" / "summary.csv")
    ab = ab[(ab.problem == objective[0]) & (ab.dim == objective[1]) & (ab.policy == "static") & (ab.evaluations > 0)]
    found += [{"y": float(r.best), "optimizer": "bo", "seed": int(r.seed), "evaluation": int(r.best_evaluation),
               "root": "ab", "path": f"{r.source}, variant {r.variant}"} for r in ab.itertuples()]
    return found


def reach(evaluations: pd.DataFrame, known: list[dict], root: str, factor: float = 2.0) -> tuple[pd.DataFrame, dict]:
    r"""The tail and the speed of each optimizer against the best value known.

    The best value known is the lowest evaluation of every committed run of the objective
    (``known``; a tie goes to this table's own runs). For each optimizer: ``share``, the
    share of seeds whose best after the budget is within ``factor`` times it, and
    ``to_reach``, the median over seeds of the first evaluation at which the run's best is
    within it, a run that never gets there counted as ``budget + 1`` (censored: ``censored``
    says how many).
    """
    budget = int(evaluations["evaluation"].max())
    at = evaluations.loc[evaluations["y"].idxmin()]
    best = {"y": float(at["y"]), "optimizer": at["optimizer"], "seed": int(at["seed"]),
            "evaluation": int(at["evaluation"]), "root": None}
    for other in sorted(known, key=lambda b: (b["root"] != root, b["root"], b["path"])):
        if other["y"] < best["y"]:
            best = other
    target = factor * best["y"]
    rows = []
    for optimizer, group in evaluations.groupby("optimizer", sort=False):
        first = group[group["y"] <= target].groupby("seed")["evaluation"].min()
        seeds = group["seed"].unique()
        first = first.reindex(seeds, fill_value=budget + 1)
        rows.append({"optimizer": optimizer, "runs": len(seeds), "share": float((first <= budget).mean()),
                     "to_reach": float(np.median(first)), "censored": int((first > budget).sum())})
    return pd.DataFrame(rows).set_index("optimizer"), best


def reach_lines(evaluations: pd.DataFrame, known: list[dict], root: str, objective: tuple,
                factor: float = 2.0) -> list[str]:
    table, best = reach(evaluations, known, root, factor)
    budget = int(evaluations["evaluation"].max())
    where = ("this table's runs" if best["root"] is None else
             f"`results/{best['root']}/`, {'' if best['root'] == 'ab' else 'run '}`{best['path']}`")
    lines = [f"The tail and the speed: the best value known for this scenario is {best['y']:.2f} ({best['optimizer']} "
             f"seed {best['seed']}, evaluation {best['evaluation']}, {where}): the lowest evaluation of every "
             f"committed run of this objective, i.e. every run whose `run.json` names the objective "
             f"`{objective[0]}` with a static decision of {objective[1]} variables, in every experiment under "
             f"`results/` and the A/B runs of `results/ab/summary.csv`. 'within {factor:g}x' "
             f"is the share of seeds whose best after {budget} simulations is at most {factor:g}x that value; "
             f"'simulations to reach' is the median over seeds of the first simulation that gets there "
             f"(a run that never does counts as {budget + 1}, censored)."
             + (f" The best known value is 0 (nothing left above the objective's limits): within {factor:g}x of "
                "it means reaching 0 itself, so this table counts only the runs that found a perfect decision."
                if best["y"] <= 0 else ""), "",
             f"| optimizer | within {factor:g}x | simulations to reach {factor:g}x (median) | runs that never reach |",
             "|---|---:|---:|---:|"]
    for name, r in table.iterrows():
        to_reach = f"> {budget}" if r.to_reach > budget else f"{r.to_reach:g}"
        lines.append(f"| {name} | {100 * r.share:.0f}% | {to_reach} | {int(r.censored)} of {int(r.runs)} |")
    return lines + [""]


def versions(runs: list[dict]) -> dict[str, str]:
    """The peer packages' versions recorded in the runs' results (``info``)."""
    found: dict[str, set] = {}
    for record in sorted(runs, key=lambda r: r["path"]):
        info = (record["result"] or {}).get("info", {})
        if "package" in info:
            found.setdefault(info["package"], set()).add(info["version"])
    return {package: ", ".join(sorted(v)) for package, v in found.items()}


def table_lines(evaluations: pd.DataFrame, scenario: str) -> list[str]:
    """The Table-1-like rows of ``evaluations`` (one per optimizer), the paper's beside them."""
    summary = summarize(evaluations).set_index("optimizer")
    lines = ["| optimizer | runs | mean | std | median | IQR | mean vs BO | Wilcoxon p vs BO | paper mean +- std |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    paper = PAPER.get(scenario, {})
    for name, r in summary.iterrows():
        vs = "" if np.isnan(r.mean_vs_bo_pct) else f"{r.mean_vs_bo_pct:+.1f}%"
        p = "" if np.isnan(r.wilcoxon_p) else f"{r.wilcoxon_p:.2g}"
        ref = paper.get("ga" if name == "ga-paper" else name if name == "bo" else "")
        ref = f"{ref[0]:.2f} +- {ref[1]:.2f}" if ref else ""
        lines.append(f"| {name} | {int(r.runs)} | {r['mean']:.1f} | {r['std']:.1f} | {r['median']:.1f} "
                     f"| {r.q25:.1f} - {r.q75:.1f} | {vs} | {p} | {ref} |")
    return lines


def wall_lines(invocations: list[dict], tables: list[pd.DataFrame], done_seconds: float) -> list[str]:
    """The wall times ``runs.json`` attributes to rows of the tables (an invocation's, for the
    rows every run of which it simulated), and the runs' own simulation time."""
    made, rest = [], []
    for k, table in enumerate(tables):
        left = list(table["optimizer"].unique())
        for inv in invocations:
            simulated = {(r["optimizer"], r["seed"]) for r in inv.get("runs") or ()}
            rows = [o for o in left if {(o, s) for s in table[table.optimizer == o]["seed"].unique()} <= simulated]
            if not rows:
                continue
            n = int(table[table.optimizer.isin(rows)].groupby("optimizer")["seed"].nunique().sum())
            what = ("exactly these runs" if inv["simulated"] == n else
                    f"{inv['simulated']} runs: these and {inv.get('other_runs', 'others')}")
            made.append(f"{', '.join(rows)} ({n} runs{'' if k == 0 else ', the table of more seeds'}): "
                        f"{inv['seconds'] / 60:.1f} min, one invocation that simulated {what}")
            left = [o for o in left if o not in rows]
        rest += [o for o in left if k == 0]
    return ["", "Wall time on the machine that made the runs (2 workers), given only for the rows every run of which "
            "one logged invocation simulated: " + ("; ".join(made) if made else "none") + "."
            + (f" No wall time is given for the other rows ({', '.join(rest)}): the invocations that made their runs "
               "also made runs no longer in this table, or their log lines do not say which runs they made."
               if rest and made else ""),
            "", f"Simulation time inside the finished runs (their own `seconds`): {done_seconds / 60:.1f} min of "
            "worker time.", ""]


def section(root: Path) -> str:
    every, runs = finished(root)
    experiment = read(root)
    scenario = root.name
    heldout = root.parent.name == "heldout"  # the comparison on seeds no A/B used
    budget = int(every["evaluation"].max())
    tables = tiers(every, "optimizer")
    evaluations = tables[0]
    summary = summarize(evaluations).set_index("optimizer")
    seeds = evaluations["seed"].nunique()
    n_runs = evaluations.groupby(["optimizer", "seed"]).ngroups
    started = sum(r["key"]["seed"] in set(evaluations["seed"]) for r in runs)  # runs begun on this table's seeds
    first, last = int(evaluations["seed"].min()), int(evaluations["seed"].max())
    lines = [f"## {scenario}: {seeds} seeds x {budget} simulations"
             + (f", held-out seeds {first}-{last}" if heldout else ""), ""]
    if heldout:
        lines += [f"The same comparison on seeds that no A/B of BO's defaults used (`{root.as_posix()}`), every "
                  "optimizer with its defaults.", ""]
    if n_runs < started:
        lines += [f"**Partial: {n_runs} runs finished of {started} started; the table below is what is done.** "
                  f"Runs per optimizer: " + ", ".join(f"{o} {int(r.runs)}" for o, r in summary.iterrows()) + ".", ""]
    lines += table_lines(evaluations, scenario)
    for more in tables[1:]:
        s = more.groupby("optimizer", sort=False)["seed"].nunique()
        lines += ["", (f"The optimizers run on more seeds ({', '.join(s.index)}), on the {s.iloc[0]} seeds all of "
                       "them finished:" if len(s) > 1 else f"{s.index[0]} alone, on all its {s.iloc[0]} seeds:"),
                  ""] + table_lines(more, scenario)
    shown = pd.concat(tables).groupby("optimizer")["seed"].nunique()
    outside = every.groupby("optimizer", sort=False)["seed"].nunique() - shown
    if outside.sum():
        lines += ["", "Finished runs in no table: " + ", ".join(f"{o} {n}" for o, n in outside.items() if n) + "."]
    objective = objective_of(runs[0]["run"])
    lines += [""] + reach_lines(evaluations, best_known(objective), root.name, objective)
    peers = versions(runs)
    if peers:
        lines += ["Peer versions (recorded in each run's `result.json`): "
                  + ", ".join(f"{k} {v}" for k, v in peers.items()) + ".", ""]
    bo = summary.loc["bo"] if "bo" in summary.index else None
    lines += ["What holds and what does not:", ""] if bo is not None else []
    for name, r in summary.iterrows():
        if bo is None or name == "bo":
            continue
        better = bo["median"] < r["median"]
        significant = r.wilcoxon_p < 0.05
        lines.append(f"- BO vs {name}: BO's median best is {'lower' if better else 'not lower'} "
                     f"({bo['median']:.1f} vs {r['median']:.1f}); {name}'s mean is {abs(r.mean_vs_bo_pct):.1f}% "
                     f"{'above' if r.mean_vs_bo_pct > 0 else 'below'} BO's (BO {'better' if r.mean_vs_bo_pct > 0 else 'worse'} "
                     f"by the paper's measure); the paired difference is "
                     f"{'' if significant else 'not '}significant at 5% (Wilcoxon p = {r.wilcoxon_p:.2g}).")
    paper = PAPER.get(scenario, {})
    table = evaluations  # the paper's comparison on the most seeds that BO and the paper's GA share
    for more in tables[1:]:
        if {"bo", "ga-paper"} <= set(more["optimizer"]):
            table = more
    summary = summarize(table).set_index("optimizer")
    bo = summary.loc["bo"] if "bo" in summary.index else None
    if bo is not None and paper:
        pb = paper["bo"]
        lines.append(f"- The paper's BO (30 seeds): {pb[0]:.2f} +- {pb[1]:.2f}; ours ({int(bo.runs)} seeds): "
                     f"{bo['mean']:.2f} +- {bo['std']:.2f}.")
        lines += committed_lines(scenario, table[table.optimizer == "bo"].groupby("seed")["y"].min(), budget)
        if "ga-paper" in summary.index:
            g, pg = summary.loc["ga-paper"], paper["ga"]
            claim = 100 * (pg[0] - pb[0]) / pb[0]
            if "ga" in summary.index:
                lines.append(f"- The paper's claim, BO {claim:.2f}% better than its GA on the mean: with the paper's "
                             f"GA configuration we measure {g.mean_vs_bo_pct:+.2f}%; against the fair real-coded GA "
                             f"{summary.loc['ga'].mean_vs_bo_pct:+.2f}%.")
    for inv in experiment.invocations:  # runs recomputed after a fix: the record says why
        if inv.get("log", "").startswith("rerun-") and inv.get("runs"):
            names = sorted({k["optimizer"] for k in inv["runs"]})
            lines += ["", f"{len(inv['runs'])} {', '.join(names)} runs of this table were recomputed with the current "
                      f"code: {inv['note']}."]
    old_bo = [r for r in runs if r["key"]["optimizer"] == "bo" and "deduplicate" not in r["run"]]
    if old_bo:
        lines += ["", f"Provenance: {len(old_bo)} BO runs of this table were computed before BO's guard against "
                  "repeating an evaluated decision and the GP's lengthscale floor were added (their `run.json` "
                  "has no `deduplicate`); rerunning them with the current code gives slightly different numbers."]
    lines += wall_lines(experiment.invocations, tables, every["seconds"].sum())
    histories = {o: [g for _, g in frame.groupby("seed")] for o, frame in evaluations.groupby("optimizer", sort=False)}
    figure = save_convergence(histories, f"{scenario}: {seeds} {'held-out ' if heldout else ''}seeds, {budget} "
                              "simulations each" + ("" if n_runs == started else " (partial)"),
                              f"{scenario}{'_heldout' if heldout else ''}_convergence.png")
    lines += [f"![{scenario} convergence](results/{figure.name})", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    import matplotlib

    matplotlib.use("Agg")
    print("# Results: BO against GA, random search and the peers (TPE, Optuna's GP, CMA-ES, Ax, HEBO, SMAC); "
          "uncertainty under a storm ensemble\n")
    print("Regenerate everything with `make results` (it runs `stormbo compare` for each scenario, then "
          "`stormbo uq --out results/uq`, then "
          "`benchmarks/control.py`, `python -m stormbo.experiments.risk theta` and `gamma`, then "
          "`python benchmarks/results.py results/gamma results/epsilon results/heldout/gamma results/heldout/epsilon results/uq results/control results/risk "
          "> docs/results.md`). "
          "Every number and every sentence below is computed from the runs. The performance is the best "
          "simulated decision of each run after its budget (lower is better); 'mean vs BO' is the paper's "
          "measure, 100 (mean - mean_BO) / mean_BO; the p-value is the paired two-sided Wilcoxon "
          "signed-rank test over seeds. ga is the fair real-coded GA, ga-paper the paper's configuration "
          "(see `stormbo/optim/ga.py` for its documented defects). Each table compares its rows on the seeds "
          "they all finished; rows run on more seeds get a table of their own.\n")
    for root in (Path(p) for p in sys.argv[1:]):
        if not (root / "uq.json").exists() and not (root / "runs.json").exists():
            continue  # an experiment not made yet (e.g. results/heldout/epsilon)
        if (root / "uq.json").exists():
            print(uq_section(root))
        elif (root / "truth.csv").exists():
            print(risk_section(root))
        elif "policy" in read(root).frame.columns:
            print(control_section(root))
        else:
            print(section(root))
