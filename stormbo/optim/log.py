r"""The on-disk record of a run: its settings and its evaluations, as they complete.

``DIR/run.json`` holds the settings, ``DIR/evaluations.csv`` one line per evaluation (appended,
flushed and synced as soon as it completes): ``evaluation, y, seconds``, the decision (one
column per name: an env's link ids or its policy's parameter names, else ``x_0 .. x_{d-1}``),
then for an objective made of terms one column per term (``term NAME``: the term's value in
that evaluation, e.g. ``term Flooding 1``), then ``continuity_error`` (SWMM's flow-routing
continuity error in percent) and ``flooding_outside`` (the volume flooded at nodes the
objective does not charge), ``nan`` for objectives that do not report them. A log is resumed
only if it has exactly these columns (a log without ``flooding_outside`` reads it as ``nan``).

A run found on disk is resumed only if its settings match the run asked for; its budget may
be larger (the run is extended: ``run.json`` keeps the ``earlier_budgets``), never smaller.
``DIR/environment.json`` holds the :func:`environment` of the last process that opened the
run, so that a resumed run that proposes another decision than the one on disk can say what
changed (a package's version, the CPU, torch's threads).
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
        term_names: The names of the objective's terms (one ``term NAME`` column each),
            empty for an objective without terms.

    Attributes:
        stored: ``{evaluation index (0-based): (x, y, seconds, continuity_error, terms, flooding_outside)}``
            read back from disk (``x``: ``d`` array, ``terms``: ``n_terms`` array).
        earlier_budgets: Budgets of the earlier runs this one extends (ascending).
        changed_environment: ``{key: (saved, now)}``: where this process's
            :func:`environment` differs from that of the last one that opened the run
            (empty for a new run, or a run written before ``environment.json`` existed).
    """

    FILE = "evaluations.csv"

    def __init__(self, out: str | Path, d: int, budget: int, config: dict, resume: bool = False,
                 term_names: tuple[str, ...] = (), decision_names: tuple[str, ...] | None = None):
        out = Path(out)
        self.term_names = tuple(term_names)
        self.decision_names = tuple(decision_names or default_names(d))
        out.mkdir(parents=True, exist_ok=True)
        self.out, self.stored, self.earlier_budgets, self.changed_environment = out, {}, [], {}
        log, run, where = out / self.FILE, out / "run.json", out / "environment.json"
        record = dict(config)
        if log.exists() or run.exists():
            if not resume:
                raise ResumeError(f"{out} already holds a run: resume it (resume=True; on the command line "
                                  f"--resume), or choose another directory")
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
            # any names of the decision's columns: a log of an earlier version (x_0 ..) resumes too
            self.stored = read_log(log, d, self.term_names) if log.exists() else {}
            if log.exists() and self.stored and _header(log) != _columns(d, self.term_names, self.decision_names):
                self._rewrite(log, d)  # its values exactly, under today's columns
            if self.stored and max(self.stored) >= budget:
                raise ResumeError(f"{log} holds {max(self.stored) + 1} evaluations, more than the budget {budget}")
            self.earlier_budgets = sorted(set(earlier))
            if self.earlier_budgets:
                record["earlier_budgets"] = self.earlier_budgets
        now = environment()
        if where.exists():  # written with run.json, so only beside a run
            self.changed_environment = environment_changes(json.loads(where.read_text()), now)
        run.write_text(json.dumps(record, indent=2))
        where.write_text(json.dumps(now, indent=2))
        new = not log.exists() or log.stat().st_size == 0
        self._file = open(log, "a", newline="")
        self._writer = csv.writer(self._file)
        if new:
            self._writer.writerow(_columns(d, self.term_names, self.decision_names))
            self._sync()

    def append(self, index: int, x: np.ndarray, value: float, seconds: float,
               continuity_error: float = float("nan"), terms: np.ndarray | None = None,
               flooding_outside: float = float("nan")) -> None:
        """Write evaluation ``index`` (0-based) and sync it to disk (floats as ``repr``: exact);
        ``terms`` (``n_terms``) are the term values, ``nan`` when not given."""
        n = len(self.term_names)
        terms = np.full(n, np.nan) if terms is None else np.asarray(terms, dtype=np.float64)
        if terms.shape != (n,):
            raise ValueError(f"expected {n} term values, got shape {terms.shape}")
        self._writer.writerow([index + 1, repr(float(value)), repr(float(seconds))] + [repr(float(v)) for v in x]
                              + [repr(float(v)) for v in terms]
                              + [repr(float(continuity_error)), repr(float(flooding_outside))])
        self._sync()

    def _rewrite(self, log: Path, d: int) -> None:
        """Write the stored evaluations again, in evaluation order, under today's columns (a log
        written before the decision was named or ``flooding_outside`` was kept)."""
        tmp = log.with_name(log.name + ".tmp")
        with open(tmp, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(_columns(d, self.term_names, self.decision_names))
            for i, (x, y, s, c, t, o) in sorted(self.stored.items()):
                writer.writerow([i + 1, repr(float(y)), repr(float(s))] + [repr(float(v)) for v in x]
                                + [repr(float(v)) for v in t] + [repr(float(c)), repr(float(o))])
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, log)

    def close(self) -> None:
        self._file.close()

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())


def read_log(path: str | Path, d: int, term_names: tuple[str, ...] | None = None,
             decision_names: tuple[str, ...] | None = None) -> dict[int, tuple[np.ndarray, float, float, float, np.ndarray]]:
    r"""``{evaluation index (0-based): (x, y, seconds, continuity_error, terms, flooding_outside)}`` from an
    evaluations log (``x``: ``d`` array, ``terms``: ``n_terms`` array).

    Read with pandas with round-trip floats (every value exactly as written); a last line
    cut by a kill is left out.

    Args:
        path: The ``evaluations.csv`` file.
        d: Number of decision variables (columns ``x_0 .. x_{d-1}``).
        term_names: The objective's term names (columns ``term NAME``; ``()``: none);
            default None: the term columns the file has.
        decision_names: The names of the ``d`` decision columns (an env's link ids);
            default None: the ``d`` columns after ``seconds``, whatever their names.

    Raises:
        ResumeError: the log has other columns than ``evaluation, y, seconds, x_0 ..
            x_{d-1}``, the terms' and ``continuity_error`` (another objective's, or a log
            written by a version of stormbo with other columns).
    """
    path = Path(path)
    text = path.read_text()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    if not text.strip():
        return {}
    frame = pd.read_csv(io.StringIO(text), **_ROUND_TRIP)
    if term_names is None:
        term_names = tuple(c[len("term "):] for c in frame.columns if c.startswith("term "))
    columns = _columns(d, term_names, decision_names or tuple(frame.columns[3:3 + d]))
    if list(frame.columns) == columns[:-1]:  # a log written before flooding outside the objective was kept
        frame["flooding_outside"] = np.nan
    if list(frame.columns) != columns:
        raise ResumeError(f"{path} has the columns {list(frame.columns)}; a run of this objective writes {columns} "
                          f"(another objective's run, or one of another version of stormbo: start it again in "
                          f"another directory)")
    frame = frame.dropna(subset=columns[:3 + d])
    X = frame[columns[3:3 + d]].to_numpy(dtype=np.float64)
    T = frame[columns[3 + d:-2]].to_numpy(dtype=np.float64).reshape(len(frame), len(term_names))
    return {int(e) - 1: (X[k], float(v), float(s), float(c), T[k], float(f)) for k, (e, v, s, c, f) in
            enumerate(zip(frame["evaluation"], frame["y"], frame["seconds"], frame["continuity_error"],
                          frame["flooding_outside"]))}


def _header(log: Path) -> list[str]:
    with open(log, newline="") as f:
        return next(csv.reader(f), [])


def default_names(d: int) -> tuple[str, ...]:
    """``x_0 .. x_{d-1}``: the decision's columns when the objective does not name them."""
    return tuple(f"x_{j}" for j in range(d))


def _columns(d: int, term_names: tuple[str, ...] = (), decision_names: tuple[str, ...] | None = None) -> list[str]:
    names = list(decision_names or default_names(d))
    return (["evaluation", "y", "seconds"] + names + [f"term {n}" for n in term_names]
            + ["continuity_error", "flooding_outside"])


def _truncate_partial_line(path: Path) -> None:
    """Drop a last line left unfinished by a kill, so appends start on a fresh line."""
    data = path.read_bytes() if path.exists() else b""
    if data and not data.endswith(b"\n"):
        path.write_bytes(data[: data.rfind(b"\n") + 1])


#: The packages whose versions decide a run's numbers (BLAS-backed fits, the engine).
NUMERICAL_PACKAGES = ("numpy", "scipy", "torch", "gpytorch", "botorch", "deap", "swmm-toolkit", "pystorms")


def environment() -> dict:
    """Where a run was computed: Python, the CPU, the numerical packages' versions and the
    torch thread count (``result.json``'s ``environment``). BO's histories are
    bit-reproducible for a seed only within one such environment (the simulations across
    all of them): another CPU may take other vectorized paths in torch's linear algebra."""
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
    return {"python": platform.python_version(), "machine": platform.machine(), "cpu": _cpu(),
            "packages": versions, "torch_threads": threads}


def environment_changes(saved: dict, now: dict) -> dict:
    """``{key: (saved, now)}`` for each entry of two :func:`environment` records that
    differs, packages by name (``"packages.botorch"``)."""
    flat = [{**{k: v for k, v in e.items() if k != "packages"},
             **{f"packages.{k}": v for k, v in (e.get("packages") or {}).items()}} for e in (saved, now)]
    return {k: (flat[0].get(k), flat[1].get(k)) for k in sorted(set(flat[0]) | set(flat[1]))
            if flat[0].get(k) != flat[1].get(k)}


def _cpu() -> str:
    """The CPU's model name (Linux's ``/proc/cpuinfo``; elsewhere ``platform.processor()``)."""
    import platform

    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()
