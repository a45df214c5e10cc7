"""The line every benchmark prints first: the date, the machine and the command of its figures.

A measured figure is quoted with these (docs/measurements.md): the same command on another
machine, or beside another job, gives other seconds; ratios measured side by side in one run
are what carry over.
"""

import datetime
import os
import shlex
import sys

from stormbo.optim.log import environment


def header() -> str:
    """``# <date> UTC | <CPU>, <n> cores, load <1-min load> | Python, torch, botorch, swmm-toolkit | <command>``."""
    env = environment()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    versions = ", ".join(f"{k} {env['packages'].get(k)}" for k in ("torch", "botorch", "swmm-toolkit"))
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d")
    command = shlex.join(["python", *sys.argv])
    return (f"# {now} | {env['cpu']}, {os.cpu_count()} cores, load {load:.2f} | Python {env['python']}, {versions} "
            f"| {command}")
