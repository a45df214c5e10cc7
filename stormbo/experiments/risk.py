"""Risk-aware BO against the other ways to a robust decision, resumable.

    nice -n 19 python -m stormbo.experiments.risk theta --seeds 0-9 [--approaches risk-bo,risk-bo-random,...]
    nice -n 19 python -m stormbo.experiments.risk gamma --seeds 0-9

Each (approach, seed) is one optimizer run, kept in the experiment's table ``OUT/evaluations.csv.gz``
(:mod:`stormbo.experiments.store`: keys ``problem`` (``uncertain-theta``, ``uncertain-gamma``),
``approach``, ``optimizer``, ``seed``) once it finishes, in ``OUT/<scenario>/<approach>-<seed>/``
while it runs (resumed from there if killed, or from the table in a fresh checkout), and one
row of ``OUT/truth.csv``: the recommended decision simulated under every storm
(``evaluate_storms``) and its empirical risk. A (problem, approach, seed) with a row in
``truth.csv`` is done, so the command can be killed and started again.

Approaches (``--budget`` simulations each unless said):

- ``risk-bo``: :class:`~stormbo.optim.risk_bo.RiskAwareBO`, CVaR_0.9, storm by ``tail-variance``,
  ``--q`` pairs an iteration (theta 1, gamma 5);
- ``risk-bo-random`` / ``risk-bo-variance``: the same with the storm drawn uniformly / of
  largest posterior sd (what the storm rule is measured against);
- ``mean-bo``: BO (GP, no transform) on the ensemble mean, 20 simulations per decision,
  ``budget // n_storms`` decisions; its recommendation is the best evaluated mean;
- ``mlhgp-bo`` (theta): the UQ pipeline, MLH-GP BO on one random storm each, 200
  simulations, then the MLH-GP's risk-aware decision on the 101-point grid (its 0.9 quantile);
- ``nominal-bo`` (gamma): BO on the nominal storm alone (``nominal_storm()``), 30 simulations.

``sims_to_reach`` (theta): the simulations until a run first evaluates a decision whose
nearest grid opening has an empirical CVaR_0.9 within 1% of the grid's best and meets the
objective under at least 95% of the storms.

The empirical truth for theta's grid is read from ``results/uq/empirical_outcomes.csv``
(101 openings x 20 storms, never recomputed here). A decision "meets the objective" under a
storm when its performance is at most 1 (theta: no flooding, outflow never above 1 m3/s).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from stormbo.acquisition.risk import empirical_risk
from stormbo.experiments.store import kept, read
from stormbo.optim import BayesianOptimization
from stormbo.optim.risk_bo import RiskAwareBO
from stormbo.scenarios import UncertainTheta
from stormbo.scenarios.uncertain_gamma import UncertainGamma, nominal_storm
from stormbo.validation import seed_list

__all__ = ["run", "run_one", "risk_table", "sims_to_reach", "risk_figure", "read_theta_grid", "TRUTH"]

DEFAULT_BUDGET = {"theta": 100, "gamma": 300}
DEFAULT_Q = {"theta": 1, "gamma": 5}  # gamma's 300 simulations: 5 (decision, storm) pairs an iteration
DEFAULT_APPROACHES = {"theta": "risk-bo,risk-bo-random,mean-bo,mlhgp-bo",
                      "gamma": "risk-bo,risk-bo-random,mean-bo,nominal-bo"}
#: The table of every run's recommended decision under every storm, in the experiment's directory.
TRUTH = "truth.csv"


class EnsembleMean:
    """The ensemble mean as a deterministic objective: ``n x d -> n x 1``, one decision =
    ``n_storms`` simulations."""

    def __init__(self, env):
        self.env, self.bounds, self.name = env, env.bounds, f"{env.name}-mean"

    def __call__(self, X):
        return torch.as_tensor(self.env.evaluate_storms(np.asarray(X)).mean(axis=1, keepdims=True))


def run_one(scenario: str, approach: str, seed: int, budget: int, out: Path, workers: int, q: int = 1,
            grid_from: Path = Path("results/uq")) -> dict:
    r"""One approach's run (in ``out``, resumed if it holds part of it) and its decision under
    every storm: plain data (``x``, ``simulations``, ``outcomes`` (``n_storms``), ``cvar``,
    ``storms_met`` for theta, ``predicted_cvar`` for risk-bo, ``seconds``)."""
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
            grid, outcomes = read_theta_grid(grid_from)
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


def run(scenario: str, seeds: list[int], approaches: list[str], budget: int, out: Path, workers: int = 1,
        q: int = 1, grid_from: Path = Path("results/uq")) -> pd.DataFrame:
    r"""Run (or resume) every approach x seed not yet in ``OUT/truth.csv``; returns ``truth.csv``."""
    out, problem = Path(out), f"uncertain-{scenario}"
    truth = pd.read_csv(out / TRUTH) if (out / TRUTH).exists() else pd.DataFrame(columns=["problem", "approach", "seed"])
    with (UncertainTheta if scenario == "theta" else UncertainGamma)(max_workers=0) as env:
        names = list(env.decision_names)
    for seed in seeds:
        for approach in approaches:
            if ((truth.problem == problem) & (truth.approach == approach) & (truth.seed == seed)).any():
                continue
            where, key = out / scenario / f"{approach}-{seed}", {"problem": problem, "approach": approach, "seed": seed}
            decision = names + ["storm"] if approach.startswith("risk-bo") else names
            with kept(out, where, key, decision):  # resumed from the table, kept there (mlhgp-bo has no run)
                info = run_one(scenario, approach, seed, budget, where, workers, q, grid_from)
            row = {"problem": problem, "approach": approach, "seed": seed, "simulations": info["simulations"],
                   "predicted_cvar": info.get("predicted_cvar", math.nan), "cvar": info["cvar"],
                   "storms_met": info.get("storms_met", math.nan), "n_storms": info["n_storms"],
                   "seconds": info["seconds"], **dict(zip(names, info["x"])),
                   **{f"storm_{k:02d}": v for k, v in enumerate(info["outcomes"])}}
            truth = pd.concat([truth, pd.DataFrame([row])], ignore_index=True)
            truth.to_csv(out / TRUTH, index=False)
            met = f" met {info['storms_met']}/{info['n_storms']}" if "storms_met" in info else ""
            print(f"{scenario} {approach} seed {seed}: x={np.round(info['x'], 4).tolist()} "
                  f"CVaR_0.9={info['cvar']:.6g}{met} ({info['seconds']:.0f} s)", flush=True)
    return truth


def read_theta_grid(root: Path = Path("results/uq")) -> tuple[np.ndarray, np.ndarray]:
    r"""The uq experiment's grid (``root/empirical_outcomes.csv``): openings (``n``) and their
    outcomes under every storm (``n x n_storms``)."""
    table = pd.read_csv(Path(root) / "empirical_outcomes.csv")
    return table["valve"].to_numpy(), table.drop(columns="valve").to_numpy()


def paired(frame: pd.DataFrame, approach: str) -> tuple[str, float]:
    """risk-bo against ``approach`` over the seeds both ran: ``"k/n"`` seeds where risk-bo's
    empirical CVaR is lower, and the paired Wilcoxon p (NaN: fewer than 2 seeds, or identical)."""
    from scipy.stats import wilcoxon

    cvar = frame.pivot_table(index="seed", columns="approach", values="cvar")
    if approach == "risk-bo" or "risk-bo" not in cvar:
        return "", math.nan
    both = cvar[["risk-bo", approach]].dropna()
    diff = both[approach] - both["risk-bo"]
    p = float(wilcoxon(both["risk-bo"], both[approach]).pvalue) if len(both) > 1 and (diff != 0).any() else math.nan
    return f"{int((diff > 0).sum())}/{len(both)}", p


def risk_table(truth: pd.DataFrame, theta: bool) -> pd.DataFrame:
    """One scenario's approaches (one row each) over ``truth``'s seeds: seeds, simulations, the
    empirical CVaR_0.9 (median, max), for theta the storms met and ``sims_to_reach`` (columns
    ``storms_met``, ``within_1pct``, ``meets_95pct``, ``sims_to_reach`` of ``truth``), and the
    paired comparison with risk-bo."""
    columns = dict(seeds=("seed", "count"), simulations=("simulations", "median"), cvar_median=("cvar", "median"),
                   cvar_max=("cvar", "max"))
    if theta:  # theta's objective is met at a performance of 1 (gamma's has no such mark)
        columns["storms_met_median"] = ("storms_met", "median")
    table = truth.groupby("approach").agg(**columns)
    if theta:
        table["sims_to_reach_median"] = truth.groupby("approach")["sims_to_reach"].median()
        table["within_1pct_and_meets_95pct"] = truth.assign(ok=truth.within_1pct & truth.meets_95pct) \
            .groupby("approach")["ok"].sum()
    table["risk_bo_lower"], table["p_vs_risk_bo"] = zip(*[paired(truth, a) for a in table.index])
    return table


def sims_to_reach(frame: pd.DataFrame, truth: pd.DataFrame, grid: np.ndarray, outcomes: np.ndarray) -> list[float]:
    """Per row of ``truth``: the simulations until its run (its rows of the table ``frame``) first
    evaluates a decision whose nearest grid opening has an empirical CVaR_0.9 within 1% of the
    grid's best and meets the objective under at least 95% of the storms; inf if never, NaN
    without a run (mlhgp-bo picks on the grid)."""
    cvar = empirical_risk(outcomes)
    good = (cvar <= 1.01 * cvar.min()) & ((outcomes <= 1.0 + 1e-12).mean(axis=1) >= 0.95)
    found = []
    for r in truth.itertuples():
        run = frame[(frame.approach == r.approach) & (frame.seed == r.seed)].sort_values("evaluation")
        if r.approach == "mlhgp-bo" or run.empty:
            found.append(math.nan)
            continue
        hit = np.flatnonzero(good[np.abs(run["1"].to_numpy()[:, None] - grid[None, :]).argmin(axis=1)])
        per = outcomes.shape[1] if r.approach == "mean-bo" else 1  # one mean-bo evaluation simulates every storm
        found.append(float((hit[0] + 1) * per) if hit.size else math.inf)
    return found


def risk_figure(frame: pd.DataFrame, grid: np.ndarray, outcomes: np.ndarray, runs: int = 3):
    """The risk measure over the openings: the grid's empirical CVaR_0.9 against what the GP of
    each of the first ``runs`` risk-bo runs (their rows of the table ``frame``) predicts from its
    own simulations; returns the matplotlib Figure."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 3.4))
    ax.plot(grid, empirical_risk(outcomes), color="0.25", lw=3.5, alpha=0.5,
            label=f"empirical CVaR$_{{0.9}}$ (the {len(grid)} x {outcomes.shape[1]} grid)")
    with UncertainTheta(max_workers=0) as env:
        for k, seed in enumerate(sorted(frame["seed"].unique())[:runs]):
            h = frame[frame.seed == seed].sort_values("evaluation")
            optimizer = RiskAwareBO(env, budget=len(h), seed=0)
            model = optimizer.fit(h[["1", "storm"]].to_numpy(dtype=float), h["y"].to_numpy(), seed=0)
            ax.plot(grid, optimizer.predicted_risk(model, grid[:, None], seed=0), color=f"C{k}", lw=0.9,
                    label=f"predicted by risk-bo-{seed}'s GP ({len(h)} simulations)")
    ax.set(xlabel="valve opening of P1", ylabel="CVaR$_{0.9}$ over the storms", yscale="log",
           title="UncertainTheta: the risk over the decisions, empirical and predicted")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def main() -> None:
    torch.set_num_threads(1)
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenario", choices=["theta", "gamma"])
    parser.add_argument("--seeds", default="0-9")
    parser.add_argument("--approaches", default=None)
    parser.add_argument("--budget", type=int, default=None)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--q", type=int, default=None, help="risk-bo's pairs an iteration (default: theta 1, gamma 5)")
    parser.add_argument("--out", default="results/risk")
    parser.add_argument("--grid", default="results/uq", help="the uq experiment's directory (theta's grid)")
    args = parser.parse_args()
    approaches = (args.approaches or DEFAULT_APPROACHES[args.scenario]).split(",")
    truth = run(args.scenario, seed_list(args.seeds), approaches, args.budget or DEFAULT_BUDGET[args.scenario],
                Path(args.out), args.workers, args.q or DEFAULT_Q[args.scenario], Path(args.grid))
    rows = truth[truth.problem == f"uncertain-{args.scenario}"]
    if args.scenario == "theta":
        grid, outcomes = read_theta_grid(Path(args.grid))
        best = float(empirical_risk(outcomes).min())
        rows = rows.assign(within_1pct=rows["cvar"] / best - 1.0 <= 0.01,
                           meets_95pct=rows["storms_met"] >= 0.95 * rows["n_storms"],
                           sims_to_reach=sims_to_reach(read(args.out).frame.query("problem == 'uncertain-theta'"),
                                                       rows, grid, outcomes))
    print(risk_table(rows, args.scenario == "theta").to_string())


if __name__ == "__main__":
    main()
