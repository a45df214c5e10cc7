r"""The committed record of an experiment: one tidy table of every evaluation, one file of its runs.

An experiment (a comparison, the closed-loop tables, a risk table, ...) is many optimizer
runs, each persisted as it goes in a directory of its own (``run.json``, ``evaluations.csv``,
``environment.json``, then ``result.json``; :mod:`stormbo.optim.log`). What is kept of it,
in the experiment's directory ``OUT``, is two files:

- ``OUT/evaluations.csv.gz``: one row per evaluation of every run, ordered by run and
  evaluation. Columns: the run's keys (``problem``, then those the experiment has, e.g.
  ``policy`` or ``approach``, then ``optimizer`` and ``seed``), ``evaluation`` (1-based),
  the decision by name (an env's controls, e.g. ``O1 .. O4``; a policy's parameters
  ``param_0 ..``; a risk run's ``storm``; ``x_j`` when no name is given), one ``term NAME``
  column per objective term, then ``y``,
  ``seconds`` and ``continuity_error``. Columns another run of the table has are ``nan``.
  Floats are written as their shortest round-trip repr and read back exactly; the gzip
  stream has no time stamp, so the same table gives the same bytes.
- ``OUT/runs.json``: ``{"runs": [...], "invocations": [...]}``. Per run its ``key``, its
  directory ``path`` (relative to ``OUT``), the column names of its ``decision`` (in the order
  of ``x_0 .. x_{d-1}``), its ``terms`` (as its log had them), and its
  ``run`` (``run.json``), ``result`` (``result.json``, None while unfinished) and
  ``environment`` (``environment.json``, else ``result.json``'s, else None) as plain data.
  ``invocations``: what is known of the commands that made the runs (``command``, the
  ``runs`` they simulated as keys, ``simulated``, ``seconds``, ``note``), so that a wall
  time is quoted only for the rows its invocation made.

:func:`pack` reads run directories into the table, :func:`write` and :func:`read` store it,
:func:`merge` puts runs packed again (resumed, extended) in place of their old rows, and
:func:`unpack` writes one run's directory back, so that
``Optimizer(..., out=run_dir, resume=True).run()`` continues it (e.g. to a larger budget)
without simulating again what the table holds.

    >>> frame, runs = pack("results/gamma", pattern="runs/*/run.json",
    ...                    decision=lambda run: ["O1", "O2", "O3", "O4"])
    >>> write("results/gamma", frame, runs)
    >>> unpack("results/gamma", {"optimizer": "bo", "seed": 3}, "/tmp/bo-3")
"""

from __future__ import annotations

import contextlib
import gzip
import io
import json
import os
import shutil
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path, PurePosixPath
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from stormbo.optim.log import EvaluationLog, default_names, read_log

__all__ = ["KEY_ORDER", "RUNS", "TABLE", "Experiment", "find", "merge", "pack", "kept", "read", "rows", "save", "unpack",
           "write"]

#: The table's file and the runs' file in an experiment's directory.
TABLE, RUNS = "evaluations.csv.gz", "runs.json"
#: Key columns in the table's order (an experiment's other keys go between ``optimizer`` and ``seed``).
KEY_ORDER = ("problem", "policy", "approach", "optimizer", "seed")
#: The columns after the decision and the terms.
TAIL = ("y", "seconds", "continuity_error", "flooding_outside")
# pandas >= 3 parses floats exactly by default (and deprecates the option); pandas 2 needs it
_ROUND_TRIP = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}

Keys = Mapping[str, Any] | Callable[[PurePosixPath, dict], Mapping[str, Any]] | None
Decision = Sequence[str] | Callable[[dict], Sequence[str]] | None


class Experiment(NamedTuple):
    r"""What :func:`read` returns.

    Attributes:
        frame: The table, ``n_evaluations x n_columns`` (see the module's docstring).
        runs: One record per run (see :func:`pack`).
        invocations: The records of the commands that made the runs (may be empty).
    """

    frame: pd.DataFrame
    runs: list[dict]
    invocations: list[dict]


def pack(root: str | Path, pattern: str = "runs/*/run.json", keys: Keys = None,
         decision: Decision = None) -> tuple[pd.DataFrame, list[dict]]:
    r"""The table and the run records of the run directories under ``root``.

    Args:
        root: The experiment's directory; the records' ``path`` are relative to it.
        pattern: A glob under ``root`` of the runs' ``run.json`` (``compare``'s layout:
            ``runs/*/run.json``). A directory without ``evaluations.csv`` is a run begun with
            no evaluation yet.
        keys: The run's keys beside ``problem`` (``run.json``'s ``objective``),
            ``optimizer`` and ``seed`` (``run.json``'s): a mapping for every run, or
            ``keys(path, run)`` of the run's relative directory and ``run.json``; it may
            replace the defaults. Keys must tell the runs apart.
        decision: The names of the decision's ``d`` columns (``run.json``'s ``dim``), or
            ``decision(run)``; default ``x_0 .. x_{d-1}``.

    Returns:
        ``(frame, runs)``: the table (``n_evaluations`` rows, runs in key order) and the run
        records (``key``, ``path``, ``decision``, ``terms``, ``run``,
        ``result``, ``environment``).

    Raises:
        ValueError: two runs have the same keys, a decision's names do not fit its ``dim``
            or hit another column, or a run's ``history.csv`` disagrees with its log.
    """
    root = Path(root)
    records, frames = [], []
    for path in sorted(root.glob(pattern)):
        record, frame = _pack_run(root, path.parent, keys, decision)
        records.append(record)
        frames.append(frame)
    seen: dict[tuple, str] = {}
    for record in records:
        ident = _ident(record["key"])
        if ident in seen:
            raise ValueError(f"runs {seen[ident]} and {record['path']} have the same keys {record['key']}")
        seen[ident] = record["path"]
    order = sorted(range(len(records)), key=lambda k: _sort_key(records[k]["key"]))
    records, frames = [records[k] for k in order], [frames[k] for k in order]
    return _concat(frames, records), records


def _pack_run(root: Path, run_dir: Path, keys: Keys, decision: Decision) -> tuple[dict, pd.DataFrame]:
    """One run's record and its rows."""
    run = json.loads((run_dir / "run.json").read_text())
    path = PurePosixPath(run_dir.relative_to(root).as_posix())
    key = {"problem": run.get("objective"), "optimizer": run.get("optimizer"), "seed": run.get("seed")}
    key.update(keys(path, run) if callable(keys) else (keys or {}))
    d = int(run["dim"])
    names = list(decision(run) if callable(decision) else decision or default_names(d))
    if len(names) != d or len(set(names)) != d:
        raise ValueError(f"{run_dir}: decision names {names} do not name its {d} variables")
    log = run_dir / EvaluationLog.FILE
    header = pd.read_csv(log, nrows=0).columns.tolist() if log.exists() and log.stat().st_size else []
    terms = [c[len("term "):] for c in header if c.startswith("term ")]
    clash = set(names) & (set(key) | {"evaluation", *TAIL} | {f"term {n}" for n in terms})
    if clash:
        raise ValueError(f"{run_dir}: decision names {sorted(clash)} hit other columns")
    stored = read_log(log, d, tuple(terms)) if header else {}
    rows = [stored[i] for i in sorted(stored)]
    frame = pd.DataFrame({"evaluation": np.array(sorted(stored), dtype=np.int64) + 1})
    X = np.array([r[0] for r in rows], dtype=np.float64).reshape(len(rows), d)
    T = np.array([r[4] for r in rows], dtype=np.float64).reshape(len(rows), len(terms))
    columns = {**{n: X[:, j] for j, n in enumerate(names)}, **{f"term {n}": T[:, j] for j, n in enumerate(terms)},
               "y": np.array([r[1] for r in rows], dtype=np.float64),
               "seconds": np.array([r[2] for r in rows], dtype=np.float64),
               **{c: np.array([r[k] for r in rows], dtype=np.float64) for k, c in ((3, TAIL[2]), (5, TAIL[3]))}}
    frame = pd.concat([frame, pd.DataFrame(columns)], axis=1)
    history = run_dir / "history.csv"
    if history.exists():
        h = pd.read_csv(history, **_ROUND_TRIP)
        if not (np.array_equal(h["evaluation"], frame["evaluation"]) and np.array_equal(h["y"], frame["y"])):
            raise ValueError(f"{run_dir}: history.csv and evaluations.csv disagree")
    result = _json(run_dir / "result.json")
    environment = _json(run_dir / "environment.json") or (result or {}).get("environment")
    record = {"key": key, "path": str(path), "decision": names, "terms": terms,
              "run": run, "result": result, "environment": environment}
    if header and header[3:3 + d] != list(default_names(d)):  # the log's own names of the decision's columns
        record["logged"] = header[3:3 + d]
    return record, frame


def _json(path: Path) -> Any:
    return json.loads(path.read_text()) if path.exists() else None


def _sort_key(key: Mapping[str, Any]) -> tuple:
    """Keys in :data:`KEY_ORDER`, numbers before text, so that seed 2 comes before seed 10."""
    names = sorted(key, key=lambda k: (KEY_ORDER.index(k) if k in KEY_ORDER else len(KEY_ORDER) - 1.5, k))
    return tuple((0, v, "") if isinstance(v, (int, float)) else (1, 0, str(v)) for v in (key[n] for n in names))


def _concat(frames: list[pd.DataFrame], records: list[dict]) -> pd.DataFrame:
    """The runs' rows in one frame: key columns first, then every run's columns in order."""
    key_names = _key_columns(records)
    body: list[str] = []
    for frame in frames:
        body += [c for c in frame.columns if c not in body]
    decisions = [c for c in body if c != "evaluation" and not c.startswith("term ") and c not in TAIL]
    ordered = (["evaluation"] + decisions + [c for c in body if c.startswith("term ")]
               + list(TAIL))
    parts = []
    for frame, record in zip(frames, records):
        frame = frame.reindex(columns=ordered)
        for name in reversed(key_names):
            frame.insert(0, name, pd.Series([record["key"][name]] * len(frame), dtype=_dtype(records, name)))
        parts.append(frame)
    if not parts:
        return pd.DataFrame(columns=key_names + ordered)
    out = pd.concat(parts, ignore_index=True)
    floats = [c for c in ordered if c != "evaluation"]
    return out.astype({c: np.float64 for c in floats} | {"evaluation": np.int64})


def _key_columns(records: list[dict]) -> list[str]:
    names: list[str] = []
    for record in records:
        names += [k for k in record["key"] if k not in names]
    missing = [(r["path"], n) for r in records for n in names if n not in r["key"]]
    if missing:
        raise ValueError(f"every run needs every key; missing (run, key): {missing[:5]}")
    return sorted(names, key=lambda k: (KEY_ORDER.index(k) if k in KEY_ORDER else len(KEY_ORDER) - 1.5))


def _dtype(records: list[dict], name: str) -> Any:
    values = [r["key"][name] for r in records]
    return np.int64 if all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in values) else object


def write(out: str | Path, frame: pd.DataFrame, runs: list[dict], invocations: Iterable[dict] = ()) -> None:
    r"""Store an experiment in ``out`` (created): ``evaluations.csv.gz`` and ``runs.json``.

    Args:
        out: The experiment's directory.
        frame: The table of :func:`pack` (``n_evaluations x n_columns``).
        runs: Its run records.
        invocations: Records of the commands that made the runs (plain data).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=buffer, compresslevel=9, mtime=0) as stream:
        stream.write(frame.to_csv(index=False, lineterminator="\n").encode())
    data = {"runs": list(runs), "invocations": list(invocations)}
    for name, content in ((TABLE, buffer.getvalue()), (RUNS, (json.dumps(data, indent=1) + "\n").encode())):
        tmp = out / f".{name}.tmp"  # each file replaced whole: a kill leaves the old one or the new one
        tmp.write_bytes(content)
        os.replace(tmp, out / name)


def save(out: str | Path, runs: Iterable[tuple[str | Path, Mapping[str, Any], Sequence[str]]],
         invocation: Mapping[str, Any] | None = None) -> Experiment:
    r"""Pack run directories into the experiment stored in ``out``, in place of their old rows.

    What a writer calls as its runs progress (a finished run, or an unfinished one whose
    evaluations so far should not be lost), and once at the end with its ``invocation``.

    Args:
        out: The experiment's directory (created; ``evaluations.csv.gz`` and ``runs.json``
            read if they exist).
        runs: ``(run_dir, key, decision)`` per run: its directory (under ``out``), its keys
            (``problem``, ``optimizer``, ``seed`` and the experiment's own) and the names of
            its decision's columns.
        invocation: A record of the command to add to ``invocations`` (plain data: e.g.
            ``command``, ``runs`` (the keys it simulated), ``simulated``, ``read_back``,
            ``seconds``), or None.

    Returns:
        The experiment as now stored.
    """
    out = Path(out)
    stored = read(out) if (out / RUNS).exists() else Experiment(pd.DataFrame(), [], [])
    frame, records = stored.frame, stored.runs
    for run_dir, key, decision in runs:
        relative = Path(run_dir).resolve().relative_to(out.resolve()).as_posix()
        new = pack(out, pattern=f"{relative}/run.json", keys=dict(key), decision=list(decision))
        frame, records = merge((frame, records), new) if records else new
    invocations = list(stored.invocations) + ([dict(invocation)] if invocation is not None else [])
    write(out, frame, records, invocations)
    return Experiment(frame, records, invocations)


@contextlib.contextmanager
def kept(out: str | Path, where: str | Path, key: Mapping[str, Any], decision: Sequence[str]) -> Iterator[Path]:
    r"""A run's scratch directory ``where`` (under ``out``) while an optimizer runs it there.

    Before: the table's evaluations of the run (``key``: its keys but ``optimizer`` and
    ``seed``, which its ``run.json`` gives; ``problem`` included) are unpacked into ``where``
    unless it holds the run already, so ``resume=True`` continues it. After: the run is packed
    into the table (:func:`save`, ``decision`` naming its columns) and ``where`` removed; if the
    block fails, the run is packed all the same and ``where`` kept.
    """
    out, where = Path(out), Path(where)
    if not (where / "run.json").exists() and (out / RUNS).exists():
        stored = [r for r in read(out).runs if all(r["key"].get(k) == v for k, v in key.items())]
        if len(stored) == 1:
            unpack(out, stored[0]["key"], where)
    try:
        yield where
    finally:
        if (where / "run.json").exists():
            save(out, [(where, key, decision)])
    shutil.rmtree(where, ignore_errors=True)


def rows(experiment: Experiment, key: Mapping[str, Any]) -> pd.DataFrame:
    r"""The rows of one run (:func:`find`'s ``key``) in evaluation order, its own columns only."""
    return _rows(experiment.frame, find(experiment.runs, key))


def read(out: str | Path) -> Experiment:
    r"""The experiment stored in ``out`` by :func:`write`, every float exactly as written.

    Args:
        out: The experiment's directory.

    Returns:
        The :class:`Experiment` (``frame``, ``runs``, ``invocations``).
    """
    out = Path(out)
    data = json.loads((out / RUNS).read_text())
    runs = data["runs"]
    frame = pd.read_csv(out / TABLE, compression="gzip", **_ROUND_TRIP)
    names = _key_columns(runs)
    floats = [c for c in frame.columns if c not in names and c != "evaluation"]
    frame = frame.astype({c: np.float64 for c in floats} | {"evaluation": np.int64}
                         | {n: _dtype(runs, n) for n in names})
    return Experiment(frame, runs, data.get("invocations", []))


def find(runs: list[dict], key: Mapping[str, Any]) -> dict:
    r"""The one run record whose keys include ``key`` (e.g. ``{"optimizer": "bo", "seed": 3}``).

    Raises:
        KeyError: no run, or more than one, matches.
    """
    found = [r for r in runs if all(r["key"].get(k) == v for k, v in key.items())]
    if len(found) != 1:
        raise KeyError(f"{len(found)} runs match {dict(key)}" + (f": {[r['path'] for r in found]}" if found else ""))
    return found[0]


def merge(old: tuple[pd.DataFrame, list[dict]], new: tuple[pd.DataFrame, list[dict]]
          ) -> tuple[pd.DataFrame, list[dict]]:
    r"""The table and records of ``old`` with those of ``new`` in place of the runs of the same keys
    (a writer packs the runs it ran or resumed, then merges them into the experiment it read).

    Args:
        old: ``(frame, runs)`` of the stored experiment (e.g. :func:`read`'s first two).
        new: ``(frame, runs)`` of :func:`pack`.

    Returns:
        ``(frame, runs)`` as :func:`pack` returns them, runs in key order.
    """
    (old_frame, old_runs), (new_frame, new_runs) = old[:2], new[:2]
    replaced = {_ident(r["key"]) for r in new_runs}
    records = sorted([r for r in old_runs if _ident(r["key"]) not in replaced] + list(new_runs),
                     key=lambda r: _sort_key(r["key"]))
    frames = []
    for record in records:
        frames.append(_rows(new_frame if _ident(record["key"]) in replaced else old_frame, record))
    return _concat(frames, records), records


def _rows(frame: pd.DataFrame, record: dict) -> pd.DataFrame:
    """The rows of ``record``'s run in ``frame``, in evaluation order, its own columns only."""
    mask = np.ones(len(frame), dtype=bool)
    for name, value in record["key"].items():
        mask &= (frame[name] == value).to_numpy()
    columns = ["evaluation"] + record["decision"] + [f"term {n}" for n in record["terms"]] + list(TAIL)
    return frame.reindex(columns=columns).loc[mask].sort_values("evaluation").reset_index(drop=True)  # old: NaN


def _ident(key: Mapping[str, Any]) -> tuple:
    return tuple(sorted(key.items()))


def unpack(out: str | Path, key: Mapping[str, Any], run_dir: str | Path | None = None) -> Path:
    r"""Write one run of the experiment in ``out`` back as its optimizer persists it.

    ``run.json`` as it was, ``evaluations.csv`` written by
    :class:`~stormbo.optim.log.EvaluationLog` itself (every float exact, in evaluation
    order) and ``environment.json`` as recorded (none if unknown). An optimizer of the same
    settings given ``out=run_dir, resume=True`` then answers these evaluations from disk and
    simulates only what follows them (an unfinished run, or a larger budget).

    Args:
        out: The experiment's directory (``evaluations.csv.gz``, ``runs.json``).
        key: Keys of the run (see :func:`find`).
        run_dir: Where to write it (default: its recorded ``path`` under ``out``); must
            not hold a run.

    Returns:
        The run's directory.
    """
    out = Path(out)
    experiment = read(out)
    record = find(experiment.runs, key)
    run_dir = out / record["path"] if run_dir is None else Path(run_dir)
    rows, run = _rows(experiment.frame, record), record["run"]
    log = EvaluationLog(run_dir, int(run["dim"]), int(run["budget"]), run, resume=False,
                        term_names=tuple(record["terms"]), decision_names=tuple(record.get("logged") or ()))
    try:
        X = rows[record["decision"]].to_numpy(dtype=np.float64)
        T = rows[[f"term {n}" for n in record["terms"]]].to_numpy(dtype=np.float64)
        for k, (e, y, s, c, f) in enumerate(zip(rows["evaluation"], rows["y"], rows["seconds"],
                                                rows["continuity_error"], rows["flooding_outside"])):
            log.append(int(e) - 1, X[k], float(y), float(s), float(c), T[k], float(f))
    finally:
        log.close()
    where = run_dir / "environment.json"
    if record["environment"] is None:
        where.unlink(missing_ok=True)
    else:
        where.write_text(json.dumps(record["environment"], indent=2))
    return run_dir
