r"""The rain and the dates of a problem file: its ``[storm]`` table and its ``start`` and ``end``.

A ``[storm]`` table gives the run one storm, or an ensemble of them, on the network's rain
gages (default: every gage; ``gage = "RG1"`` or a list names them)::

    [storm]                            # one of design, event, ensemble
    design = { depth = 2.5, kind = "II", duration_hours = 6 }   # an SCS design storm
    gage = "RG1"                       # optional
    drain_hours = 12                   # optional: simulated hours after the storm

    [storm]
    event = "storm_2021.csv"           # a CSV of time, intensity (relative to the file)

    [storm]
    ensemble = "storms.csv"            # StormEnsemble.to_csv's file: each evaluation under one storm
    seed = 0                           # of the storm draws

Depths are in the gage's units (in or mm), intensities per hour. ``start`` and ``end``
(``"MM/DD/YYYY HH:MM[:SS]"`` or ``"YYYY-MM-DD HH:MM[:SS]"``) set the simulation's
``START_DATE``/``START_TIME`` (and the report's start) and ``END_DATE``/``END_TIME``; a storm
ends the run ``drain_hours`` after the rain unless ``end`` is given.
"""

from __future__ import annotations

import datetime as dt
import os
import shutil
import tempfile
import weakref
from pathlib import Path
from typing import Any, Callable

import numpy as np

from stormbo.engine.inp import set_option
from stormbo.storms.ensemble import StormEnsemble
from stormbo.storms.events import read_event
from stormbo.storms.hyetographs import scs_hyetograph

__all__ = ["STORM_KEYS", "DESIGN_KEYS", "parse_time", "rain_and_dates"]

#: The keys of a ``[storm]`` table: ``key -> what it holds``.
STORM_KEYS = {
    "design": "an SCS design storm: a table of depth, and optionally kind, duration_hours, step_minutes",
    "event": "a CSV of time, intensity (relative to the file): one recorded or designed event",
    "ensemble": "a storm ensemble CSV (StormEnsemble.to_csv): each evaluation under one of its storms",
    "gage": "the rain gage id(s) the storm falls on (default: every gage of the network)",
    "drain_hours": "simulated hours after the storm (default 12)",
    "seed": "with ensemble: the seed of the storm draws (default 0)",
}
#: The keys of ``design``: the arguments of :func:`stormbo.storms.hyetographs.scs_hyetograph`.
DESIGN_KEYS = ("depth", "kind", "duration_hours", "step_minutes")
_FORMATS = ("%m/%d/%Y %H:%M:%S", "%m/%d/%Y %H:%M", "%Y-%m-%d %H:%M:%S", "%Y-%m-%d %H:%M", "%Y-%m-%dT%H:%M:%S",
            "%Y-%m-%dT%H:%M", "%m/%d/%Y", "%Y-%m-%d")


def parse_time(text: Any) -> dt.datetime:
    """A date-time of a problem file (a TOML date-time too); a ValueError naming the formats."""
    if isinstance(text, dt.datetime):
        return text
    if isinstance(text, dt.date):
        return dt.datetime(text.year, text.month, text.day)
    for fmt in _FORMATS:
        try:
            return dt.datetime.strptime(str(text).strip(), fmt)
        except ValueError:
            continue
    raise ValueError(f"expected a date-time 'MM/DD/YYYY HH:MM[:SS]' or 'YYYY-MM-DD HH:MM[:SS]', got {text!r}")


def rain_and_dates(inp: str, storm: dict | None, start: Any, end: Any, base: Path,
                   error: Callable[[str, str | None, str | None], Exception]) -> tuple[str, dict, Callable]:
    r"""The network a problem file's runs read, with its storm and dates, and what the env needs.

    Args:
        inp: The network's path.
        storm: The ``[storm]`` table, or None.
        start, end: The ``start`` and ``end`` keys, or None.
        base: The problem file's folder (event and ensemble paths are relative to it).
        error: ``error(message, table, key)`` makes the exception to raise (a ProblemError).

    Returns:
        ``(path, ensemble, keep)``: the ``.inp`` to run (``inp`` itself when nothing changes, else a
        private copy); ``ensemble``, the keyword arguments of a
        :class:`~stormbo.envs.StormEnsembleEnv` (empty for one storm or none); and
        ``keep(env)``, which ties the copy's folder to the env's lifetime.
    """
    if storm is None and start is None and end is None:
        return inp, {}, lambda env: None
    tmp = tempfile.mkdtemp(prefix="stormbo-problem-")
    path = Path(tmp) / Path(inp).name
    lines = Path(inp).read_text(errors="replace").splitlines()
    for key, value in (("start", start), ("end", end)):
        if value is not None:
            try:
                when = parse_time(value)
            except ValueError as exc:
                raise error(str(exc), None, key) from None
            prefix = "START" if key == "start" else "END"
            lines = set_option(lines, f"{prefix}_DATE", when.strftime("%m/%d/%Y"))
            lines = set_option(lines, f"{prefix}_TIME", when.strftime("%H:%M:%S"))
            if key == "start":
                lines = set_option(set_option(lines, "REPORT_START_DATE", when.strftime("%m/%d/%Y")),
                                   "REPORT_START_TIME", when.strftime("%H:%M:%S"))
    if start is not None and end is not None and parse_time(end) <= parse_time(start):
        raise error(f"the end {end!r} is not after the start {start!r}", None, "end")
    path.write_text("\n".join(lines) + "\n")

    def keep(env: Any) -> None:
        weakref.finalize(env, shutil.rmtree, tmp, ignore_errors=True)

    if storm is None:
        return str(path), {}, keep
    ensemble, options = _storms(storm, base, error)
    drain = None if end is not None else options["drain_hours"]
    if ensemble.n_storms > 1 or "ensemble" in storm:
        return str(path), {"storms": ensemble, "seed": options["seed"], "gages": options["gage"],
                           "drain_hours": drain}, keep
    try:
        ensemble.write_inp(path, path.with_name("storm_" + path.name), 0, options["gage"], drain)
    except ValueError as exc:
        raise error(str(exc), "storm", "gage") from None
    os.replace(path.with_name("storm_" + path.name), path)
    return str(path), {}, keep


def _storms(storm: Any, base: Path, error: Callable) -> tuple[StormEnsemble, dict]:
    if not isinstance(storm, dict):
        raise error(f"expected a [storm] table, got {storm!r}", None, "storm")
    for key in storm:
        if key not in STORM_KEYS:
            raise error(f"unknown key; a [storm] table has {', '.join(STORM_KEYS)}", "storm", key)
    given = [k for k in ("design", "event", "ensemble") if k in storm]
    if len(given) != 1:
        raise error(f"give one of design, event, ensemble (got {given or 'none'})", "storm", None)
    kind = given[0]
    gage = storm.get("gage")
    if gage is not None and not (isinstance(gage, str) or isinstance(gage, list)
                                 and gage and all(isinstance(g, str) for g in gage)):
        raise error(f"expected a gage id or a list of them, got {gage!r}", "storm", "gage")
    drain = storm.get("drain_hours", 12.0)
    if isinstance(drain, bool) or not isinstance(drain, (int, float)) or not (np.isfinite(drain) and drain > 0):
        raise error(f"expected a number of hours > 0, got {drain!r}", "storm", "drain_hours")
    seed = storm.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise error(f"expected an integer >= 0, got {seed!r}", "storm", "seed")
    options = {"gage": gage, "drain_hours": float(drain), "seed": seed}
    value = storm[kind]
    try:
        if kind == "design":
            if not isinstance(value, dict) or "depth" not in value:
                raise ValueError(f"expected a table with depth (and {', '.join(DESIGN_KEYS[1:])}), got {value!r}")
            unknown = [k for k in value if k not in DESIGN_KEYS]
            if unknown:
                raise ValueError(f"unknown keys {unknown}; a design storm has {', '.join(DESIGN_KEYS)}")
            step = value.get("step_minutes", 5)
            rain = scs_hyetograph(value["depth"], value.get("kind", "II"), value.get("duration_hours", 24.0), step)
            return StormEnsemble(rain, step, names=("design",)), options
        if not isinstance(value, str):
            raise ValueError(f"expected a CSV path (string), got {value!r}")
        csv = (base / Path(value).expanduser()).resolve()
        if not csv.is_file():
            raise ValueError(f"no such file: {csv}")
        if kind == "event":
            start, rain, step = read_event(csv)
            return StormEnsemble(np.concatenate([np.zeros(start // step), rain]), step, names=(csv.stem,)), options
        return StormEnsemble.from_csv(csv), options
    except (TypeError, ValueError) as exc:
        raise error(str(exc), "storm", kind) from None
