"""The sections of docs/results.md beyond the comparisons (``benchmarks/results.py`` renders them):
the storm-ensemble experiment, the closed-loop tables and the risk tables, each with its figure,
from the committed experiments only."""

import json
from pathlib import Path

import numpy as np
import pandas as pd

from stormbo.experiments.risk import read_theta_grid, risk_figure, risk_table, sims_to_reach
from stormbo.experiments.store import read

REPO = Path(__file__).resolve().parents[1]
DOCS, RESULTS = REPO / "docs", REPO / "results"


def tiers(frame: pd.DataFrame, label: str) -> list[pd.DataFrame]:
    r"""The tables of ``frame`` whose rows (``label``) compare on common seeds only.

    The first table holds every row on the seeds all of them have; the rows with more seeds
    than those get the next table, on the seeds all of them have, and so on.
    """
    seeds = frame.groupby(label, sort=False)["seed"].agg(frozenset)
    rows, out = list(seeds.index), []
    while rows:
        common = frozenset.intersection(*(seeds[r] for r in rows))
        if not common:
            break
        out.append(frame[frame[label].isin(rows) & frame["seed"].isin(common)].reset_index(drop=True))
        rows = [r for r in rows if seeds[r] > common]
    return out


def save_convergence(histories: dict, title: str, name: str, references: tuple[float, ...] = ()) -> Path:
    """``plot_convergence`` of ``histories`` written to ``docs/results/NAME``, with each
    positive reference value as a dotted line; returns the file's path."""
    from stormbo.plotting import plot_convergence

    fig = plot_convergence(histories, title=title)
    for value in references:
        if value > 0:
            fig.axes[0].axhline(value, color="grey", linestyle=":", linewidth=1)
    return save(fig, name, bbox_inches="tight")


def save(fig, name: str, **options) -> Path:
    """A figure written to ``docs/results/NAME`` (120 dpi) and closed; returns its path."""
    import matplotlib.pyplot as plt

    figure = DOCS / "results" / name
    figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(figure, dpi=120, **options)
    plt.close(fig)
    return figure




def uq_section(root: Path) -> str:
    """The storm-ensemble experiment of ``stormbo uq --out ROOT``: its metrics against the
    targets of the UQ issue, where each sampling covers the grid, and the recommendation."""
    from stormbo.experiments.uq import read_uq
    from stormbo.experiments.uq.figure import plot_uq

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
              "Wall time (the stages of the invocation that wrote these tables, recorded in `uq.json`): "
              + ", ".join(f"{k} {v / 60:.1f} min" for k, v in result.seconds.items())
              + f" (total {sum(result.seconds.values()) / 60:.1f} min; the empirical grid is cached once computed).",
              ""]
    figure = save(plot_uq(result), "uq_fig6.png", bbox_inches="tight")
    lines += [f"![Fig. 6](results/{figure.name})", ""]
    return "\n".join(lines)


#: Closed-loop references: what each scenario's published controllers score (see control_section).
THETA_TUTORIAL = 1125.8162370076388  # pystorms' theta tutorial rule, recomputed by tests/control/test_depth_rule.py


def at_budgets(frame: pd.DataFrame, policies: list[str], budgets: list[int]) -> pd.DataFrame:
    """One row per budget and policy: the best of each seed's first ``budget`` simulations,
    over the seeds of ``frame``; ``best``: those values by seed."""
    rows = []
    for b in budgets:
        for policy in policies:
            runs = frame[(frame.policy == policy) & (frame.evaluation <= b)]
            if runs.groupby("seed")["evaluation"].max().min() < b:
                raise ValueError(f"{policy}: a run has fewer than {b} evaluations")
            best = runs.groupby("seed")["y"].min()
            rows.append({"policy": policy, "budget": b, "runs": len(best), "median": float(np.median(best)),
                         "mean": float(best.mean()), "std": float(best.std(ddof=1)) if len(best) > 1 else np.nan,
                         "best": best})
    return pd.DataFrame(rows)


def control_rows(table: pd.DataFrame) -> list[str]:
    from scipy.stats import wilcoxon

    lines = ["| policy | budget | runs | median | mean | std | p vs static |", "|---|---:|---:|---:|---:|---:|---:|"]
    for r in table.itertuples():
        p = ""
        static = table[(table.policy == "static") & (table.budget == r.budget)]
        if r.policy != "static" and len(static):
            a, b = r.best, static.iloc[0]["best"]
            if len(a) >= 5 and not np.allclose(a, b):
                p = f"{wilcoxon(a, b).pvalue:.2g}"
        lines.append(f"| {r.policy} | {r.budget} | {r.runs} | {r.median:.2f} | {r.mean:.2f} | {r.std:.2f} | {p} |")
    return lines


def control_section(root: Path) -> str:
    """The closed-loop experiment of ``benchmarks/control.py --out ROOT``: each policy tuned by
    BO against static BO, at each budget, with the published controllers beside them."""
    import stormbo.control

    experiment = read(root)
    plan: dict = {}  # {scenario: {"policies": [...], "budgets": [...]}}, the latest invocation's last
    for inv in experiment.invocations:
        plan.update(inv.get("experiments") or {})
    done = {(r["key"]["problem"], r["key"]["policy"], r["key"]["seed"]) for r in experiment.runs
            if r["result"] is not None and r["key"]["optimizer"] == "bo"}
    frame = experiment.frame[experiment.frame.optimizer == "bo"]
    frame = frame[[k in done for k in zip(frame.problem, frame.policy, frame.seed)]]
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
    for scenario, spec in plan.items():
        policies, budgets = spec["policies"], spec["budgets"]
        runs = frame[(frame.problem == scenario) & frame.policy.isin(policies)]
        tables = tiers(runs, "policy")
        group = at_budgets(tables[0], [p for p in policies if p in set(tables[0].policy)], budgets)
        lines += [f"### {scenario}", ""] + control_rows(group)
        for more in tables[1:]:
            s = more.groupby("policy", sort=False)["seed"].nunique()
            lines += ["", (f"The policies run on more seeds ({', '.join(s.index)}), on the {s.iloc[0]} seeds all "
                           "of them finished:" if len(s) > 1 else f"{s.index[0]} alone, on all its {s.iloc[0]} seeds:"),
                      ""]
            lines += control_rows(at_budgets(more, [p for p in policies if p in s.index], budgets))
        lines.append("")
        for b in budgets:
            at = group[group["budget"] == b].sort_values("median", kind="stable")
            lines.append(f"- {b} simulations: lowest median {at.iloc[0].policy} ({at.iloc[0]['median']:.2f}), "
                         + ", ".join(f"{r.policy} {r['median']:.2f}" for _, r in at.iloc[1:].iterrows()) + ".")
        for label, value in references.get(scenario, []):
            rows = group[group["budget"] == budgets[-1]]
            beat = ", ".join(f"{r.policy} {'beats' if r['median'] < value else 'does not beat'} it"
                             for _, r in rows.iterrows())
            lines.append(f"- Reference: {label}: {value:.2f}. At {budgets[-1]} simulations (median): {beat}.")
        histories = {p: [g for _, g in runs[runs.policy == p].assign(best_so_far=lambda f: f.groupby("seed")["y"]
                                                                       .cummin()).groupby("seed")] for p in policies}
        figure = save_convergence(histories, f"{scenario}: policies tuned by BO against static BO",
                                  f"control_{scenario}.png", tuple(v for _, v in references.get(scenario, [])))
        lines += ["", f"![{scenario}: closed-loop convergence (dotted: the published controllers' positive values)]"
                  f"(results/{figure.name})", ""]
    return "\n".join(lines)


def markdown(table: pd.DataFrame) -> str:
    """A DataFrame as a Markdown table (no tabulate needed)."""
    cols = [table.index.name or ""] + [str(c) for c in table.columns]
    cell = lambda v: f"{v:.6g}" if isinstance(v, (float, np.floating)) else str(v)
    rows = [[str(i)] + [cell(v) for v in r] for i, r in zip(table.index, table.itertuples(index=False))]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)] + ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def risk_section(root: Path) -> str:
    """The risk-aware experiment of ``python -m stormbo.experiments.risk``: each scenario's tables, on common seeds."""
    from stormbo.acquisition.risk import empirical_risk

    experiment, truth = read(root), pd.read_csv(root / "truth.csv")
    lines = ["## Risk-aware decisions over a storm ensemble", "",
             "`python -m stormbo.experiments.risk theta` / `gamma` (resumable): each approach's recommended decision "
             "simulated under every storm of the ensemble (`evaluate_storms`), its empirical CVaR_0.9 and the "
             "storms under which it meets the objective.", ""]
    for problem in sorted(truth["problem"].unique()):
        scenario, rows = problem.removeprefix("uncertain-"), truth[truth.problem == problem].copy()
        theta = scenario == "theta"
        lines += [f"### {scenario}: empirical CVaR_0.9 of the recommended decision over every storm", ""]
        if theta:
            grid, outcomes = read_theta_grid(RESULTS / "uq")
            cvar = empirical_risk(outcomes)
            best = float(cvar.min())
            rows["within_1pct"] = rows["cvar"] / best - 1.0 <= 0.01
            rows["meets_95pct"] = rows["storms_met"] >= 0.95 * rows["n_storms"]
            rows["sims_to_reach"] = sims_to_reach(experiment.frame[experiment.frame.problem == problem], rows, grid,
                                                  outcomes)
            lines += [f"Grid (results/uq, {len(grid)} openings): best CVaR_0.9 {best:.6f} at "
                      f"{', '.join(f'{v:.2f}' for v in grid[cvar <= best + 1e-12])}.", ""]
        for k, table in enumerate(tiers(rows, "approach")):
            if k:
                s = table.groupby("approach", sort=False)["seed"].nunique()
                lines += ["", f"The approaches run on more seeds ({', '.join(f'`{a}`' for a in sorted(s.index))}), "
                          f"on the {s.iloc[0]} seeds all of them finished:", ""]
            lines.append(markdown(risk_table(table, theta)))
        lines += ["", "*risk_bo_lower*: the seeds (of those both ran) where risk-bo's decision has the lower "
                  "empirical CVaR_0.9; *p_vs_risk_bo*: the paired two-sided Wilcoxon signed-rank test over them."]
        if rows["approach"].str.endswith(", no verification").any():
            lines += ["", "*no verification*: risk-bo's runs before its last `budget // 10` simulations verified the "
                      "incumbent (approach `..., no verification` in `results/risk/`); the verified runs resume them "
                      "at that point."]
        lines.append("")
        if theta:
            figure = save(risk_figure(experiment.frame[(experiment.frame.problem == problem)
                                                       & (experiment.frame.approach == "risk-bo")], grid, outcomes),
                          "risk_theta.png")
            lines += [f"![the risk over the decisions, {scenario}](results/{figure.name})", ""]
    return "\n".join(lines)
