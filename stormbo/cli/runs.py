"""The commands that run many simulations: ``scenarios``, ``optimize``, ``compare``, ``uq``."""

from __future__ import annotations

import argparse
import json
import textwrap

import numpy as np

from stormbo.cli.decision import _decision, _make_env, _policy_name, report_checks
from stormbo.cli.parser import seeds


def one_torch_thread() -> None:
    """Fit the surrogates on one torch thread, as the harness's workers do: GP fits of a
    few hundred points gain nothing from more, a busy machine loses much (an MLH-GP fit
    took 93 s on two threads beside simulations, 7 s on one), and a run is bit-reproducible
    only at a fixed thread count. A process-wide setting: the command line's, not the
    library's."""
    import torch

    torch.set_num_threads(1)


def scenarios_command(args: argparse.Namespace) -> int:
    """``stormbo scenarios``: each scenario's description (its docstring's first paragraph),
    controls, fixed settings and objective."""
    import inspect

    from stormbo.scenarios import SCENARIOS

    for name, cls in SCENARIOS.items():
        env = cls()
        paragraph = " ".join(inspect.cleandoc(cls.__doc__ or "").split("\n\n")[0].split())
        print(textwrap.fill(f"{name}: {paragraph}", width=100, subsequent_indent="    "))
        print(f"  controls ({env.dim}): {', '.join(env.controls)}")
        if env.fixed:
            print(f"  fixed: {', '.join(f'{k}={v:g}' for k, v in env.fixed.items())}")
        print(f"  objective: {env.objective!r}\n")
    from stormbo.control.registry import describe_policies

    print("policies (--policy NAME, or a problem file's [policy] table; the decision is then their parameters):")
    print(describe_policies())
    return 0


def _cluster(scheduler: str | None, workers: int | None):
    """A Dask client for ``--scheduler`` (an address, or ``local``: an embedded cluster), or nothing."""
    import contextlib

    if scheduler is None:
        return contextlib.nullcontext()
    from stormbo.experiments.cluster import client_for

    return client_for(None if scheduler == "local" else scheduler, workers)


def _where(client, workers: int | None) -> dict:
    """The env's keywords for where it simulates: the cluster, else its own ``workers`` processes."""
    return {"max_workers": workers} if client is None else {"max_workers": 0, "executor": client}


def optimize_command(args: argparse.Namespace) -> int:
    """``stormbo optimize``: one run, persisted in ``--out`` (resumable, extendable)."""
    from pathlib import Path

    import matplotlib.pyplot as plt

    from stormbo.optim import make_optimizer
    from stormbo.plotting import plot_convergence

    one_torch_thread()
    options = args.options[args.optimizer]
    extra = {} if args.timeout is None else {"timeout": args.timeout}
    with _cluster(args.scheduler, args.workers) as client, \
            _make_env(args.scenario, args.policy, **_where(client, args.workers), **extra) as env:
        if not (args.no_check or args.resume) and getattr(env, "held", False) and not hasattr(env, "storms"):
            report_checks(env, env.check_controls(), quiet=True)  # before a budget is spent on a dead control
        optimizer = make_optimizer(args.optimizer, env, args.budget, args.seed, out=args.out, resume=args.resume,
                                   **options)
        result = optimizer.run()
        n_simulated = optimizer.last_evaluations.n_simulated
        baseline = env.uncontrolled()
        recommended = _recommendation(env, result)
        outside = _outside(env, result)
    out = Path(args.out)
    if outside is not None:  # the run's result says it too, and the units of the history's values
        saved = json.loads((out / "result.json").read_text())
        saved["units"] = {"y": env.performance_unit, "flooding_outside": env.network.volume_unit}
        saved["flooding_outside"] = {"unit": env.network.volume_unit, "nodes": outside}
        (out / "result.json").write_text(json.dumps(saved, indent=2))
    fig = plot_convergence({args.optimizer: [result.history]}, title=f"{env.name}, seed {args.seed}",
                           uncontrolled=baseline, unit=getattr(env, "performance_unit", ""))
    fig.savefig(out / "convergence.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    print(f"{env.name}{_policy_name(env)}, {args.optimizer}, seed {args.seed}, {args.budget} simulations "
          f"({n_simulated} run now, {args.budget - n_simulated} read back from {out / 'evaluations.csv'})")
    print(f"  best decision:  {_decision(env, result.best_x)}")
    unit = getattr(env, "performance_unit", "")
    print(f"  performance:    {result.best_y:.6g} {unit} (uncontrolled {baseline:.6g}, "
          f"{100 * (result.best_y - baseline) / baseline:+.2f}%)")
    if outside:
        nodes = ", ".join(f"{n} {v:.3g} {env.network.volume_unit}" for n, v in list(outside.items())[:5])
        print(f"  flagged:        the best decision floods nodes outside the objective: {nodes}"
              f"{f' and {len(outside) - 5} more' if len(outside) > 5 else ''}; SystemFlooding(weight) counts them")
    if recommended is not None:
        print(f"  recommended:    {recommended}")
    print(f"  wrote {out / 'history.csv'}, {out / 'result.json'}, {out / 'convergence.png'}")
    return 0


def _outside(env, result) -> dict[str, float] | None:
    """``{node: volume}`` flooded outside the objective by the best decision (one more simulation,
    only when its history row says it floods there), or None for an env that cannot tell."""
    if "flooding_outside" not in result.history or not callable(getattr(env, "report", None)):
        return None
    best = int(np.argmin(result.history["y"].to_numpy()))
    if not result.history["flooding_outside"].iloc[best] > 0.0:
        return {}
    return env.report(result.best_x)["flooding_outside"]


def _recommendation(env, result) -> str | None:
    """What to print about the optimizer's recommendation when it is not the best evaluated
    decision: how it was chosen (``result.info["recommendation"]``) and its performance,
    looked up in the history when it was evaluated there (no simulation), else simulated
    once outside the budget, and said so."""
    if hasattr(result, "risk"):  # risk-bo: a risk over the storm ensemble, predicted by its model
        rec = result.info.get("recommendation", {})
        return f"{_decision(env, result.recommended_x)} ({rec.get('rule')}): predicted {rec.get('risk')} {result.risk:.6g}"
    if np.array_equal(result.recommended_x, result.best_x):
        return None
    rule = result.info.get("recommendation", {}).get("rule")
    text = _decision(env, result.recommended_x) + (f" ({rule})" if rule else "")
    X = result.history[list(env.decision_names)].to_numpy()
    hits = np.flatnonzero((X == result.recommended_x).all(axis=1))
    if len(hits):
        row = result.history.iloc[hits[0]]
        return f"{text} -> {row['y']:.6g} (evaluation {int(row['evaluation'])}, no further simulation)"
    return f"{text} -> {env(result.recommended_x[None]).item():.6g} (one more simulation, not in the budget)"


def compare_command(args: argparse.Namespace) -> int:
    """``stormbo compare``: :func:`stormbo.experiments.compare`, then its table."""
    from pathlib import Path

    from stormbo.experiments import compare

    optimizers = [o.strip() for o in args.optimizers.split(",") if o.strip()]
    evaluations, _ = compare(args.scenario, optimizers, seeds(args.seeds), args.budget, client=args.scheduler,
                             out=args.out, workers=args.workers, options={n: o for n, o in args.options.items() if o})
    out = Path(args.out)
    print((out / "summary.md").read_text())
    if "flooding_outside" in evaluations:  # the best decision of each run, flagged when it floods elsewhere
        best = evaluations.loc[evaluations.groupby(["optimizer", "seed"])["y"].idxmin()]
        flagged = best[best["flooding_outside"] > 0.0]
        if len(flagged):
            print(f"flagged: the best decisions of {len(flagged)} of {len(best)} runs flood nodes outside the objective "
                  f"(up to {flagged['flooding_outside'].max():.3g}; column flooding_outside of evaluations.csv.gz); "
                  "SystemFlooding(weight) counts them")
    a = evaluations.attrs
    print(f"{a['runs_submitted']} runs simulated, {a['runs_skipped']} read back from {out / 'evaluations.csv.gz'}; "
          f"{a['wall_seconds']:.1f} s")
    print(f"wrote {out / 'evaluations.csv.gz'} and {out / 'runs.json'} (every run), {out / 'summary.csv'}, "
          f"{out / 'summary.md'}, {out / 'convergence.png'}")
    return 0


def uq_command(args: argparse.Namespace) -> int:
    """``stormbo uq``: the storm-ensemble experiment (:func:`stormbo.experiments.uq.run_uq`)."""
    import time
    from pathlib import Path

    from stormbo.experiments.uq import UQConfig, run_uq
    from stormbo.scenarios import UncertainTheta

    one_torch_thread()

    config = UQConfig(n_valves=args.valves, budget=args.budget, n_uniform=args.uniform, seed=args.seed, q=args.q,
                      risk_budget=args.risk_budget, risk_alpha=args.alpha)
    config.check()
    t0 = time.perf_counter()
    with UncertainTheta(storms=args.storms_csv, n_storms=args.storms, seed=args.seed,
                        max_workers=args.workers) as env:
        result = run_uq(env, out=args.out, config=config, log=lambda m: print(f"  {m}", flush=True))
    out = Path(args.out)
    n = result.noise
    print(f"{env.name}: {env.n_storms} storms x {len(result.valves)} valve positions, seed {args.seed}")
    print(f"  empirical std of the performance: {n['std_min']:.4f} (valve {n['valve_of_std_min']:.2f}) to "
          f"{n['std_max']:.4f} (valve {n['valve_of_std_max']:.2f}), median {n['std_median']:.4f}; "
          f"Brown-Forsythe p = {n['levene_p']:.2g}")
    print(f"  {'model':<8}{'sampling':<10}{'std_error':>10}{'coverage95':>12}   over the sampled openings")
    sampled = result.metrics_sampled.set_index(["model", "sampling"])
    for row in result.metrics.itertuples():
        line = f"  {row.model:<8}{row.sampling:<10}{row.std_error:>10.3f}{row.coverage95:>12.3f}"
        if (row.model, row.sampling) in sampled.index:
            m = sampled.loc[(row.model, row.sampling)]
            line += f"   {m['std_error']:.3f} / {m['coverage95']:.3f} ({int(m['n_valves'])} openings)"
        print(line)
    print(f"  {result.recommendation.text}")
    print(f"  {time.perf_counter() - t0:.1f} s; wrote {out / 'empirical.csv'}, {out / 'metrics.csv'}, "
          f"{out / 'fig6.png'}, {out / 'uq.json'}")
    return 0
