"""Command line: ``stormbo COMMAND ...`` (also ``python -m stormbo``). It parses and prints;
the work is the library's::

    stormbo scenarios
    stormbo simulate gamma|PROBLEM.toml --actions 0.34,1,0.21,0.2 [--plot out.png]
    stormbo simulate epsilon --policy equal-filling --params 0.5,...  [--plot out.png]
    stormbo optimize gamma|PROBLEM.toml --optimizer bo|ga|ga-paper|random|tpe --budget 30 --seed 0 --out DIR
        [--resume] [--policy constant-flow|equal-filling|schedule|depth-rule] [OPTIONS OF THE OPTIMIZER]
    stormbo optimize uncertain-theta --optimizer risk-bo [--risk cvar] [--alpha 0.9] [--n-verify K] --out DIR
    stormbo compare gamma|PROBLEM.toml --optimizers bo,ga,random --seeds 30|1000-1029 --budget 30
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

import re
import sys
import warnings

from stormbo import THIRD_PARTY_WARNINGS


def quiet_third_party() -> None:
    """Ignore :data:`stormbo.THIRD_PARTY_WARNINGS` in this process and in the processes it spawns
    (Dask's and the env's workers inherit ``sys.warnoptions`` as ``-W`` options)."""
    for message, category in THIRD_PARTY_WARNINGS:
        warnings.filterwarnings("ignore", message=re.escape(message), category=category)
        option = f"ignore:{message}:{category.__name__}"
        if option not in sys.warnoptions:
            sys.warnoptions.append(option)


def main(argv: list[str] | None = None) -> int:
    """Run ``stormbo ARGV`` and return the exit code (0 done, 1 a run failed, 2 bad input)."""
    quiet_third_party()  # before anything imports gpytorch
    from stormbo.cli.decision import check_command, export_command, simulate_command
    from stormbo.cli.parser import _parse
    from stormbo.cli.runs import compare_command, optimize_command, scenarios_command, uq_command

    commands = {"scenarios": scenarios_command, "simulate": simulate_command, "optimize": optimize_command,
                "compare": compare_command, "uq": uq_command, "check": check_command, "export": export_command}
    try:
        args = _parse(list(sys.argv[1:] if argv is None else argv))
        return commands[args.command](args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"stormbo: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # SimulationError, ResumeError: the run's state is on disk
        print(f"stormbo: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
