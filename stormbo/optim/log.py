r"""The on-disk record of a run: ``DIR/run.json`` (its settings) and ``DIR/evaluations.csv``
(one line per evaluation, appended, flushed and synced as soon as it completes: ``evaluation,
y, seconds, x_0 .. x_{d-1}, continuity_error``, the last SWMM's flow-routing continuity error
in percent, ``nan`` for objectives that do not report one; a file written before that column
existed is read as it is and given the column, ``nan``, when resumed).

A run found on disk is resumed only if its settings match the run asked for; its budget may
be larger (the run is extended: ``run.json`` keeps the ``earlier_budgets``), never smaller.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd


# pandas >= 3 parses floats exactly by default (and deprecates the option); pandas 2 needs it
_ROUND_TRIP = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}


class ResumeError(RuntimeError):
    """The output directory holds a run that does not match the one asked for."""


class EvaluationLog:
    r"""Open (or resume) the record of a run in ``out``.

    Args:
        out: The run's directory (created if missing).
        d: Number of decision variables.
        budget: The run's budget.
        config: Plain data identifying the run (``budget`` included).
        resume: Continue a run found in ``out`` instead of refusing to overwrite it.

    Attributes:
        stored: ``{evaluation index (0-based): (x, y, seconds, continuity_error)}`` read back
            from disk.
        earlier_budgets: Budgets of the earlier runs this one extends (ascending).
    """

    FILE = "evaluations.csv"

    def __init__(self, out: str | Path, d: int, budget: int, config: dict, resume: bool = False):
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        self.out, self.stored, self.earlier_budgets = out, {}, []
        log, run = out / self.FILE, out / "run.json"
        record = dict(config)
        if log.exists() or run.exists():
            if not resume:
                raise ResumeError(f"{out} already holds a run: resume it, or choose another directory")
            saved = json.loads(run.read_text()) if run.exists() else {}
            earlier = [int(b) for b in saved.pop("earlier_budgets", [])]
            saved_budget = saved.pop("budget", None)
            asked = {k: v for k, v in config.items() if k != "budget"}
            if saved and saved != asked:
                diff = {k: (saved.get(k), asked.get(k)) for k in set(saved) | set(asked) if saved.get(k) != asked.get(k)}
                raise ResumeError(f"{out} holds a different run; differences (saved, asked): {diff}")
            if saved_budget is not None and saved_budget > budget:
                raise ResumeError(f"{out} holds a run of budget {saved_budget}: it can be resumed with that budget "
                                  f"or extended to a larger one, not cut to {budget}")
            if saved_budget is not None and saved_budget < budget:
                earlier.append(int(saved_budget))
            _truncate_partial_line(log)
            self.stored = read_log(log, d) if log.exists() else {}
            if log.exists() and log.stat().st_size and _header(log) == _columns(d)[:-1]:
                _add_continuity_column(log, d)  # written before the column existed
            if self.stored and max(self.stored) >= budget:
                raise ResumeError(f"{log} holds {max(self.stored) + 1} evaluations, more than the budget {budget}")
            self.earlier_budgets = sorted(set(earlier))
            if self.earlier_budgets:
                record["earlier_budgets"] = self.earlier_budgets
        run.write_text(json.dumps(record, indent=2))
        new = not log.exists() or log.stat().st_size == 0
        self._file = open(log, "a", newline="")
        self._writer = csv.writer(self._file)
        if new:
            self._writer.writerow(_columns(d))
            self._sync()

    def append(self, index: int, x: np.ndarray, value: float, seconds: float,
               continuity_error: float = float("nan")) -> None:
        """Write evaluation ``index`` (0-based) and sync it to disk (floats as ``repr``: exact)."""
        self._writer.writerow([index + 1, repr(float(value)), repr(float(seconds))] + [repr(float(v)) for v in x]
                              + [repr(float(continuity_error))])
        self._sync()

    def close(self) -> None:
        self._file.close()

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())


def read_log(path: str | Path, d: int) -> dict[int, tuple[np.ndarray, float, float, float]]:
    r"""``{evaluation index (0-based): (x, y, seconds, continuity_error)}`` from an evaluations log.

    Read with pandas with round-trip floats (every value exactly as written); a last line
    cut by a kill is left out. A log without the ``continuity_error`` column (written by
    an earlier version) reads as ``nan`` errors.

    Args:
        path: The ``evaluations.csv`` file.
        d: Number of decision variables (columns ``x_0 .. x_{d-1}``).
    """
    path = Path(path)
    text = path.read_text()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    if not text.strip():
        return {}
    columns = _columns(d)
    frame = pd.read_csv(io.StringIO(text), **_ROUND_TRIP)
    if list(frame.columns) == columns[:-1]:
        frame["continuity_error"] = np.nan
    if list(frame.columns) != columns:
        raise ResumeError(f"{path} has columns {list(frame.columns)}; expected {columns}")
    frame = frame.dropna(subset=columns[:-1])
    X = frame[columns[3:-1]].to_numpy(dtype=np.float64)
    return {int(e) - 1: (X[k], float(v), float(s), float(c)) for k, (e, v, s, c) in
            enumerate(zip(frame["evaluation"], frame["y"], frame["seconds"], frame["continuity_error"]))}


def _columns(d: int) -> list[str]:
    return ["evaluation", "y", "seconds"] + [f"x_{j}" for j in range(d)] + ["continuity_error"]


def _header(path: Path) -> list[str]:
    with open(path, newline="") as f:
        return next(csv.reader(f), [])


def _add_continuity_column(path: Path, d: int) -> None:
    """Rewrite an old log (no ``continuity_error``) with the column, ``nan``, atomically."""
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(_columns(d))
        with open(path, newline="") as old:
            rows = csv.reader(old)
            next(rows)
            for row in rows:
                if row:
                    writer.writerow(row + ["nan"])
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _truncate_partial_line(path: Path) -> None:
    """Drop a last line left unfinished by a kill, so appends start on a fresh line."""
    data = path.read_bytes() if path.exists() else b""
    if data and not data.endswith(b"\n"):
        path.write_bytes(data[: data.rfind(b"\n") + 1])


#: The packages whose versions decide a run's numbers (BLAS-backed fits, the engine).
NUMERICAL_PACKAGES = ("numpy", "scipy", "torch", "gpytorch", "botorch", "deap", "swmm-toolkit", "pystorms")


def environment() -> dict:
    """Where a run was computed: Python, the numerical packages' versions and the torch
    thread count (``result.json``'s ``environment``). BO's histories are bit-reproducible
    for a seed only within one such environment (the simulations across all of them)."""
    import platform
    import sys
    from importlib.metadata import PackageNotFoundError, version

    versions = {}
    for name in NUMERICAL_PACKAGES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    torch = sys.modules.get("torch")
    threads = torch.get_num_threads() if torch is not None else None
    return {"python": platform.python_version(), "machine": platform.machine(), "packages": versions,
            "torch_threads": threads}
