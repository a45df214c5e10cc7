r"""The storm ensemble's plain-data file: one CSV, read and written exactly (floats as ``repr``).

One row per step (``minute``: the start of the step, in minutes from the start of the run) and
one column per storm (its intensity); with gage factors, one more row per gage after the
steps, its first cell ``gage:<id>``, then the gage's factor in each storm. Used by
:meth:`stormbo.storms.StormEnsemble.to_csv` and :meth:`~stormbo.storms.StormEnsemble.from_csv`.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

__all__ = ["read_ensemble", "write_ensemble"]


def write_ensemble(path: str | os.PathLike, names: Sequence[str], step_minutes: int, intensity: np.ndarray,
                   gage_factors: Mapping[str, np.ndarray]) -> Path:
    r"""Write an ensemble's table.

    Args:
        path: The CSV to write.
        names: The ``n_storms`` storm names.
        step_minutes: The length of a step in minutes.
        intensity: ``n_storms x n_steps`` intensities.
        gage_factors: ``{gage id: n_storms factors}``.

    Returns:
        The path written.
    """
    path = Path(path)
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["minute", *names])
        for k in range(intensity.shape[1]):
            writer.writerow([k * step_minutes, *(repr(float(v)) for v in intensity[:, k])])
        for gage, f in gage_factors.items():
            writer.writerow([f"gage:{gage}", *(repr(float(v)) for v in f)])
    return path


def read_ensemble(path: str | os.PathLike) -> tuple[np.ndarray, int, tuple[str, ...], dict[str, list[float]]]:
    r"""Read a table written by :func:`write_ensemble` (steps must be equal and start at 0).

    Returns:
        ``(intensity, step_minutes, names, gage_factors)``: ``n_storms x n_steps`` intensities,
        the step, the ``n_storms`` names and ``{gage id: n_storms factors}``.

    Raises:
        ValueError: the file is not such a table.
    """
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if len(rows) < 2 or not rows[0] or rows[0][0] != "minute" or len(rows[0]) < 2:
        raise ValueError(f"{path}: not a storm ensemble (header 'minute,<storm>,...' and one row per step)")
    names = tuple(rows[0][1:])
    factor_rows = [r for r in rows[1:] if r and r[0].startswith("gage:")]
    rows = [r for r in rows if not (r and r[0].startswith("gage:"))]
    try:
        factors = {r[0][5:]: [float(v) for v in r[1:]] for r in factor_rows}
    except ValueError as exc:
        raise ValueError(f"{path}: unreadable gage factors: {exc}") from None
    if len(rows) < 2:
        raise ValueError(f"{path}: not a storm ensemble (header 'minute,<storm>,...' and one row per step)")
    try:
        minutes = np.array([int(r[0]) for r in rows[1:]])
        values = np.array([[float(v) for v in r[1:]] for r in rows[1:]], dtype=np.float64)
    except (ValueError, IndexError) as exc:
        raise ValueError(f"{path}: unreadable storm table: {exc}") from None
    if values.ndim != 2 or values.shape[1] != len(names):
        raise ValueError(f"{path}: every row must have {len(names)} intensities")
    step = int(minutes[1] - minutes[0]) if len(minutes) > 1 else 60
    if minutes[0] != 0 or step < 1 or not np.array_equal(minutes, np.arange(len(minutes)) * step):
        raise ValueError(f"{path}: the 'minute' column must be 0, s, 2s, ... (equal steps from 0)")
    return values.T, step, names, factors
