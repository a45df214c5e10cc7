r"""UncertainGamma: does the decision tuned to the design storm hold under the ensemble?

Three steps, each resumable (re-running skips what the experiment's table holds), all under
``results/uncertain-gamma/`` (the runs in its table, :mod:`stormbo.experiments.store`)::

    nice -n 19 python -m stormbo.experiments.uncertain_gamma nominal --seeds 0-2      # BO on the design storm, 30 sims
    nice -n 19 python -m stormbo.experiments.uncertain_gamma robust --budget 100      # BO on the ensemble's CVaR_0.9
    nice -n 19 python -m stormbo.experiments.uncertain_gamma report                   # both over every storm
    python -m stormbo.experiments.uncertain_gamma figure                              # docs/img/uncertain_gamma_storms.png

- ``nominal``: :class:`stormbo.optim.BayesianOptimization` (default options, budget 30) on
  ``UncertainGamma(storms=nominal_storm())``, the 3.75 in SCS Type II 6-h design storm on
  every gage: the decision ``x_nom`` of each seed (approach ``nominal-bo``).
- ``robust``: the same BO (default options) on the empirical CVaR_0.9 of a decision over
  the 20 storms of ``UncertainGamma()`` (one evaluation = 20 simulations; every
  decision's 20 outcomes are appended to ``robust_outcomes.csv``): ``x_rob``, the
  best CVaR evaluated (approach ``robust-bo``).
- ``report``: every ``x_nom`` and ``x_rob`` under every storm: CVaR_0.9 (mean of the worst
  2 of 20), the storms each *meets* (no flooding at basins 1..4: the failure gamma's 1e4
  weight says matters most), the storms after which the basins are drained (at most 0.1 ft
  left), and the value under the design storm, written to ``summary.md`` and ``summary.json``.

Simulations run in-process (``max_workers=0``), torch on one thread. Each step takes ``out``
(default ``results/uncertain-gamma`` under the working directory) and the robust step and the
report an ensemble ``storms`` (default ``UncertainGamma``'s 20).
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np
import torch

from stormbo.envs.storm_env import StormEnsembleEnv
from stormbo.experiments.store import RUNS, kept, read
from stormbo.objectives import FinalDepth, Flooding
from stormbo.optim import BayesianOptimization
from stormbo.scenarios.uncertain_gamma import UncertainGamma, nominal_storm
from stormbo.storms.ensemble import StormEnsemble
from stormbo.validation import seed_list

ROOT = Path.cwd()  # results/ and docs/ of the checkout it runs in (make results runs it from the top)
OUT = ROOT / "results" / "uncertain-gamma"
ALPHA = 0.9


def cvar(outcomes: np.ndarray, alpha: float = ALPHA) -> np.ndarray:
    r"""Empirical CVaR_alpha of each row (``n x m``): the mean of its worst ``ceil((1 - alpha) m)``
    outcomes (for m = 20, alpha = 0.9: the worst 2; the same as BoTorch's CVaR weights when
    ``(1 - alpha) m`` is whole)."""
    Z = np.sort(np.atleast_2d(outcomes), axis=1)[:, ::-1]
    k = max(1, int(np.ceil((1.0 - alpha) * Z.shape[1] - 1e-9)))
    return Z[:, :k].mean(axis=1)


class EnsembleCVaR:
    r"""The empirical CVaR_0.9 over the ensemble as a deterministic objective: ``n x 4 -> n x 1``;
    one decision = ``n_storms`` simulations, logged to ``log``."""

    def __init__(self, env: UncertainGamma, log: Path):
        self.env, self.bounds, self.name, self.log = env, env.bounds, "uncertain-gamma-cvar", log

    def __call__(self, X):
        x = np.asarray(X, dtype=np.float64)
        Z = self.env.evaluate_storms(x)
        new = not self.log.exists()
        with open(self.log, "a", newline="") as f:
            writer = csv.writer(f)
            if new:
                writer.writerow([*self.env.controls, "cvar", *self.env.storms.names])
            for row, z in zip(x, Z):
                writer.writerow([*(repr(float(v)) for v in row), repr(float(cvar(z)[0])), *(repr(float(v)) for v in z)])
        return torch.as_tensor(cvar(Z)[:, None])


def violations_env(term: str, storms=None) -> StormEnsembleEnv:
    r"""Gamma under the ensemble with the objective, at basins 1..4, ``term="flooding"``: the
    number of routing steps with flooding (summed over the basins); ``term="left"``: the number
    of basins above 0.1 ft at the end. 0 exactly when a decision keeps the storm in the basins
    (resp. drains them)."""
    basins = ["1", "2", "3", "4"]
    if term == "flooding":
        objective = sum(Flooding(b, weight=0.0, penalty=1.0) for b in basins)
    else:
        objective = sum(FinalDepth(b, above=0.1, weight=0.0, penalty=1.0) for b in basins)
    ref = _ensemble(storms)
    env = StormEnsembleEnv("pystorms:gamma", controls=list(ref.controls), objective=objective, storms=ref.storms,
                           gages=None, drain_hours=None, fixed=dict(ref.fixed), name=f"uncertain-gamma-{term}",
                           max_workers=0)
    ref.close()
    return env


def _runs(approach: str, out: Path = OUT) -> list[dict]:
    """The finished runs of ``approach`` in the experiment's table."""
    if not (out / RUNS).exists():
        return []
    return [r for r in read(out).runs if r["key"].get("approach") == approach and r["result"] is not None]


def _ensemble(storms: StormEnsemble | None) -> UncertainGamma:
    return UncertainGamma(max_workers=0) if storms is None else UncertainGamma(storms=storms, max_workers=0)


def run_nominal(seeds: list[int], budget: int = 30, out: Path = OUT) -> None:
    """BO (default options) on the design storm, each seed of ``seeds`` the table does not hold."""
    done = {r["key"]["seed"] for r in _runs("nominal-bo", out)}
    for seed in (s for s in seeds if s not in done):
        t0 = time.perf_counter()
        key = {"problem": "uncertain-gamma", "approach": "nominal-bo"}
        with UncertainGamma(storms=nominal_storm(), max_workers=0) as env, \
                kept(out, out / f"nominal-bo-{seed}", key, env.decision_names) as run_dir:
            result = BayesianOptimization(env, budget=budget, seed=seed, out=run_dir, resume=True,
                                          progress=False).run()
        print(f"nominal seed {seed}: x {np.round(result.recommended_x, 4).tolist()} y {result.best_y:.6g} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)


def run_robust(budget: int, seed: int, out: Path = OUT, storms: StormEnsemble | None = None) -> None:
    """BO (default options) on the ensemble's CVaR_0.9, ``budget`` decisions (resumed from the table)."""
    t0 = time.perf_counter()
    key = {"problem": "uncertain-gamma", "approach": "robust-bo"}
    with _ensemble(storms) as env, kept(out, out / "robust-bo", key, env.decision_names) as run_dir:
        result = BayesianOptimization(EnsembleCVaR(env, out / "robust_outcomes.csv"), budget=budget, seed=seed,
                                      out=run_dir, resume=True, progress=False).run()
    print(f"robust: x {np.round(result.best_x, 4).tolist()} CVaR {result.best_y:.6g} "
          f"({time.perf_counter() - t0:.0f} s)", flush=True)


def robust_best(out: Path = OUT) -> tuple[np.ndarray, np.ndarray, int]:
    """The decision of lowest CVaR in ``robust_outcomes.csv``, its outcomes, and how many
    decisions the file holds."""
    with open(out / "robust_outcomes.csv", newline="") as f:
        rows = list(csv.reader(f))[1:]
    values = np.array([[float(v) for v in r] for r in rows])
    best = int(np.argmin(values[:, 4]))
    return values[best, :4], values[best, 5:], len(values)


def report(out: Path = OUT, storms: StormEnsemble | None = None) -> dict:
    """Every decision of the table (the robust one, each nominal seed's) under every storm of
    ``storms``, written to ``summary.json`` and ``summary.md``; returns the summary."""
    rows = []
    x_rob, z_rob, n_robust = robust_best(out)
    decisions = [("robust-bo", None, x_rob)]
    for run in sorted(_runs("nominal-bo", out), key=lambda r: r["key"]["seed"]):
        decisions.append(("nominal-bo", run["key"]["seed"], np.array(run["result"]["recommended_x"])))
    X = np.array([x for _, _, x in decisions])
    with _ensemble(storms) as env:
        Z = env.evaluate_storms(X)
        names = list(env.storms.names)
    with violations_env("flooding", storms) as check:
        V = check.evaluate_storms(X)
    with violations_env("left", storms) as check:
        L = check.evaluate_storms(X)
    with UncertainGamma(storms=nominal_storm(), max_workers=0) as design:
        nominal_values = design.storm_values(X, 0)
    assert np.allclose(Z[0], z_rob, rtol=1e-9, atol=1e-9), "the search's outcomes are not reproduced"
    for (approach, seed, x), z, v, left, y0 in zip(decisions, Z, V, L, nominal_values):
        rows.append({"approach": approach, "seed": seed, "x": [float(a) for a in x], "cvar": float(cvar(z)[0]),
                     "mean": float(z.mean()), "worst": float(z.max()), "design_storm": float(y0),
                     "storms_met": int((v == 0).sum()), "flooded_storms": [names[k] for k in np.flatnonzero(v > 0)],
                     "flooded_steps": v.tolist(), "basins_left_wet": left.tolist(),
                     "storms_drained": int((left == 0).sum()), "outcomes": z.tolist()})
    n = Z.shape[1]
    summary = {"alpha": ALPHA, "n_storms": n, "robust_decisions_searched": n_robust, "rows": rows}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    worst = max(1, int(np.ceil((1.0 - ALPHA) * n - 1e-9)))  # the outcomes cvar() averages
    lines = [f"# UncertainGamma: the design-storm decision vs the robust one, over the {n} storms", "",
             f"Empirical CVaR_0.9 over the {n} storms (mean of the worst {worst} outcomes; lower is better); "
             "*design*: the",
             "objective under the design storm (`nominal_storm()`); *met*: storms with no flooding at basins 1..4;",
             "*drained*: storms after which basins 1..4 all hold at most 0.1 ft at the end (gamma's final-depth",
             "term).", "",
             "| approach | seed | decision (O1..O4) | CVaR_0.9 | mean | worst | design | met | flooded | drained |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['approach']} | {'' if r['seed'] is None else r['seed']} | "
                     f"{', '.join(f'{a:.3f}' for a in r['x'])} | {r['cvar']:.4g} | {r['mean']:.4g} | "
                     f"{r['worst']:.4g} | {r['design_storm']:.4g} | {r['storms_met']}/{n} | "
                     f"{', '.join(s[-2:] for s in r['flooded_storms']) or '-'} | {r['storms_drained']}/{n} |")
    lines += ["", f"robust-bo: BayesianOptimization (default options) on the ensemble's CVaR_0.9, "
              f"{n_robust} decisions x {n} storms = {n * n_robust} simulations."]
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return summary


def figure(path: Path = ROOT / "docs" / "img" / "uncertain_gamma_storms.png") -> Path:
    r"""The 20 storms: hyetographs by SCS type beside the design storm, and each storm's rain on
    the three gages in use (relative to the storm's depth)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from stormbo.scenarios.uncertain_gamma import (
        GAMMA_DEPTH_CV,
        GAMMA_DEPTH_IN,
        GAMMA_DURATION_EXPONENT,
        GAMMA_DURATION_RANGE,
        GAMMA_MAX_GRADIENT,
        gamma_storms,
    )
    from stormbo.storms.hyetographs import design_storm_draws

    storms, design = gamma_storms(), nominal_storm()
    draws = design_storm_draws(20, GAMMA_DEPTH_IN, depth_cv=GAMMA_DEPTH_CV, seed=0, design_hours=6.0,
                               duration_range=GAMMA_DURATION_RANGE, duration_exponent=GAMMA_DURATION_EXPONENT,
                               max_gradient=GAMMA_MAX_GRADIENT)
    types = ["I", "IA", "II", "III"]
    fig, axes = plt.subplots(1, 5, figsize=(15, 3.4), sharey=False,
                             gridspec_kw={"width_ratios": [1, 1, 1, 1, 1.1]})
    hours = np.arange(storms.n_steps + 1) * storms.step_minutes / 60.0
    design_hours = np.arange(design.n_steps + 1) * design.step_minutes / 60.0
    top = float(max(storms.peaks.max(), design.peaks.max())) * 1.05
    for j, kind in enumerate(types):
        ax = axes[j]
        for k in np.flatnonzero(draws["type"] == j):
            ax.stairs(storms.intensity[k], hours, lw=1, label=f"{storms.names[k][-2:]}: {storms.depths[k]:.2f} in, "
                                                               f"{draws['duration_hours'][k]:.1f} h")
        ax.stairs(design.intensity[0], design_hours, color="k", lw=1.2, ls="--", label="design (II, 6 h, 3.75 in)")
        ax.set_title(f"SCS type {kind}")
        ax.set_xlabel("hours")
        ax.set_ylim(0, top)
        ax.legend(fontsize=6, loc="upper right")
    axes[0].set_ylabel("intensity (in/h)")
    ax = axes[4]
    for g, marker in zip(storms.gage_factors, "o^s"):
        ax.plot(np.arange(20), storms.gage_factors[g], marker, ms=4, label=g)
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.set_xlabel("storm")
    ax.set_ylabel("rain on the gage / storm depth")
    ax.set_title("spatial gradient (3 gages in use)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def main() -> None:
    torch.set_num_threads(1)
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("step", choices=["nominal", "robust", "report", "figure"])
    parser.add_argument("--seeds", default="0-2", help="nominal: seeds, e.g. 0-2 or 0,3")
    parser.add_argument("--budget", type=int, default=100, help="robust: decisions (each 20 simulations)")
    parser.add_argument("--seed", type=int, default=0, help="robust: seed of the search")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    if args.step == "nominal":
        run_nominal(seed_list(args.seeds))
    elif args.step == "robust":
        run_robust(args.budget, args.seed)
    elif args.step == "figure":
        print(figure())
    else:
        report()


if __name__ == "__main__":
    main()
