r"""Reading and editing ``.inp`` text, without the engine: every text access to a network.

SWMM's input format is sections (``[OPTIONS]``, ``[TIMESERIES]``, ...) of whitespace-separated
tokens, ``;`` starting a comment. This module reads the ids a network declares and what in it
would switch a link by itself, pump depths and ``[CONTROLS]`` rules (:func:`read_network`), and
writes edited copies (:func:`write_rain`: a rain gage reading a new series, the simulation's
end moved; :func:`private_copy` with :func:`set_option` or
:func:`cap_column`, for scenarios whose shipped file needs a change); it never writes the
file it reads. Pure Python.
"""

from __future__ import annotations

import datetime as dt
import importlib.util
import math
import os
import re
import shutil
import tempfile
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from stormbo.engine.errors import SimulationError

__all__ = ["Network", "read_network", "write_rain", "sections", "tokens", "set_end", "hhmm", "private_copy", "self_contained",
           "set_option", "cap_column", "resolve_inp"]

_LINK_SECTIONS = {"CONDUITS": "conduit", "ORIFICES": "orifice", "WEIRS": "weir",
                  "PUMPS": "pump", "OUTLETS": "outlet"}
_NODE_SECTIONS = {"JUNCTIONS": "junction", "OUTFALLS": "outfall", "STORAGE": "storage",
                  "DIVIDERS": "divider"}
_M3_PER_S = {"CFS": 0.0283168, "GPM": 6.30902e-5, "MGD": 0.0438126, "CMS": 1.0, "LPS": 1e-3, "MLD": 0.0115741}
_DATE = re.compile(r"^(\d{1,2})/(\d{1,2})/(\d{4})$")


# --- reading ----------------------------------------------------------------------------

@dataclass
class Network:
    r"""The ids an ``.inp`` declares, read as text (no engine, no files written).

    Attributes:
        links: ``{link id: type}``, type one of conduit, orifice, weir, pump, outlet.
        nodes: ``{node id: type}``, type one of junction, outfall, storage, divider.
        pollutants: Pollutant ids.
        link_nodes: ``{link id: (from node, to node)}``.
        flow_units: ``FLOW_UNITS`` of ``[OPTIONS]`` (SWMM's default: CFS).
        threads: ``THREADS`` of ``[OPTIONS]`` (SWMM's default: 1).
        pump_switches: ``{pump id: (startup depth, shutoff depth)}`` for the pumps of
            ``[PUMPS]`` with a depth > 0: SWMM switches them itself (on above start-up,
            off below shut-off), whatever setting they were given.
        rules: ``{link id: [rule ids]}``: the ``[CONTROLS]`` rules whose actions
            (``THEN`` / ``ELSE`` / their ``AND``) set the link's status or setting.
    """

    links: dict[str, str]
    nodes: dict[str, str]
    pollutants: list[str]
    link_nodes: dict[str, tuple[str, str]]
    flow_units: str = "CFS"
    threads: int = 1
    pump_switches: dict[str, tuple[float, float]] = field(default_factory=dict)
    rules: dict[str, list[str]] = field(default_factory=dict)

    def overrides(self, link: str) -> list[str]:
        """What in the file would change ``link``'s setting during a run, in words
        (e.g. ``"rule R1 of [CONTROLS]"``); empty when nothing would."""
        found = [f"rule {rule} of [CONTROLS]" for rule in self.rules.get(link, [])]
        if link in self.pump_switches:
            on, off = self.pump_switches[link]
            found.append(f"its start-up/shut-off depths {on:g}/{off:g} of [PUMPS]")
        return found

    @property
    def length_units(self) -> str:
        """``"ft"`` for US flow units, ``"m"`` for SI ones (SWMM's convention)."""
        return "ft" if self.flow_units in ("CFS", "GPM", "MGD") else "m"

    @property
    def volume_unit(self) -> str:
        """``"ft3"`` for US flow units, ``"m3"`` for SI ones."""
        return "ft3" if self.length_units == "ft" else "m3"

    @property
    def m3_per_s(self) -> float:
        """Cubic metres per second in one flow unit."""
        return _M3_PER_S[self.flow_units]


def read_network(inp: str | os.PathLike) -> Network:
    r"""Read the link, node and pollutant ids of an ``.inp`` file.

    Args:
        inp: Path of the ``.inp``.

    Returns:
        The :class:`Network`.
    """
    links, nodes, pollutants, link_nodes = {}, {}, [], {}
    flow_units, threads = "CFS", 1
    switches, rules = {}, {}
    section, rule, acting = None, None, False
    with open(inp, errors="replace") as f:
        for raw in f:
            line = raw.split(";", 1)[0].strip()
            if not line:
                continue
            if line.startswith("["):
                section = line.strip("[] \t").upper()
                continue
            words = line.split()
            if section in _LINK_SECTIONS:
                links[words[0]] = _LINK_SECTIONS[section]
                if len(words) >= 3:
                    link_nodes[words[0]] = (words[1], words[2])
                if section == "PUMPS":
                    depths = tuple(_number(w) for w in (words[5:7] + ["0", "0"])[:2])
                    if any(d > 0.0 for d in depths):
                        switches[words[0]] = depths
            elif section == "CONTROLS":
                rule, acting = _rule_line(words, rule, acting, rules)
            elif section in _NODE_SECTIONS:
                nodes[words[0]] = _NODE_SECTIONS[section]
            elif section == "POLLUTANTS":
                pollutants.append(words[0])
            elif section == "OPTIONS" and words[0].upper() == "FLOW_UNITS" and len(words) > 1:
                flow_units = words[1].upper()
            elif section == "OPTIONS" and words[0].upper() == "THREADS" and len(words) > 1:
                threads = int(float(words[1])) if words[1].replace(".", "", 1).isdigit() else 1
    return Network(links, nodes, pollutants, link_nodes, flow_units, threads, switches, rules)


_ACTION_OBJECTS = ("PUMP", "ORIFICE", "WEIR", "OUTLET", "CONDUIT")


def _rule_line(words: list[str], rule: str | None, acting: bool, rules: dict) -> tuple[str | None, bool]:
    """Follow one line of ``[CONTROLS]``: ``RULE id`` starts a rule, ``IF`` its conditions,
    ``THEN`` / ``ELSE`` its actions (an ``AND`` continues whichever came last); an action on
    a link is recorded in ``rules``. Returns the current rule and whether in actions."""
    key = words[0].upper()
    if key == "RULE":
        return (words[1] if len(words) > 1 else ""), False
    if key in ("IF", "PRIORITY", "VARIABLE", "EXPRESSION"):
        return rule, False
    if key in ("THEN", "ELSE"):
        acting = True
    elif key not in ("AND", "OR"):
        return rule, acting
    if acting and rule is not None and len(words) >= 3 and words[1].upper() in _ACTION_OBJECTS:
        named = rules.setdefault(words[2], [])
        if rule not in named:
            named.append(rule)
    return rule, acting


def _number(word: str) -> float:
    try:
        return float(word)
    except ValueError:
        return 0.0


def tokens(line: str) -> list[str]:
    """The whitespace-separated tokens of a line, its ``;`` comment removed."""
    return line.split(";", 1)[0].split()


def sections(lines: Sequence[str]) -> dict[str, list[int]]:
    """``{SECTION: indices of its content lines}`` (headers excluded, comments included)."""
    found, current = {}, None
    for i, line in enumerate(lines):
        s = line.strip()
        if s.startswith("["):
            current = s.strip("[] \t").upper()
            found.setdefault(current, [])
            continue
        if current is not None:
            found[current].append(i)
    return found


def hhmm(minutes: float) -> str:
    """Minutes as SWMM's ``H:MM`` (e.g. ``90 -> "1:30"``), rounded to the minute."""
    minutes = int(round(minutes))
    return f"{minutes // 60}:{minutes % 60:02d}"


# --- editing ----------------------------------------------------------------------------

def set_end(lines: Sequence[str], minutes_after_start: float) -> list[str]:
    r"""Lines with ``END_DATE`` / ``END_TIME`` set to the start plus ``minutes_after_start``.

    Existing options are replaced in place; missing ones are inserted after ``START_DATE``.

    Args:
        lines: The ``.inp``'s lines (not modified).
        minutes_after_start: Length of the simulation in minutes.

    Returns:
        The edited lines.

    Raises:
        ValueError: no (readable) ``START_DATE``.
    """
    options = {}
    for i, line in enumerate(lines):
        words = tokens(line)
        if len(words) >= 2 and words[0].upper() in ("START_DATE", "START_TIME", "END_DATE", "END_TIME"):
            options[words[0].upper()] = (i, words[1])
    if "START_DATE" not in options:
        raise ValueError("the network has no START_DATE option")
    m = _DATE.match(options["START_DATE"][1])
    if not m:
        raise ValueError(f"unreadable START_DATE {options['START_DATE'][1]!r} (expected MM/DD/YYYY)")
    start = dt.datetime(int(m.group(3)), int(m.group(1)), int(m.group(2)))
    if "START_TIME" in options:
        parts = [int(p) for p in options["START_TIME"][1].split(":")] + [0, 0]
        start += dt.timedelta(hours=parts[0], minutes=parts[1], seconds=parts[2])
    end = start + dt.timedelta(minutes=minutes_after_start)
    values = {"END_DATE": end.strftime("%m/%d/%Y"), "END_TIME": end.strftime("%H:%M:%S")}
    lines = list(lines)
    for key, value in values.items():  # replace first, then insert (indices stay valid)
        if key in options:
            lines[options[key][0]] = f"{key:<20} {value}"
    missing = [f"{key:<20} {value}" for key, value in values.items() if key not in options]
    at = options["START_DATE"][0] + 1
    return lines[:at] + missing + lines[at:]


def write_rain(
    base_inp: str | os.PathLike,
    path: str | os.PathLike,
    intensity: Sequence[float],
    step_minutes: int,
    gage: str = "1",
    drain_hours: float | None = 12.0,
) -> Path:
    r"""Write a copy of ``base_inp`` whose rain gage ``gage`` reads the hyetograph ``intensity``.

    The gage's TIMESERIES is replaced by the series (one point per step, value held over
    the step, a final 0), the gage's format set to INTENSITY and its interval to
    ``step_minutes`` (SWMM requires the interval of an INTENSITY/VOLUME gage to match its
    series' steps), and ``END_DATE``/``END_TIME`` set to the start plus the storm plus
    ``drain_hours`` (None keeps the network's own end). Everything else is kept, line by
    line. The series times are hours:minutes from the start of the simulation.

    Args:
        base_inp: The network (read, never written).
        path: Where to write the copy.
        intensity: ``n_steps`` intensities (the gage's units per hour).
        step_minutes: Length of a step in whole minutes.
        gage: Id of the rain gage to rewrite; it must read a TIMESERIES.
        drain_hours: Simulated hours after the storm, > 0, or None.

    Returns:
        The path written.

    Raises:
        ValueError: no such gage, a gage without a TIMESERIES, no [RAINGAGES] or
            [TIMESERIES] section, or a bad ``drain_hours``.
    """
    lines = Path(base_inp).read_text().splitlines()
    found = sections(lines)
    if "RAINGAGES" not in found or "TIMESERIES" not in found:
        raise ValueError(f"{base_inp} has no [RAINGAGES] or [TIMESERIES] section")
    series = None
    for i in found["RAINGAGES"]:
        words = tokens(lines[i])
        if words and words[0] == gage:
            if len(words) < 6 or words[4].upper() != "TIMESERIES":
                raise ValueError(f"rain gage {gage!r} of {base_inp} does not read a TIMESERIES")
            series = words[5]
            lines[i] = f"{gage:<16} INTENSITY {hhmm(step_minutes):<8} {words[3]:<8} TIMESERIES {series}"
    if series is None:
        raise ValueError(f"no rain gage {gage!r} in {base_inp}")
    keep = [i for i in found["TIMESERIES"] if not (tokens(lines[i]) and tokens(lines[i])[0] == series)]
    new_series = [f"{series:<16} {hhmm(k * step_minutes):<10} {float(v)!r}" for k, v in enumerate(intensity)]
    new_series.append(f"{series:<16} {hhmm(len(intensity) * step_minutes):<10} 0.0")
    body = [lines[i] for i in keep]
    first = min(found["TIMESERIES"]) if found["TIMESERIES"] else None
    in_series, out = set(found["TIMESERIES"]), []
    for i, line in enumerate(lines):
        if i in in_series:
            if i == first:
                out.extend(body + new_series)
            continue
        out.append(line)
        if first is None and line.strip().upper() == "[TIMESERIES]":
            out.extend(new_series)
    if drain_hours is not None:
        if not (math.isfinite(drain_hours) and drain_hours > 0):
            raise ValueError(f"drain_hours must be > 0 or None, got {drain_hours!r}")
        out = set_end(out, len(intensity) * step_minutes + drain_hours * 60.0)
    path = Path(path)
    path.write_text("\n".join(out) + "\n")
    return path


# --- private copies -------------------------------------------------------------------

def resolve_inp(inp: str) -> str:
    """The path of an ``.inp``: ``"pystorms:NAME"`` names a network shipped with pystorms,
    found on the machine that runs it (so a task runs on any cluster worker)."""
    if inp.startswith("pystorms:"):
        spec = importlib.util.find_spec("pystorms")  # without importing pystorms (pyswmm)
        if spec is None or spec.origin is None:
            raise SimulationError("pystorms is not installed on this machine")
        return str(Path(spec.origin).parent / "networks" / f"{inp.split(':', 1)[1]}.inp")
    return inp


def private_copy(inp: str, edit: Callable[[list[str]], list[str]], owner: object) -> str:
    r"""Write ``edit(lines of inp)`` to a private temporary file that lives as long as ``owner``.

    Args:
        inp: Path of the network, or ``"pystorms:NAME"``.
        edit: Lines in, edited lines out.
        owner: The object whose lifetime the copy shares.

    Returns:
        The path of the copy.
    """
    source = Path(resolve_inp(inp))
    tmp = tempfile.mkdtemp(prefix="stormbo-copy-")
    weakref.finalize(owner, shutil.rmtree, tmp, ignore_errors=True)
    path = Path(tmp) / source.name
    path.write_text("\n".join(edit(source.read_text().splitlines())) + "\n")
    return str(path)


def self_contained(lines: Sequence[str]) -> bool:
    """Whether a network names no file of its own: no ``FILE`` entry (a rain gage's, a time
    series') and nothing in a ``[FILES]`` section; such a network can be simulated from its text alone."""
    where = sections(lines)
    if any(tokens(lines[i]) for i in where.get("FILES", [])):
        return False
    return not any(word.upper() == "FILE" for line in lines for word in tokens(line))


def set_option(lines: Sequence[str], key: str, value: str) -> list[str]:
    """Lines with the ``[OPTIONS]`` entry ``key`` set to ``value`` (added if missing)."""
    lines, options = list(lines), sections(lines).get("OPTIONS")
    if options is None:
        raise ValueError("the network has no [OPTIONS] section")
    for i in options:
        words = tokens(lines[i])
        if words and words[0].upper() == key.upper():
            lines[i] = f"{key:<20} {value}"
            return lines
    return lines[: options[0]] + [f"{key:<20} {value}"] + lines[options[0]:]


def cap_column(lines: Sequence[str], section: str, column: int, cap: float) -> tuple[list[str], list[str]]:
    r"""Lines with values above ``cap`` in column ``column`` of a section's rows set to ``cap``.

    Args:
        lines: The ``.inp``'s lines.
        section: Section name without brackets, e.g. ``"INFILTRATION"``.
        column: Token index (0 is the row's id).
        cap: The largest value kept.

    Returns:
        The edited lines and the ids of the rows changed.
    """
    lines, changed = list(lines), []
    for i in sections(lines).get(section.upper(), []):
        words = tokens(lines[i])
        if len(words) > column and float(words[column]) > cap:
            words[column] = repr(float(cap))
            lines[i] = "  ".join(words)
            changed.append(words[0])
    return lines, changed
