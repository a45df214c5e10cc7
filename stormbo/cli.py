"""Command line: ``stormbo COMMAND ...`` (also ``python -m stormbo``).

    stormbo scenarios
    stormbo simulate gamma --actions 0.34,1,0.21,0.2 [--plot out.png]
    stormbo optimize gamma --optimizer bo|ga|ga-paper|random --budget 30 --seed 0 --out DIR [--resume]
    stormbo compare gamma --optimizers bo,ga,random --seeds 30 --budget 30 [--workers K | --scheduler ADDR] --out DIR
    stormbo uq --out DIR [--storms 20] [--valves 101] [--budget 200] [--uniform 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="stormbo", description="Stormwater control by Bayesian optimization.")
    commands = parser.add_subparsers(dest="command", required=True)

    commands.add_parser("scenarios", help="list the scenarios with their controls and objectives")

    simulate = commands.add_parser("simulate", help="one decision against the uncontrolled network")
    simulate.add_argument("scenario", help="a name from `stormbo scenarios`")
    simulate.add_argument("--actions", required=True, help="comma-separated settings in [0, 1], one per control")
    simulate.add_argument("--plot", metavar="PNG", help="write depths and flows, controlled vs uncontrolled")

    optimize = commands.add_parser("optimize", help="search a scenario's best decision")
    optimize.add_argument("scenario", help="a name from `stormbo scenarios`")
    optimize.add_argument("--optimizer", default="bo", choices=list(OPTIMIZERS))
    optimize.add_argument("--budget", type=int, default=30, help="number of simulations (default 30)")
    optimize.add_argument("--seed", type=int, default=0)
    optimize.add_argument("--out", required=True, help="directory for history.csv, result.json, convergence.png")
    optimize.add_argument("--resume", action="store_true", help="continue the run found in --out")
    optimize.add_argument("--workers", type=int, default=None, help="simulation processes (default: cores)")

    comp = commands.add_parser("compare", help="many seeds x many optimizers on Dask, with tables and plots")
    comp.add_argument("scenario", help="a name from `stormbo scenarios`")
    comp.add_argument("--optimizers", default="bo,ga,random", help="comma-separated (default bo,ga,random)")
    comp.add_argument("--seeds", type=int, default=30, help="seeds 0..N-1 (default 30)")
    comp.add_argument("--budget", type=int, default=30, help="simulations per run (default 30)")
    where = comp.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, help="processes of the embedded Dask cluster")
    where.add_argument("--scheduler", default=None, help="address of a running Dask scheduler, tcp://HOST:PORT")
    comp.add_argument("--out", required=True, help="directory for the runs and the tables")

    uq = commands.add_parser("uq", help="uncertainty quantification under a storm ensemble (paper Fig. 6)")
    uq.add_argument("--out", required=True, help="directory for empirical.csv, metrics.csv, fig6.png, ...")
    uq.add_argument("--storms", type=int, default=20, help="size of the default storm ensemble (default 20)")
    uq.add_argument("--storms-csv", default=None, help="a storm ensemble CSV instead of the default one")
    uq.add_argument("--valves", type=int, default=101, help="valve positions of the empirical grid (default 101)")
    uq.add_argument("--budget", type=int, default=200, help="BO evaluations (default 200)")
    uq.add_argument("--uniform", type=int, default=200, help="uniform samples (default 200)")
    uq.add_argument("--seed", type=int, default=0)
    uq.add_argument("--q", type=int, default=1, help="BO batch size (default 1)")
    uq.add_argument("--workers", type=int, default=None, help="simulation processes (default: cores)")

    args = parser.parse_args(argv)
    try:
        if args.command == "scenarios":
            return scenarios()
        if args.command == "simulate":
            return simulate_command(args.scenario, args.actions, args.plot)
        if args.command == "optimize":
            return optimize_command(args)
        if args.command == "compare":
            return compare_command(args)
        if args.command == "uq":
            return uq_command(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"stormbo: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # SimulationError, ResumeError: the run's state is on disk
        print(f"stormbo: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    return 0  # pragma: no cover


OPTIMIZERS = {"bo": "BayesianOptimization", "ga": "GeneticAlgorithm", "ga-paper": "GeneticAlgorithm",
              "random": "RandomSearch", "tpe": "TPE (Optuna, the peers extra)"}


def make_env(name: str, **kwargs):
    from stormbo.envs import SCENARIOS

    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; one of {', '.join(SCENARIOS)}")
    return SCENARIOS[name](**kwargs)


def make_optimizer(name: str, objective, budget: int, seed: int, **kwargs):
    """An optimizer by its CLI name (``bo``, ``ga``, ``ga-paper``, ``random``, ``tpe``)."""
    if name not in OPTIMIZERS:
        raise ValueError(f"unknown optimizer {name!r}; one of {', '.join(OPTIMIZERS)}")
    if name == "bo":
        from stormbo.optim.bo import BayesianOptimization

        return BayesianOptimization(objective, budget, seed, **kwargs)
    from stormbo.optim import GeneticAlgorithm, RandomSearch

    if name == "tpe":
        from stormbo.optim.tpe import TPE

        return TPE(objective, budget, seed, **kwargs)
    if name == "random":
        return RandomSearch(objective, budget, seed, **kwargs)
    return GeneticAlgorithm(objective, budget, seed, preset="real" if name == "ga" else "paper", **kwargs)


def compare_command(args) -> int:
    from stormbo.benchmark import compare

    optimizers = [o.strip() for o in args.optimizers.split(",") if o.strip()]
    evaluations, summary = compare(args.scenario, optimizers, args.seeds, args.budget,
                                   client=args.scheduler, out=args.out, workers=args.workers)
    from pathlib import Path

    out = Path(args.out)
    print((out / "summary.md").read_text())
    a = evaluations.attrs
    print(f"{a['runs_submitted']} runs simulated, {a['runs_skipped']} read back from {out / 'runs'}; "
          f"{a['wall_seconds']:.1f} s")
    print(f"wrote {out / 'evaluations.csv'}, {out / 'summary.csv'}, {out / 'summary.md'}, {out / 'convergence.png'}")
    return 0


def uq_command(args) -> int:
    import time
    from pathlib import Path

    from stormbo.envs import UncertainTheta
    from stormbo.uq import UQConfig, run_uq

    config = UQConfig(n_valves=args.valves, budget=args.budget, n_uniform=args.uniform, seed=args.seed, q=args.q)
    config.check()
    storms = args.storms_csv
    t0 = time.perf_counter()
    with UncertainTheta(storms=storms, n_storms=args.storms, seed=args.seed, max_workers=args.workers) as env:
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


def optimize_command(args) -> int:
    from pathlib import Path

    from stormbo.plotting import plot_convergence

    with make_env(args.scenario, max_workers=args.workers) as env:
        optimizer = make_optimizer(args.optimizer, env, args.budget, args.seed, out=args.out, resume=args.resume)
        result = optimizer.run()
        baseline = env.uncontrolled()
        recommended = None
        if not np.array_equal(result.recommended_x, result.best_x):
            recommended = env(result.recommended_x).item()
    out = Path(args.out)
    fig = plot_convergence({args.optimizer: [result.history]}, title=f"{env.name}, seed {args.seed}")
    fig.savefig(out / "convergence.png", dpi=120, bbox_inches="tight")
    best = ", ".join(f"{c}={v:.4f}" for c, v in zip(env.controls, result.best_x))
    print(f"{env.name}, {args.optimizer}, seed {args.seed}, {args.budget} simulations")
    print(f"  best decision:  {best}")
    print(f"  performance:    {result.best_y:.6g} (uncontrolled {baseline:.6g}, "
          f"{100 * (result.best_y - baseline) / baseline:+.2f}%)")
    if recommended is not None:
        rec = ", ".join(f"{c}={v:.4f}" for c, v in zip(env.controls, result.recommended_x))
        print(f"  model's argmin: {rec} -> {recommended:.6g} (one more simulation, not in the budget)")
    print(f"  wrote {out / 'history.csv'}, {out / 'result.json'}, {out / 'convergence.png'}")
    return 0


def scenarios() -> int:
    from stormbo.envs import SCENARIOS

    for name, cls in SCENARIOS.items():
        env = cls()
        doc = (cls.__doc__ or "").strip().splitlines()[0]
        print(f"{name}: {doc}")
        print(f"  controls ({env.dim}): {', '.join(env.controls)}")
        if env.fixed:
            print(f"  fixed: {', '.join(f'{k}={v:g}' for k, v in env.fixed.items())}")
        print(f"  objective: {env.objective!r}\n")
    return 0


def simulate_command(name: str, actions: str, plot: str | None) -> int:
    from stormbo.envs import FlowExceedance, Flooding, LoadingExceedance

    env = make_env(name)
    try:
        x = np.array([float(a) for a in actions.split(",")])
    except ValueError:
        raise ValueError(f"--actions must be comma-separated numbers, got {actions!r}") from None
    env.check(x)
    controlled, uncontrolled = env.simulate(x), env.simulate(None)
    env.close()
    to_m3 = env.network.m3_per_s
    units = env.network.flow_units.lower()
    rows = [("performance (lower is better)", controlled.attrs["performance"], uncontrolled.attrs["performance"])]
    total_above = [0.0, 0.0]
    for term in env.objective.terms:
        if isinstance(term, FlowExceedance):
            col = f"flow {term.link}"
            rows.append((f"peak flow {term.link} ({units})", controlled[col].max(), uncontrolled[col].max()))
            above = [_integral(f, f[col] - term.threshold) * to_m3 for f in (controlled, uncontrolled)]
            rows.append((f"volume above {term.threshold:g} {units} at {term.link} (m3)", *above))
            total_above = [t + a for t, a in zip(total_above, above)]
        elif isinstance(term, LoadingExceedance):
            loads = [term.loading({r: f[r.label].to_numpy() for r in term.readings}) for f in (controlled, uncontrolled)]
            rows.append((f"peak load at {term.node} (kg/s)", loads[0].max(), loads[1].max()))
            mass = [_integral(f, load - term.threshold) for f, load in zip((controlled, uncontrolled), loads)]
            rows.append((f"load above {term.threshold:g} kg/s at {term.node} (kg)", *mass))
        elif isinstance(term, Flooding):
            col = f"flooding {term.node}"
            rows.append((f"flooding at {term.node} (m3)", *(_integral(f, f[col]) * to_m3 for f in (controlled, uncontrolled))))
    print(f"{env.name}: {', '.join(f'{c}={v:g}' for c, v in zip(env.controls, x))} vs uncontrolled")
    print(f"  {'':<44}{'controlled':>14}{'uncontrolled':>14}{'change':>10}")
    for label, a, b in rows:
        change = f"{100 * (a - b) / b:+.2f}%" if b else ""
        print(f"  {label:<44}{a:>14.6g}{b:>14.6g}{change:>10}")
    if total_above[1] > 0:
        cut = 100 * (1 - total_above[0] / total_above[1])
        print(f"  volume above the thresholds cut by {cut:.2f}%")
    if plot:
        from stormbo.plotting import plot_response

        plot_response(env, controlled, uncontrolled).savefig(plot, dpi=120, bbox_inches="tight")
        print(f"  plot: {plot}")
    return 0


def _integral(frame, values) -> float:
    """Time integral of max(values, 0) over the frame's steps (value x step seconds)."""
    seconds = np.diff(frame.index.to_numpy()).astype("timedelta64[ns]").astype(np.float64) / 1e9
    positive = np.maximum(np.asarray(values, dtype=np.float64), 0.0)
    return float(np.sum(positive[1:] * seconds))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
