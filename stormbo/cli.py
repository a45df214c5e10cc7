"""Command line: ``stormbo COMMAND ...`` (also ``python -m stormbo``). It parses and prints;
the work is the library's::

    stormbo scenarios
    stormbo simulate gamma|PROBLEM.toml --actions 0.34,1,0.21,0.2 [--plot out.png]
    stormbo simulate epsilon --policy equal-filling --params 0.5,...  [--plot out.png]
    stormbo optimize gamma|PROBLEM.toml --optimizer bo|ga|ga-paper|random|tpe --budget 30 --seed 0 --out DIR
        [--resume] [--policy constant-flow|equal-filling|schedule|depth-rule] [OPTIONS OF THE OPTIMIZER]
    stormbo optimize uncertain-theta --optimizer risk-bo [--risk cvar] [--alpha 0.9] [--n-verify K] --out DIR
    stormbo compare gamma|PROBLEM.toml --optimizers bo,ga,random --seeds 30 --budget 30
        [--workers K | --scheduler ADDR] --out DIR [OPTIONS OF THE OPTIMIZERS]
    stormbo uq --out DIR [--storms 20] [--valves 101] [--budget 200] [--uniform 200] [--seed 0]
               [--risk-budget 100] [--alpha 0.9]

The options of an optimizer are the keywords of its class (``--n-init`` for ``n_init``,
``--[no-]composite`` for a bool; :func:`stormbo.optim.options.optimizer_options`), listed by
``stormbo optimize --optimizer NAME --help``. The command line parses in two stages: its own
arguments first (a bad ``--budget`` or ``--seed`` is refused before torch is imported), then
the options of the optimizers named, whose classes it imports.
"""

from __future__ import annotations

import argparse
import re
import sys
import textwrap
import warnings

import numpy as np

from stormbo.validation import choice, integer

#: Third-party warnings the command line hides, ``(start of the message, category)``:
#: torch's deprecation of ``torch.jit.script``, raised when gpytorch is imported (a
#: DeprecationWarning up to torch 2.13, a FutureWarning from 2.14). Our own warnings show.
THIRD_PARTY_WARNINGS: tuple[tuple[str, type[Warning]], ...] = (
    ("`torch.jit.script` is deprecated", FutureWarning),
    ("`torch.jit.script` is deprecated", DeprecationWarning),
)

PROBLEM_HELP = "a scenario from `stormbo scenarios` or a problem file (.toml)"
POLICY_HELP = ("a policy from `stormbo scenarios` (e.g. constant-flow, equal-filling) setting the controls during "
               "the run; the decision is then its parameters (default: static settings)")


def quiet_third_party() -> None:
    """Ignore :data:`THIRD_PARTY_WARNINGS` in this process and in the processes it spawns
    (Dask's and the env's workers inherit ``sys.warnoptions`` as ``-W`` options)."""
    for message, category in THIRD_PARTY_WARNINGS:
        warnings.filterwarnings("ignore", message=re.escape(message), category=category)
        option = f"ignore:{message}:{category.__name__}"
        if option not in sys.warnoptions:
            sys.warnoptions.append(option)


def one_torch_thread() -> None:
    """Fit the surrogates on one torch thread, as the harness's workers do: GP fits of a
    few hundred points gain nothing from more, a busy machine loses much (an MLH-GP fit
    took 93 s on two threads beside simulations, 7 s on one), and a run is bit-reproducible
    only at a fixed thread count. A process-wide setting: the command line's, not the
    library's."""
    import torch

    torch.set_num_threads(1)


def parser(options: dict[str, list] | None = None) -> argparse.ArgumentParser:
    """The argument parser of ``stormbo``.

    Args:
        options: ``{optimizer name: its options}`` (:func:`stormbo.optim.options.optimizer_options`)
            of the optimizers named on the command line, added to ``optimize`` and ``compare``
            (the second stage of parsing); None: none (the first stage).
    """
    parser = argparse.ArgumentParser(prog="stormbo", description="Stormwater control by Bayesian optimization.")
    commands = parser.add_subparsers(dest="command", required=True)

    commands.add_parser("scenarios", help="list the scenarios with their controls and objectives")

    simulate = commands.add_parser("simulate", help="one decision against the uncontrolled network")
    simulate.add_argument("scenario", help=PROBLEM_HELP)
    simulate.add_argument("--actions", help="comma-separated settings in [0, 1], one per control")
    simulate.add_argument("--policy", default=None, help=POLICY_HELP)
    simulate.add_argument("--params", help="with --policy: its comma-separated parameters in [0, 1]")
    simulate.add_argument("--plot", metavar="PNG", help="write depths and flows, controlled vs uncontrolled")

    optimize = commands.add_parser("optimize", help="search a scenario's best decision",
                                   epilog="the options of the optimizer: stormbo optimize --optimizer NAME --help")
    optimize.add_argument("scenario", help=PROBLEM_HELP)
    optimize.add_argument("--optimizer", default="bo",
                          help="a name of stormbo.optim.OPTIMIZERS, e.g. bo (default), ga, ga-paper, random, tpe")
    optimize.add_argument("--budget", type=int, default=30, help="number of simulations (default 30)")
    optimize.add_argument("--seed", type=int, default=0)
    optimize.add_argument("--out", required=True, help="directory for history.csv, result.json, convergence.png")
    optimize.add_argument("--resume", action="store_true",
                          help="continue the run found in --out (also to a larger --budget)")
    optimize.add_argument("--workers", type=int, default=None, help="simulation processes (default: cores)")
    optimize.add_argument("--policy", default=None, help=POLICY_HELP)
    _add_options(optimize, options)

    comp = commands.add_parser("compare", help="many seeds x many optimizers on Dask, with tables and plots")
    comp.add_argument("scenario", help=PROBLEM_HELP)
    comp.add_argument("--optimizers", default="bo,ga,random", help="comma-separated (default bo,ga,random)")
    comp.add_argument("--seeds", type=int, default=30, help="seeds 0..N-1 (default 30)")
    comp.add_argument("--budget", type=int, default=30, help="simulations per run (default 30)")
    where = comp.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, help="processes of the embedded Dask cluster")
    where.add_argument("--scheduler", default=None, help="address of a running Dask scheduler, tcp://HOST:PORT")
    comp.add_argument("--out", required=True, help="directory for the runs and the tables")
    comp.epilog = "the options of the optimizers: stormbo compare --optimizers NAME,... --help"
    _add_options(comp, options)

    uq = commands.add_parser("uq", help="uncertainty quantification under a storm ensemble (paper Fig. 6)")
    uq.add_argument("--out", required=True, help="directory for empirical.csv, metrics.csv, fig6.png, ...")
    uq.add_argument("--storms", type=int, default=20, help="size of the default storm ensemble (default 20)")
    uq.add_argument("--storms-csv", default=None, help="a storm ensemble CSV instead of the default one")
    uq.add_argument("--valves", type=int, default=101, help="valve positions of the empirical grid (default 101)")
    uq.add_argument("--budget", type=int, default=200, help="BO evaluations (default 200)")
    uq.add_argument("--uniform", type=int, default=200, help="uniform samples (default 200)")
    uq.add_argument("--seed", type=int, default=0)
    uq.add_argument("--q", type=int, default=1, help="BO batch size (default 1)")
    uq.add_argument("--risk-budget", type=int, default=100,
                    help="simulations of risk-aware BO (CVaR), reported beside the grid (default 100; 0: skip)")
    uq.add_argument("--alpha", type=float, default=0.9, help="its risk level (default 0.9)")
    uq.add_argument("--workers", type=int, default=None, help="simulation processes (default: cores)")
    return parser


def _parse(argv: list[str]) -> argparse.Namespace:
    """The arguments of ``stormbo ARGV``, in two stages for ``optimize`` and ``compare``: the
    command's own (a bad ``--budget``, ``--seed``, ``--seeds`` or optimizer name is refused
    here, before torch is imported), then the options of the optimizers named
    (``args.options``: ``{optimizer: {keyword: value}}``, what the command line gave)."""
    command = next((a for a in argv if not a.startswith("-")), None)
    if command not in ("optimize", "compare"):
        return parser().parse_args(argv)
    from stormbo.optim.options import optimizer_options  # stormbo.optim: no torch
    from stormbo.optim.registry import OPTIMIZERS

    if "-h" in argv or "--help" in argv:  # the help lists the options of the optimizers named
        parser({n: optimizer_options(n) for n in _names(argv, command) if n in OPTIMIZERS}).parse_args(argv)
    first, _ = parser().parse_known_args(argv)
    if command == "optimize":
        integer(first.budget, "--budget")
        integer(first.seed, "--seed", low=0)
    else:
        integer(first.seeds, "--seeds")
        integer(first.budget, "--budget")
    names = [choice(n, "optimizer", OPTIMIZERS) for n in _names(argv, command, first)]
    options = {n: optimizer_options(n) for n in names}  # imports the optimizers' classes (BO's: torch)
    args, unknown = parser(options).parse_known_args(argv)
    if unknown:
        raise ValueError(_not_an_option(unknown, names))
    given = {k[len("option "):]: v for k, v in vars(args).items() if k.startswith("option ")}
    args.options = {n: {o.name: given[o.name] for o in options[n] if o.name in given} for n in names}
    return args


def _add_options(command: argparse.ArgumentParser, options: dict[str, list] | None) -> None:
    if options:  # the second stage: stormbo.optim imported (no torch)
        from stormbo.optim.options import add_arguments

        add_arguments(command, options)


def _names(argv: list[str], command: str, first: argparse.Namespace | None = None) -> list[str]:
    """The optimizers an ``optimize`` or ``compare`` command line names (or its default), from
    its first stage ``first`` (else, for its help, from ``--optimizer(s)`` alone)."""
    key = "optimizer" if command == "optimize" else "optimizers"
    if first is None:
        names = argparse.ArgumentParser(add_help=False)
        names.add_argument(f"--{key}", default="bo" if command == "optimize" else "bo,ga,random")
        first, _ = names.parse_known_args(argv)
    return [o.strip() for o in getattr(first, key).split(",") if o.strip()]


def _not_an_option(unknown: list[str], names: list[str]) -> str:
    """What to say of arguments no optimizer named takes: which optimizers take the first."""
    from stormbo.optim.options import takers

    shown, found = takers(unknown[0].split("=", 1)[0])
    if not found:
        return f"unrecognized arguments: {' '.join(unknown)}"
    return f"{shown} applies to --optimizer {' / '.join(found)} only, not {', '.join(names)}"


def main(argv: list[str] | None = None) -> int:
    """Run ``stormbo ARGV`` and return the exit code (0 done, 1 a run failed, 2 bad input)."""
    quiet_third_party()  # before anything imports gpytorch
    commands = {"scenarios": scenarios_command, "simulate": simulate_command, "optimize": optimize_command,
                "compare": compare_command, "uq": uq_command}
    try:
        args = _parse(list(sys.argv[1:] if argv is None else argv))
        return commands[args.command](args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"stormbo: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # SimulationError, ResumeError: the run's state is on disk
        print(f"stormbo: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1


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


def simulate_command(args: argparse.Namespace) -> int:
    """``stormbo simulate``: one decision's hydrologic summary against the uncontrolled
    network's (``stormbo.envs.summary.summarize``), and optionally the Fig. 3-style plot."""
    from stormbo.envs.summary import summarize

    flag, other = ("--params", "--actions") if args.policy else ("--actions", "--params")
    text = args.params if args.policy else args.actions
    if text is None:
        raise ValueError(f"give {flag}" + (f" (the parameters of the policy {args.policy})" if args.policy else
                                           " (or --policy NAME --params ...)"))
    if (args.actions if args.policy else args.params) is not None:
        raise ValueError(f"{other} does not apply " + ("with --policy: give --params" if args.policy else
                                                       "without --policy"))
    try:
        x = np.array([float(a) for a in text.split(",")])
    except ValueError:
        raise ValueError(f"{flag} must be comma-separated numbers, got {text!r}") from None
    with _make_env(args.scenario, args.policy) as env:
        env.check(x)
        controlled, uncontrolled = env.simulate(x), env.simulate(None)
    ours, base = summarize(env, controlled), summarize(env, uncontrolled)
    print(f"{env.name}{_policy_name(env)}: {_decision(env, x, '{:g}')} vs uncontrolled")
    width = max(44, *(len(label) + 2 for label in ours.index))
    print(f"  {'':<{width}}{'controlled':>14}{'uncontrolled':>14}{'change':>10}")
    for label, a in ours.items():
        b = base[label]
        change = f"{100 * (a - b) / b:+.2f}%" if b else ""
        print(f"  {label:<{width}}{a:>14.6g}{b:>14.6g}{change:>10}")
    plot = args.plot
    if plot:
        from stormbo.plotting import plot_response

        plot_response(env, controlled, uncontrolled).savefig(plot, dpi=120, bbox_inches="tight")
        print(f"  plot: {plot}")
    return 0


def optimize_command(args: argparse.Namespace) -> int:
    """``stormbo optimize``: one run, persisted in ``--out`` (resumable, extendable)."""
    from pathlib import Path

    import matplotlib.pyplot as plt

    from stormbo.optim import make_optimizer
    from stormbo.plotting import plot_convergence

    one_torch_thread()
    options = args.options[args.optimizer]
    with _make_env(args.scenario, args.policy, max_workers=args.workers) as env:
        optimizer = make_optimizer(args.optimizer, env, args.budget, args.seed, out=args.out, resume=args.resume,
                                   **options)
        result = optimizer.run()
        n_simulated = optimizer.last_evaluations.n_simulated
        baseline = env.uncontrolled()
        recommended = _recommendation(env, result)
    out = Path(args.out)
    fig = plot_convergence({args.optimizer: [result.history]}, title=f"{env.name}, seed {args.seed}")
    fig.savefig(out / "convergence.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    print(f"{env.name}{_policy_name(env)}, {args.optimizer}, seed {args.seed}, {args.budget} simulations "
          f"({n_simulated} run now, {args.budget - n_simulated} read back from {out / 'evaluations.csv'})")
    print(f"  best decision:  {_decision(env, result.best_x)}")
    print(f"  performance:    {result.best_y:.6g} (uncontrolled {baseline:.6g}, "
          f"{100 * (result.best_y - baseline) / baseline:+.2f}%)")
    if recommended is not None:
        print(f"  recommended:    {recommended}")
    print(f"  wrote {out / 'history.csv'}, {out / 'result.json'}, {out / 'convergence.png'}")
    return 0


def _make_env(scenario: str, policy: str | None, **options):
    """The scenario's (or problem file's) env, under ``policy`` (a name of
    ``stormbo.control.POLICIES``) when given."""
    from stormbo.scenarios import make_env

    if policy is None:
        return make_env(scenario, **options)
    from stormbo.control import POLICIES, with_policy

    if policy not in POLICIES:  # before building anything
        raise ValueError(f"unknown policy {policy!r}; one of {', '.join(POLICIES)}")
    return with_policy(make_env(scenario, max_workers=0), policy, **options)


def _policy_name(env) -> str:
    return "" if getattr(env, "held", True) else f" under {env.policy.name}"


def _decision(env, x: np.ndarray, form: str = "{:.4f}") -> str:
    names = env.controls if getattr(env, "held", True) else [f"p{j}" for j in range(len(x))]
    return ", ".join(f"{c}={form.format(v)}" for c, v in zip(names, x))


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
    X = result.history.filter(regex=r"^x_\d+$").to_numpy()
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
    evaluations, _ = compare(args.scenario, optimizers, args.seeds, args.budget, client=args.scheduler,
                             out=args.out, workers=args.workers, options={n: o for n, o in args.options.items() if o})
    out = Path(args.out)
    print((out / "summary.md").read_text())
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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
