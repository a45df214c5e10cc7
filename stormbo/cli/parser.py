"""The command line's arguments, parsed in two stages (:func:`_parse`): the command's own first
(a bad ``--budget`` is refused before torch is imported), then the options of the optimizers named."""

from __future__ import annotations

import argparse

from stormbo.validation import choice, integer, seed_list

PROBLEM_HELP = "a scenario from `stormbo scenarios` or a problem file (.toml)"
POLICY_HELP = ("a policy from `stormbo scenarios` (e.g. constant-flow, equal-filling) setting the controls during "
               "the run; the decision is then its parameters (default: static settings)")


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
    simulate.add_argument("--units", choices=["US", "SI"], default=None,
                          help="show US (ft, ft3, cfs) or SI (m, m3, cms) values (default: the model's own system)")

    check = commands.add_parser("check", help="simulate each control at its bounds: which change nothing?")
    check.add_argument("scenario", help=PROBLEM_HELP)
    check.add_argument("--policy", default=None, help=POLICY_HELP)

    export = commands.add_parser("export", help="write a decision into an .inp that SWMM alone runs")
    export.add_argument("scenario", help=PROBLEM_HELP)
    given = export.add_mutually_exclusive_group(required=True)
    given.add_argument("--actions", help="comma-separated settings in [0, 1], one per control")
    given.add_argument("--params", help="with --policy: its comma-separated parameters in [0, 1]")
    given.add_argument("--from", dest="run", metavar="RUN_DIR",
                       help="the recommended decision of a run of `stormbo optimize` (its result.json)")
    export.add_argument("--policy", default=None, help=POLICY_HELP)
    export.add_argument("--out", required=True, metavar="INP", help="the .inp to write")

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
    optimize.add_argument("--workers", type=int, default=None,
                          help="simulation processes (default: cores); with --scheduler local, the cluster's")
    optimize.add_argument("--scheduler", default=None,
                          help="simulate on a Dask cluster: the address of its scheduler (tcp://HOST:8786), or `local` "
                               "for an embedded one of --workers processes (default: the run's own processes)")
    optimize.add_argument("--policy", default=None, help=POLICY_HELP)
    optimize.add_argument("--timeout", type=float, default=None,
                          help="seconds one simulation may take at most (default: no limit)")
    optimize.add_argument("--no-check", action="store_true",
                          help="skip the check of the controls (`stormbo check`) before the run")
    _add_options(optimize, options)

    comp = commands.add_parser("compare", help="many seeds x many optimizers on Dask, with tables and plots")
    comp.add_argument("scenario", help=PROBLEM_HELP)
    comp.add_argument("--optimizers", default="bo,ga,random", help="comma-separated (default bo,ga,random)")
    comp.add_argument("--seeds", default="30",
                      help="N: seeds 0..N-1 (default 30); or seeds and ranges, e.g. 1000-1029 (held-out seeds)")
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
    if "-h" in argv or "--help" in argv:  # the help lists the options of the optimizers named
        from stormbo.optim.options import optimizer_options
        from stormbo.optim.registry import OPTIMIZERS

        parser({n: optimizer_options(n) for n in _names(argv, command) if n in OPTIMIZERS}).parse_args(argv)
    first, _ = parser().parse_known_args(argv)
    if command == "optimize":
        integer(first.budget, "--budget")
        integer(first.seed, "--seed", low=0)
    else:
        first.seeds = seeds(first.seeds)
        integer(first.budget, "--budget")
    from stormbo.optim.options import optimizer_options  # after the checks: stormbo.optim imports pandas
    from stormbo.optim.registry import OPTIMIZERS
    names = [choice(n, "optimizer", OPTIMIZERS) for n in _names(argv, command, first)]
    options = {n: optimizer_options(n) for n in names}  # imports the optimizers' classes (BO's: torch)
    args, unknown = parser(options).parse_known_args(argv)
    if unknown:
        raise ValueError(_not_an_option(unknown, names))
    given = {k[len("option "):]: v for k, v in vars(args).items() if k.startswith("option ")}
    args.options = {n: {o.name: given[o.name] for o in options[n] if o.name in given} for n in names}
    return args


def seeds(text: str) -> list[int]:
    """``--seeds``: ``N`` (seeds ``0 .. N-1``), or seeds and inclusive ranges (``1000-1029,1040``)."""
    if str(text).strip().isdigit():
        return list(range(integer(int(text), "--seeds")))
    return seed_list(text, "--seeds")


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
