"""Risk-aware BO against the other ways to a robust decision (issue 15), resumable.

    nice -n 19 python -m stormbo.experiments.risk theta --seeds 0-9 [--approaches risk-bo,risk-bo-random,...]
    nice -n 19 python -m stormbo.experiments.risk gamma --seeds 0-9

Each (approach, seed) is one run in ``results/risk/<scenario>/<approach>-<seed>/`` (the
optimizer's own files, resumed if killed) plus ``truth.json``: the recommended decision
simulated under every storm (``evaluate_storms``) and its empirical risk. A run whose
``truth.json`` exists is skipped, so the script can be killed and started again.
``results/risk/<scenario>/summary.csv`` and ``summary.md`` are rewritten from whatever
runs exist (with the runs of ``noverify/``: risk-bo before its verification phase, the same
searches up to its last ``budget // 10`` simulations, which the verified runs resumed).

Approaches (``--budget`` simulations each unless said):

- ``risk-bo``: :class:`~stormbo.optim.risk_bo.RiskAwareBO`, CVaR_0.9, storm by ``tail-variance``,
  ``--q`` pairs an iteration (theta 1, gamma 5);
- ``risk-bo-random`` / ``risk-bo-variance``: the same with the storm drawn uniformly / of
  largest posterior sd (what the storm rule is measured against);
- ``mean-bo``: BO (GP, no transform) on the ensemble mean, 20 simulations per decision,
  ``budget // n_storms`` decisions; its recommendation is the best evaluated mean;
- ``mlhgp-bo`` (theta): today's UQ pipeline, MLH-GP BO on one random storm each, 200
  simulations, then the MLH-GP's risk-aware decision on the 101-point grid (its 0.9 quantile);
- ``nominal-bo`` (gamma): BO on the nominal storm alone (``nominal_storm()``), 30 simulations.

``sims_to_reach`` (theta): the simulations until a run first evaluates a decision whose
nearest grid opening has an empirical CVaR_0.9 within 1% of the grid's best and meets the
objective under at least 95% of the storms (the issue's mark).

The empirical truth for theta's grid is read from ``results/uq/empirical_outcomes.csv``
(101 openings x 20 storms, never recomputed here). A decision "meets the objective" under a
storm when its performance is at most 1 (theta: no flooding, outflow never above 1 m3/s).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from stormbo.acquisition.risk import empirical_risk
from stormbo.optim import BayesianOptimization
from stormbo.optim.risk_bo import RiskAwareBO
from stormbo.scenarios import UncertainTheta
from stormbo.scenarios.uncertain_gamma import UncertainGamma, nominal_storm

ROOT = Path.cwd()  # results/ and docs/ of the checkout it runs in (make results runs it from the top)
DEFAULT_BUDGET = {"theta": 100, "gamma": 300}
DEFAULT_Q = {"theta": 1, "gamma": 5}  # gamma's 300 simulations: 5 (decision, storm) pairs an iteration
DEFAULT_APPROACHES = {"theta": "risk-bo,risk-bo-random,mean-bo,mlhgp-bo",
                      "gamma": "risk-bo,risk-bo-random,mean-bo,nominal-bo"}


class EnsembleMean:
    """The ensemble mean as a deterministic objective: ``n x d -> n x 1``, one decision =
    ``n_storms`` simulations."""

    def __init__(self, env):
        self.env, self.bounds, self.name = env, env.bounds, f"{env.name}-mean"

    def __call__(self, X):
        return torch.as_tensor(self.env.evaluate_storms(np.asarray(X)).mean(axis=1, keepdims=True))


def run_one(scenario: str, approach: str, seed: int, budget: int, out: Path, workers: int, q: int = 1) -> dict:
    env = UncertainTheta(max_workers=workers) if scenario == "theta" else UncertainGamma(max_workers=workers)
    t0 = time.perf_counter()
    info: dict = {"approach": approach, "seed": seed}
    with env:
        if approach.startswith("risk-bo"):
            rule = {"risk-bo": "tail-variance", "risk-bo-random": "random", "risk-bo-variance": "variance"}[approach]
            result = RiskAwareBO(env, risk="cvar", alpha=0.9, budget=budget, seed=seed, storm_rule=rule,
                                 q=q, out=out, resume=True, progress=False).run()
            x, sims = result.recommended_x, budget
            info["predicted_cvar"] = result.risk
        elif approach == "mean-bo":
            n = max(2, budget // env.n_storms)
            result = BayesianOptimization(EnsembleMean(env), budget=n, seed=seed, n_init=min(n, 3 if n < 8 else 5),
                                          transform="none", out=out, resume=True, progress=False).run()
            x, sims = result.recommended_x, n * env.n_storms
        elif approach == "nominal-bo":
            with UncertainGamma(storms=nominal_storm(), max_workers=workers) as nominal:
                result = BayesianOptimization(nominal, budget=30, seed=seed, out=out, resume=True,
                                              progress=False).run()
            x, sims = result.recommended_x, 30
        elif approach == "mlhgp-bo":
            from stormbo.experiments.uq import fit_model, model_recommendation, predict
            from stormbo.experiments.uq.sampling import bo_samples

            X, y, _, _ = bo_samples(env, budget=200, seed=seed, model_options={"input_warping": True, "max_iter": 3},
                                    progress=False)
            grid, outcomes = read_theta_grid()
            model = fit_model("mlhgp", X, y, seed=seed, input_warping=True)
            decision = model_recommendation(predict(model, grid), grid, outcomes, quantile=0.9)
            x, sims = np.array([decision["valve"]]), 200
        else:
            raise ValueError(f"unknown approach {approach!r}")
        truth = env.evaluate_storms(np.asarray(x, dtype=np.float64)[None, :])[0]
    info.update({"x": [float(v) for v in x], "simulations": sims, "outcomes": truth.tolist(),
                 "cvar": float(empirical_risk(truth)[0]),
                 **({"storms_met": int((truth <= 1.0 + 1e-12).sum())} if scenario == "theta" else {}),
                 "n_storms": len(truth), "seconds": time.perf_counter() - t0})
    return info


def read_theta_grid() -> tuple[np.ndarray, np.ndarray]:
    table = pd.read_csv(ROOT / "results" / "uq" / "empirical_outcomes.csv")
    return table["valve"].to_numpy(), table.drop(columns="valve").to_numpy()


def sims_to_reach(run: Path, approach: str, grid: np.ndarray, outcomes: np.ndarray) -> float:
    """Simulations until the run first evaluates a decision whose nearest grid opening
    meets the issue's mark: empirical CVaR_0.9 within 1% of the grid's best and the objective
    met under at least 95% of the storms; inf if it never does, NaN for approaches whose runs
    do not search the decision itself (mlhgp-bo picks on the grid)."""
    history = run / "history.csv"
    if approach == "mlhgp-bo" or not history.exists():
        return math.nan
    cvar = empirical_risk(outcomes)
    good = (cvar <= 1.01 * cvar.min()) & ((outcomes <= 1.0 + 1e-12).mean(axis=1) >= 0.95)
    x = pd.read_csv(history)["x_0"].to_numpy()
    hit = np.flatnonzero(good[np.abs(x[:, None] - grid[None, :]).argmin(axis=1)])
    n_storms = outcomes.shape[1]
    per = n_storms if approach == "mean-bo" else 1  # one mean-bo evaluation simulates every storm
    return float((hit[0] + 1) * per) if hit.size else math.inf


def summarize(scenario: str, base: Path) -> pd.DataFrame:
    rows = [{**json.loads(p.read_text()), "run": str(p.parent)} for p in sorted(base.glob("*/truth.json"))]
    for p in sorted(base.glob("noverify/*/truth.json")):  # risk-bo before its verification phase
        row = json.loads(p.read_text())
        rows.append({**row, "approach": f"{row['approach']}, no verification", "run": str(p.parent)})
    if not rows:
        return pd.DataFrame()
    frame = pd.DataFrame(rows)
    lines = [f"# {scenario}: empirical CVaR_0.9 of the recommended decision over every storm", ""]
    if scenario == "theta":
        grid, outcomes = read_theta_grid()
        cvar = empirical_risk(outcomes)
        best = float(cvar.min())
        frame["gap"] = frame["cvar"] / best - 1.0
        frame["within_1pct"] = frame["gap"] <= 0.01
        frame["meets_95pct"] = frame["storms_met"] >= 0.95 * frame["n_storms"]
        frame["sims_to_reach"] = [sims_to_reach(Path(r.run), r.approach, grid, outcomes) for r in frame.itertuples()]
        lines.append(f"Grid (results/uq, 101 openings): best CVaR_0.9 {best:.6f} at "
                     f"{', '.join(f'{v:.2f}' for v in grid[cvar <= best + 1e-12])}.")
        lines.append("")
    columns = dict(seeds=("seed", "count"), simulations=("simulations", "median"), cvar_median=("cvar", "median"),
                   cvar_max=("cvar", "max"))
    if scenario == "theta":  # theta's objective is met at a performance of 1 (gamma's has no such mark)
        columns["storms_met_median"] = ("storms_met", "median")
    table = frame.groupby("approach").agg(**columns)
    if scenario == "theta":
        table["sims_to_reach_median"] = frame.groupby("approach")["sims_to_reach"].median()
        table["within_1pct_and_meets_95pct"] = frame.assign(ok=frame.within_1pct & frame.meets_95pct) \
            .groupby("approach")["ok"].sum()
    table["risk_bo_lower"], table["p_vs_risk_bo"] = zip(*[paired(frame, a) for a in table.index])
    lines.append(markdown(table))
    lines += ["", "*risk_bo_lower*: the seeds (of those both ran) where risk-bo's decision has the lower "
              "empirical CVaR_0.9; *p_vs_risk_bo*: the paired two-sided Wilcoxon signed-rank test over them."]
    if frame["approach"].str.endswith(", no verification").any():
        lines += ["", "*no verification*: risk-bo's runs before its last `budget // 10` simulations verified the "
                  "incumbent (`results/risk/<scenario>/noverify/`); the verified runs resume them at that point."]
    frame.drop(columns=["outcomes", "run"]).to_csv(base / "summary.csv", index=False)
    (base / "summary.md").write_text("\n".join(lines) + "\n")
    return table


def paired(frame: pd.DataFrame, approach: str) -> tuple[str, float]:
    """risk-bo against ``approach`` over the seeds both ran: ``"k/n"`` seeds where risk-bo's
    empirical CVaR is lower, and the paired Wilcoxon p (NaN: fewer than 2 seeds, or identical)."""
    from scipy.stats import wilcoxon

    if approach == "risk-bo":
        return "", math.nan
    cvar = frame.pivot_table(index="seed", columns="approach", values="cvar")
    if "risk-bo" not in cvar:
        return "", math.nan
    both = cvar[["risk-bo", approach]].dropna()
    diff = both[approach] - both["risk-bo"]
    p = float(wilcoxon(both["risk-bo"], both[approach]).pvalue) if len(both) > 1 and (diff != 0).any() else math.nan
    return f"{int((diff > 0).sum())}/{len(both)}", p


def figure_theta(base: Path, path: Path, runs: int = 3) -> Path:
    """The risk measure over the openings: the grid's empirical CVaR_0.9 against what the GP of
    each of the first ``runs`` risk-bo runs predicts from its own simulations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid, outcomes = read_theta_grid()
    fig, ax = plt.subplots(figsize=(7.5, 3.4))
    ax.plot(grid, empirical_risk(outcomes), color="0.25", lw=3.5, alpha=0.5, label="empirical CVaR$_{0.9}$ (the 101 x 20 grid)")
    with UncertainTheta(max_workers=0) as env:
        for k, history in enumerate(sorted(base.glob("risk-bo-[0-9]*/history.csv"))[:runs]):
            h = pd.read_csv(history)
            optimizer = RiskAwareBO(env, budget=len(h), seed=0)
            model = optimizer.fit(h[["x_0", "storm"]].to_numpy(dtype=float), h["y"].to_numpy(), seed=0)
            ax.plot(grid, optimizer.predicted_risk(model, grid[:, None], seed=0), color=f"C{k}", lw=0.9,
                    label=f"predicted by {history.parent.name}'s GP ({len(h)} simulations)")
    ax.set(xlabel="valve opening of P1", ylabel="CVaR$_{0.9}$ over the storms", yscale="log",
           title="UncertainTheta: the risk over the decisions, empirical and predicted")
    ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def markdown(table: pd.DataFrame) -> str:
    """A DataFrame as a Markdown table (no tabulate needed)."""
    cols = [table.index.name or ""] + [str(c) for c in table.columns]
    cell = lambda v: f"{v:.6g}" if isinstance(v, (float, np.floating)) else str(v)
    rows = [[str(i)] + [cell(v) for v in r] for i, r in zip(table.index, table.itertuples(index=False))]
    return "\n".join(["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)] + ["| " + " | ".join(r) + " |" for r in rows])


def seeds_of(text: str) -> list[int]:
    if "-" in text:
        lo, hi = (int(v) for v in text.split("-"))
        return list(range(lo, hi + 1))
    return [int(v) for v in text.split(",")]


def main() -> None:
    torch.set_num_threads(1)
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenario", choices=["theta", "gamma"])
    parser.add_argument("--seeds", default="0-9")
    parser.add_argument("--approaches", default=None)
    parser.add_argument("--budget", type=int, default=None)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--q", type=int, default=None, help="risk-bo's pairs an iteration (default: theta 1, gamma 5)")
    parser.add_argument("--out", default=str(ROOT / "results" / "risk"))
    args = parser.parse_args()
    budget = args.budget or DEFAULT_BUDGET[args.scenario]
    base = Path(args.out) / args.scenario
    for seed in seeds_of(args.seeds):
        for approach in (args.approaches or DEFAULT_APPROACHES[args.scenario]).split(","):
            run = base / f"{approach}-{seed}"
            if (run / "truth.json").exists():
                continue
            info = run_one(args.scenario, approach, seed, budget, run, args.workers, args.q or DEFAULT_Q[args.scenario])
            run.mkdir(parents=True, exist_ok=True)
            (run / "truth.json").write_text(json.dumps(info, indent=2))
            met = f" met {info['storms_met']}/{info['n_storms']}" if "storms_met" in info else ""
            print(f"{args.scenario} {approach} seed {seed}: x={np.round(info['x'], 4).tolist()} "
                  f"CVaR_0.9={info['cvar']:.6g}{met} ({info['seconds']:.0f} s)", flush=True)
            summarize(args.scenario, base)
    print(summarize(args.scenario, base).to_string())
    if args.scenario == "theta" and any(base.glob("risk-bo-[0-9]*/history.csv")):
        print("figure:", figure_theta(base, ROOT / "docs" / "results" / "risk_theta.png"))


if __name__ == "__main__":
    main()
