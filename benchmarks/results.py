"""Render docs/results.md from comparison directories (``make results`` runs it all).

    python benchmarks/results.py results/gamma results/epsilon results/uq results/control results/risk > docs/results.md

Every statement in the output is computed from the runs: the tables, the paper's numbers
beside ours, which of the paper's claims hold, and the wall time of each table (from the
``compare`` log lines ``RUNS simulated ...; S s``, summed over invocations, and the runs'
own seconds). Figures are copied to ``docs/results/``.
"""

import json
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from stormbo.experiments import summarize
from stormbo.optim import OPTIMIZERS

PAPER = {  # Table 1 of the paper: mean and std of the best after 30 simulations, 30 seeds
    "gamma": {"bo": (1875.89, 961.12), "ga": (3070.28, 2063.03)},
    "epsilon": {"bo": (1008.35, 573.83), "ga": (2619.65, 1351.98)},
}
DOCS = Path(__file__).resolve().parents[1] / "docs"
COMMITTED = Path(__file__).resolve().parents[1] / "results" / "paper" / "committed_runs.csv"  # paper_runs.py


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


def wall_time(root: Path, name: str = "compare.log") -> tuple[float, int]:
    """Seconds of the ``stormbo compare`` invocations logged in ``root/NAME``, and the
    number of runs they simulated."""
    log = root / name
    if not log.exists():
        return float("nan"), 0
    found = re.findall(r"(\d+) runs simulated, \d+ read back from .*?; ([0-9.]+) s", log.read_text())
    return sum(float(s) for _, s in found), sum(int(n) for n, _ in found)


def finished_runs(root: Path) -> tuple[pd.DataFrame, list[tuple[str, int]]]:
    """The tidy evaluations of the finished runs in ``root/runs`` (a table still being
    computed shows what is done), and the ``(optimizer, seed)`` of every run started."""
    frames, started = [], []
    for run in sorted((root / "runs").iterdir()):
        optimizer, seed = run.name.rsplit("-", 1)
        started.append((optimizer, int(seed)))
        if not (run / "result.json").exists():
            continue
        history = pd.read_csv(run / "history.csv")
        history.insert(0, "seed", int(seed))
        history.insert(0, "optimizer", optimizer)
        frames.append(history)
    frame = pd.concat(frames, ignore_index=True)
    order = {name: k for k, name in enumerate(OPTIMIZERS)}  # the registry's order: bo first
    frame = frame.sort_values(["optimizer", "seed", "evaluation"], key=lambda c: c.map(order) if c.name == "optimizer" else c)
    return frame.reset_index(drop=True), started


def best_known(root: Path) -> dict:
    """The lowest evaluation of any finished or unfinished run under ``root/runs*/`` (the
    table's runs and the older ones kept beside it, e.g. ``runs-bo-ml``): its value and where."""
    best = {"y": np.inf}
    for log in sorted(root.glob("runs*/*/evaluations.csv")):
        frame = pd.read_csv(log, usecols=["evaluation", "y"])
        if len(frame) and frame["y"].min() < best["y"]:
            k = frame["y"].idxmin()
            optimizer, seed = log.parent.name.rsplit("-", 1)
            best = {"y": float(frame.loc[k, "y"]), "optimizer": optimizer, "seed": int(seed),
                    "evaluation": int(frame.loc[k, "evaluation"]), "where": f"{log.parent.parent.name}/{log.parent.name}"}
    return best


def reach(evaluations: pd.DataFrame, factor: float = 2.0, known: dict | None = None) -> tuple[pd.DataFrame, dict]:
    r"""The tail and the speed of each optimizer against the best value known for the table.

    The best known value is the lowest evaluation of any run of the table (its optimizer,
    seed and evaluation are returned). For each optimizer: ``share``, the share of seeds
    whose best after the budget is within ``factor`` times it, and ``to_reach``, the median
    over seeds of the first evaluation at which the run's best is within it, a run that
    never gets there counted as ``budget + 1`` (censored: ``censored`` says how many).
    """
    budget = int(evaluations["evaluation"].max())
    at = evaluations.loc[evaluations["y"].idxmin()]
    best = {"y": float(at["y"]), "optimizer": at["optimizer"], "seed": int(at["seed"]),
            "evaluation": int(at["evaluation"]), "where": "runs"}
    if known is not None and known["y"] < best["y"]:
        best = known
    target = factor * best["y"]
    rows = []
    for optimizer, group in evaluations.groupby("optimizer", sort=False):
        first = group[group["y"] <= target].groupby("seed")["evaluation"].min()
        seeds = group["seed"].unique()
        first = first.reindex(seeds, fill_value=budget + 1)
        rows.append({"optimizer": optimizer, "runs": len(seeds), "share": float((first <= budget).mean()),
                     "to_reach": float(np.median(first)), "censored": int((first > budget).sum())})
    return pd.DataFrame(rows).set_index("optimizer"), best


def versions(root: Path) -> dict[str, str]:
    """The peer packages' versions recorded in the runs' ``result.json`` (``info``)."""
    found = {}
    for result in sorted((root / "runs").glob("*/result.json")):
        info = json.loads(result.read_text()).get("info", {})
        if "package" in info:
            found.setdefault(info["package"], set()).add(info["version"])
    return {package: ", ".join(sorted(v)) for package, v in found.items()}


def reach_lines(evaluations: pd.DataFrame, factor: float = 2.0, known: dict | None = None) -> list[str]:
    table, best = reach(evaluations, factor, known)
    budget = int(evaluations["evaluation"].max())
    lines = [f"The tail and the speed: the best value known for this scenario is {best['y']:.2f} ({best['optimizer']} "
             f"seed {best['seed']}, evaluation {best['evaluation']}, `{best['where']}/`: the lowest evaluation of "
             f"every run kept under this table's directory). 'within {factor:g}x' "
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


def split_seeds(evaluations: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    """The table of every optimizer, and that of the optimizers run on more seeds.

    When some optimizers were run on more seeds than the others (epsilon: 30 seeds for BO,
    the paper's GA and the strongest peer, 10 for every optimizer), the table of every
    optimizer keeps the seeds below the median number of seeds per optimizer, and the
    optimizers run on more seeds get a table of their own over all of theirs (None if none).
    """
    counts = evaluations.groupby("optimizer")["seed"].nunique()
    k = int(np.median(counts))
    wide = counts.index[counts > k]
    if not len(wide):
        return evaluations, None
    return (evaluations[evaluations["seed"] < k].reset_index(drop=True),
            evaluations[evaluations["optimizer"].isin(wide)].reset_index(drop=True))


def section(root: Path) -> str:
    every, begun = finished_runs(root)
    scenario = root.name
    budget = int(every["evaluation"].max())
    evaluations, longer = split_seeds(every)
    summary = summarize(evaluations).set_index("optimizer")
    seeds = evaluations["seed"].nunique()
    runs = evaluations.groupby(["optimizer", "seed"]).ngroups
    started = sum(seed <= evaluations["seed"].max() for _, seed in begun)  # runs begun on this table's seeds
    lines = [f"## {scenario}: {seeds} seeds x {budget} simulations", ""]
    if runs < started:
        lines += [f"**Partial: {runs} runs finished of {started} started; the table below is what is done.** "
                  f"Runs per optimizer: " + ", ".join(f"{o} {int(r.runs)}" for o, r in summary.iterrows()) + ".", ""]
    lines += table_lines(evaluations, scenario)
    if longer is not None:
        s = longer.groupby("optimizer")["seed"].nunique()
        lines += ["", f"The optimizers run on more seeds ({', '.join(s.index)}; up to {s.max()} seeds, every seed "
                  "each of them finished):", ""] + table_lines(longer, scenario)
    lines += [""] + reach_lines(evaluations, known=best_known(root))
    peers = versions(root)
    if peers:
        lines += ["Peer versions (recorded in each run's `result.json`): "
                  + ", ".join(f"{k} {v}" for k, v in peers.items()) + ".", ""]
    lines += ["What holds and what does not:", ""]
    bo = summary.loc["bo"] if "bo" in summary.index else None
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
    if longer is not None and "bo" in set(longer["optimizer"]):  # the paper's comparison on the most seeds
        table, summary = longer, summarize(longer).set_index("optimizer")
        bo = summary.loc["bo"]
    else:
        table = evaluations
    if bo is not None and paper:
        pb = paper["bo"]
        lines.append(f"- The paper's BO (30 seeds): {pb[0]:.2f} +- {pb[1]:.2f}; ours ({int(bo.runs)} seeds): "
                     f"{bo['mean']:.2f} +- {bo['std']:.2f}.")
        final = table[table.optimizer == "bo"].groupby("seed")["best_so_far"].last()
        lines += committed_lines(scenario, final, budget)
        if "ga-paper" in summary.index:
            g, pg = summary.loc["ga-paper"], paper["ga"]
            claim = 100 * (pg[0] - pb[0]) / pb[0]
            lines.append(f"- The paper's claim, BO {claim:.2f}% better than its GA on the mean: with the paper's GA "
                         f"configuration we measure {g.mean_vs_bo_pct:+.2f}%; against the fair real-coded GA "
                         f"{summary.loc['ga'].mean_vs_bo_pct:+.2f}%." if "ga" in summary.index else "")
    wall, logged = wall_time(root)
    task = every.groupby(["optimizer", "seed"])["seconds"].sum().sum()
    old_bo = [r for r in (root / "runs").glob("bo-*/run.json") if "deduplicate" not in json.loads(r.read_text())]
    for log in sorted(root.glob("rerun-*.log")):  # runs recomputed after a fix: its first line says which
        rerun, rerun_runs = wall_time(root, log.name)
        why = log.read_text().splitlines()[0].lstrip("# ")
        lines += ["", f"{rerun_runs} {log.stem[len('rerun-'):]} runs of this table were recomputed with the current "
                  f"code (`{log.name}`: {rerun / 60:.1f} min): {why}. The wall time below is that of the original "
                  "invocations, which simulated every run of the table once."]
    if old_bo:
        lines += ["", f"Provenance: {len(old_bo)} BO runs of this table were computed before BO's guard against "
                  "repeating an evaluated decision and the GP's lengthscale floor were added (their `run.json` "
                  "has no `deduplicate`); rerunning them with the current code gives slightly different numbers."]
    when = f"{wall / 60:.1f} min" if np.isfinite(wall) else "not finished yet"
    if np.isfinite(wall) and logged < runs:
        when += (f" for the {logged} runs its logged invocations simulated (the other {runs - logged} were "
                 "computed by an interrupted invocation whose log line is missing)")
    lines += ["", f"Wall time of this table on this machine: {when} "
              f"(simulation time inside the runs: {task / 60:.1f} min of worker time, i.e. about "
              f"{task / 120:.1f} min of wall time on 2 workers).", ""]
    histories = {o: [g for _, g in frame.groupby("seed")] for o, frame in evaluations.groupby("optimizer", sort=False)}
    figure = save_convergence(histories, f"{scenario}: {seeds} seeds, {budget} simulations each"
                              + ("" if runs == started else " (partial)"), f"{scenario}_convergence.png")
    lines += [f"![{scenario} convergence](results/{figure.name})", ""]
    return "\n".join(lines)


def save_convergence(histories: dict, title: str, name: str, references: tuple[float, ...] = ()) -> Path:
    """``plot_convergence`` of ``histories`` written to ``docs/results/NAME``, with each
    positive reference value as a dotted line; returns the file's path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from stormbo.plotting import plot_convergence

    fig = plot_convergence(histories, title=title)
    for value in references:
        if value > 0:
            fig.axes[0].axhline(value, color="grey", linestyle=":", linewidth=1)
    figure = DOCS / "results" / name
    figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(figure, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return figure


def uq_section(root: Path) -> str:
    """The storm-ensemble experiment of ``stormbo uq --out ROOT``: its metrics against the
    targets of the UQ issue, where each sampling covers the grid, and the recommendation."""
    from stormbo.experiments.uq import read_uq

    result = read_uq(root)
    m = result.metrics.set_index(["model", "sampling"])
    ms = result.metrics_sampled.set_index(["model", "sampling"])
    n_valves, n_storms = result.outcomes.shape
    n_bo, n_uniform = len(result.samples["bo"]), len(result.samples["uniform"])
    lines = [f"## Uncertainty: UncertainTheta, {n_valves} openings x {n_storms} storms, "
             f"{n_bo} BO and {n_uniform} uniform evaluations", "",
             "| model | sampling | std_error | coverage95 | std_error where sampled | coverage95 where sampled "
             "| openings sampled |", "|---|---|---:|---:|---:|---:|---:|"]
    for (model, sampling), r in m.iterrows():
        rs = ms.loc[(model, sampling)] if (model, sampling) in ms.index else None
        extra = (f"{rs.std_error:.3f} | {rs.coverage95:.3f} | {int(rs.n_valves)}" if rs is not None else " | | ")
        lines.append(f"| {model} | {sampling} | {r.std_error:.3f} | {r.coverage95:.3f} | {extra} |")
    lines += ["", "Against the targets (MLH-GP's std_error at most half the GP's, coverage95 in 0.85-0.99):", ""]
    for sampling in ("uniform", "bo"):
        for label, table in (("over the whole grid", m), ("over the openings the samples cover", ms)):
            if ("mlhgp", sampling) not in table.index:
                continue
            mlh, gp = table.loc[("mlhgp", sampling)], table.loc[("gp", sampling)]
            ratio = mlh.std_error / gp.std_error
            ok = ratio <= 0.5 and 0.85 <= mlh.coverage95 <= 0.99
            lines.append(f"- {sampling} sampling, {label}: MLH-GP / GP std_error = {mlh.std_error:.3f} / "
                         f"{gp.std_error:.3f} = {ratio:.2f}, MLH-GP coverage95 {mlh.coverage95:.3f}: "
                         f"{'met' if ok else 'not met'}.")
    below = int((result.samples["bo"]["valve"] < 0.1).sum())
    lines += [f"- BO placed {below} of its {n_bo} evaluations below an opening of 0.1, where the empirical std "
              f"is largest (up to {result.noise['std_max']:.3f}); no model learns the noise where it has no "
              "samples, which is what the whole-grid figures of BO sampling measure.", "",
              "Risk-aware recommendation (empirical):", "", result.recommendation.text, "",
              "Wall time: " + ", ".join(f"{k} {v / 60:.1f} min" for k, v in result.seconds.items())
              + f" (total {sum(result.seconds.values()) / 60:.1f} min; the empirical grid is cached once computed).",
              ""]
    figure = DOCS / "results" / "uq_fig6.png"
    figure.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(root / "fig6.png", figure)
    lines += [f"![Fig. 6](results/{figure.name})", ""]
    return "\n".join(lines)


#: Closed-loop references: what each scenario's published controllers score (see control_section).
THETA_TUTORIAL = 1125.8162370076388  # pystorms' theta tutorial rule, recomputed by tests/control/test_depth_rule.py


def best_per_seed(root: Path, scenario: str, policy: str, budget: int) -> pd.Series:
    """The best of each seed's first ``budget`` simulations of one (scenario, policy), BO runs."""
    frame = pd.read_csv(root / scenario / policy / "evaluations.csv")
    frame = frame[(frame["optimizer"] == "bo") & (frame["evaluation"] <= budget)]
    return frame.groupby("seed")["y"].min()


def control_section(root: Path) -> str:
    """The closed-loop experiment of ``benchmarks/control.py --out ROOT``: each policy tuned by
    BO against static BO, at each budget, with the published controllers beside them."""
    from scipy.stats import wilcoxon

    import stormbo.control

    summary = pd.read_csv(root / "summary.csv")
    tuned = json.loads((Path(stormbo.control.__file__).parent / "epsilon_tuned.json").read_text())
    references = {
        "theta": [("pystorms' rule-based controller of its theta tutorial (opening 0.5 above 0.5 ft, closed "
                   "below, every routing step)", THETA_TUTORIAL)],
        "epsilon": [("the pystorms authors' constant-flow at their tuned heads (2025-02-20, ~450-570 simulations "
                     "of tuning)", tuned["constant-flow"]["2025-02-20"]["reported"]["1.00"]),
                    ("their constant-flow at the earlier heads x 0.99 (an every-step variant of the rule)",
                     tuned["constant-flow"]["2025-01-29"]["reported"]["0.99"]),
                    ("their equal-filling x 0.99", tuned["equal-filling"]["2025-01-29"]["reported"]["0.99"])],
    }
    lines = ["## Closed-loop control: BO tuning policies against static BO", "",
             "`python benchmarks/control.py --out results/control` (resumable). Each policy's parameters are "
             "tuned by BO (its default) over seeds; the value at a budget is the best of each run's first "
             "simulations (BO with q = 1 and a 5-point Sobol design is the same run at every budget). "
             "p: paired two-sided Wilcoxon signed-rank test against static BO at the same budget and seeds.", ""]
    for scenario, group in summary.groupby("scenario", sort=False):
        budgets = sorted(group["budget"].unique())
        lines += [f"### {scenario}", "", "| policy | budget | runs | median | mean | std | p vs static |",
                  "|---|---:|---:|---:|---:|---:|---:|"]
        for _, r in group.sort_values(["budget"], kind="stable").iterrows():
            p = ""
            if r.policy != "static" and (root / scenario / "static").exists():
                a, b = best_per_seed(root, scenario, r.policy, r.budget), best_per_seed(root, scenario, "static", r.budget)
                common = a.index.intersection(b.index)
                if len(common) >= 5 and not np.allclose(a[common], b[common]):
                    p = f"{wilcoxon(a[common], b[common]).pvalue:.2g}"
            lines.append(f"| {r.policy} | {r.budget} | {r.runs} | {r['median']:.2f} | {r['mean']:.2f} | "
                         f"{r['std']:.2f} | {p} |")
        lines.append("")
        for b in budgets:
            at = group[group["budget"] == b].sort_values("median")
            lines.append(f"- {b} simulations: lowest median {at.iloc[0].policy} ({at.iloc[0]['median']:.2f}), "
                         + ", ".join(f"{r.policy} {r['median']:.2f}" for _, r in at.iloc[1:].iterrows()) + ".")
        for label, value in references.get(scenario, []):
            rows = group[group["budget"] == budgets[-1]]
            beat = ", ".join(f"{r.policy} {'beats' if r['median'] < value else 'does not beat'} it"
                             for _, r in rows.iterrows())
            lines.append(f"- Reference: {label}: {value:.2f}. At {budgets[-1]} simulations (median): {beat}.")
        lines += ["", control_figure(root, scenario, list(group["policy"].unique()),
                                     [value for _, value in references.get(scenario, [])]), ""]
    return "\n".join(lines)


def control_figure(root: Path, scenario: str, policies: list[str], references: list[float]) -> str:
    """Each policy's BO convergence (median and IQR over its seeds) on one scenario, against
    static BO and the published controllers' values; written to docs/results/, returns its link."""
    histories = {}
    for policy in policies:
        frame = pd.read_csv(root / scenario / policy / "evaluations.csv")
        histories[policy] = [g for _, g in frame[frame["optimizer"] == "bo"].groupby("seed")]
    figure = save_convergence(histories, f"{scenario}: policies tuned by BO against static BO",
                              f"control_{scenario}.png", tuple(references))
    return f"![{scenario}: closed-loop convergence (dotted: the published controllers' positive values)](results/{figure.name})"


def risk_section(root: Path) -> str:
    """The risk-aware experiment of ``python -m stormbo.experiments.risk --out ROOT``: each scenario's table."""
    lines = ["## Risk-aware decisions over a storm ensemble", "",
             "`python -m stormbo.experiments.risk theta` / `gamma` (resumable): each approach's recommended decision "
             "simulated under every storm of the ensemble (`evaluate_storms`), its empirical CVaR_0.9 and the "
             "storms under which it meets the objective.", ""]
    for summary in sorted(root.glob("*/summary.md")):
        text = summary.read_text().strip().splitlines()
        lines += ["### " + text[0].lstrip("# ")] + text[1:] + [""]
        figure = DOCS / "results" / f"risk_{summary.parent.name}.png"
        if figure.exists():
            lines += [f"![the risk over the decisions, {summary.parent.name}](results/{figure.name})", ""]
    return "\n".join(lines)


def main() -> None:
    roots = [Path(p) for p in sys.argv[1:]]
    print("# Results: BO against GA, random search and the peers (TPE, Optuna's GP, CMA-ES, Ax, HEBO, SMAC); "
          "uncertainty under a storm ensemble\n")
    print("Regenerate everything with `make results` (it runs `stormbo compare` for each scenario, then "
          "`stormbo uq --out results/uq`, then "
          "`benchmarks/control.py`, `python -m stormbo.experiments.risk theta` and `gamma`, then "
          "`python benchmarks/results.py results/gamma results/epsilon results/uq results/control results/risk "
          "> docs/results.md`). "
          "Every number and every sentence below is computed from the runs. The performance is the best "
          "simulated decision of each run after its budget (lower is better); 'mean vs BO' is the paper's "
          "measure, 100 (mean - mean_BO) / mean_BO; the p-value is the paired two-sided Wilcoxon "
          "signed-rank test over seeds. ga is the fair real-coded GA, ga-paper the paper's configuration "
          "(see `stormbo/optim/ga.py` for its documented defects).\n")
    for root in roots:
        if (root / "uq.json").exists():
            print(uq_section(root))
        elif any(root.glob("*/truth.json")) or any(root.glob("*/*/truth.json")):
            print(risk_section(root))
        elif (root / "summary.csv").exists() and "policy" in pd.read_csv(root / "summary.csv", nrows=0).columns:
            print(control_section(root))
        else:
            print(section(root))


if __name__ == "__main__":
    main()
