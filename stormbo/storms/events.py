r"""One recorded or designed rain event of your own, read from a CSV of ``time, intensity``
(:func:`read_event`; :meth:`stormbo.storms.ensemble.StormEnsemble.from_events` makes an ensemble of
several). Times are minutes from the start, ``H:MM[:SS]``, or date-times; the steps must be
equal and a whole number of minutes.
"""

from __future__ import annotations

import csv
import datetime as dt
import math
from pathlib import Path

import numpy as np

__all__ = ["read_event"]


def read_event(path: Path) -> tuple[int, np.ndarray, int]:
    """``(start minute, intensities, step minutes)`` of one event CSV."""
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r and any(c.strip() for c in r)]
    if rows and _minutes(rows[0][0]) is None:
        rows = rows[1:]  # a header
    if len(rows) < 1:
        raise ValueError(f"{path}: no rows of time, intensity")
    times, values = [], []
    for n, row in enumerate(rows, start=1):
        t = _minutes(row[0]) if len(row) >= 2 else None
        try:
            v = float(row[1]) if t is not None else math.nan
        except ValueError:
            v = math.nan
        if t is None or not math.isfinite(v) or v < 0:
            raise ValueError(f"{path}: row {n} {row!r} is not 'time, intensity' with a finite intensity >= 0")
        times.append(t)
        values.append(v)
    absolute = isinstance(times[0], dt.datetime)
    if absolute != all(isinstance(t, dt.datetime) for t in times):
        raise ValueError(f"{path}: mixes date-times and times from the start")
    minutes = ([(t - times[0]).total_seconds() / 60.0 for t in times] if absolute else [float(t) for t in times])
    steps = np.diff(minutes) if len(minutes) > 1 else np.array([60.0])
    step = float(steps[0])
    if step <= 0 or step != round(step) or not np.all(steps == step):
        raise ValueError(f"{path}: times must increase by one whole number of minutes, got steps {sorted(set(steps))}")
    start = minutes[0]
    if start < 0 or start % step:
        raise ValueError(f"{path}: the first time ({start:g} min) must be >= 0 and a multiple of the step ({step:g})")
    return int(start), np.array(values, dtype=np.float64), int(step)


def _minutes(text: str) -> float | dt.datetime | None:
    """A time cell as minutes from the start (number or ``H:MM[:SS]``), a date-time, or None."""
    text = text.strip()
    try:
        return float(text)
    except ValueError:
        pass
    parts = text.split(":")
    if 2 <= len(parts) <= 3 and all(p.isdigit() for p in parts):
        h, m, sec = (int(p) for p in parts + ["0"] * (3 - len(parts)))
        return h * 60.0 + m + sec / 60.0
    for fmt in ("%Y-%m-%d %H:%M:%S", "%Y-%m-%d %H:%M", "%Y-%m-%dT%H:%M:%S", "%Y-%m-%dT%H:%M",
                "%m/%d/%Y %H:%M:%S", "%m/%d/%Y %H:%M"):
        try:
            return dt.datetime.strptime(text, fmt)
        except ValueError:
            continue
    return None
