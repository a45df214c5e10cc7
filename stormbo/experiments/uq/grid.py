r"""The empirical truth: every opening of a valve grid under every storm, and its cache.

The performance of an opening is a random variable over the storms of the ensemble (the
env draws one uniformly per evaluation), so the grid's outcomes under *every* storm are its
exact distribution: :func:`empirical_summary` gives its mean and std per opening and
:func:`noise_dependence` the evidence that the spread depends on the opening.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
import pandas as pd

from stormbo.experiments.uq.io import read_table, write_table
from stormbo.progress import Progress
from stormbo.validation import integer

if TYPE_CHECKING:
    from stormbo.scenarios import UncertainTheta


def valve_grid(n_valves: int = 101) -> np.ndarray:
    r"""``n_valves`` equally spaced openings from 0 to 1 (0.01 apart for 101).

    Args:
        n_valves: Number of openings, at least 2.

    Returns:
        ``n_valves`` array, rounded to 12 decimals (so 0.07 is 0.07).
    """
    integer(n_valves, "n_valves", low=2)
    return np.round(np.linspace(0.0, 1.0, int(n_valves)), 12)


def empirical_outcomes(
    env: UncertainTheta,
    valves: np.ndarray,
    cache: str | Path | None = None,
    log: Callable[[str], None] | None = None,
    progress: bool | None = None,
) -> np.ndarray:
    r"""Performance of every opening under every storm, from ``cache`` if it holds the same
    grid, ensemble and scenario, else simulated (in parallel) and cached.

    Args:
        env: An :class:`~stormbo.scenarios.UncertainTheta`.
        valves: ``n_valves`` openings in [0, 1].
        cache: CSV path (``valve``, then one column per storm); a JSON file beside it (same
            stem) records what the table was computed for. A table whose record, header or
            openings differ is recomputed and overwritten.
        log: Called with one message: where the outcomes came from.
        progress: Report the ``n_valves * n_storms`` simulations as they finish
            (:class:`~stormbo.progress.Progress`: None reports on a terminal and in a log
            alike, False never).

    Returns:
        ``n_valves x n_storms`` array (row ``i``, column ``k``: opening ``i``, storm ``k``).
    """
    valves = np.asarray(valves, dtype=np.float64).reshape(-1)
    header = ["valve", *env.storms.names]
    key = _cache_key(env, valves)
    if cache is not None:
        cache = Path(cache)
        meta = cache.with_suffix(".json")
        if cache.exists() and meta.exists() and json.loads(meta.read_text()) == key:
            names, table = read_table(cache)
            if names == header and np.array_equal(table[:, 0], valves):
                if log:
                    log(f"empirical grid: {len(valves)} x {env.n_storms} outcomes read from {cache}")
                return table[:, 1:]
    t0 = time.perf_counter()
    with Progress(len(valves) * env.n_storms, desc="uq grid simulations", enabled=progress) as bar:
        outcomes = env.evaluate_storms(valves[:, None], callback=lambda i, k, value, seconds: bar.update(1))
    if log:
        log(f"empirical grid: {outcomes.size} simulations in {time.perf_counter() - t0:.1f} s")
    if cache is not None:
        write_table(cache, header, np.column_stack([valves, outcomes]))
        cache.with_suffix(".json").write_text(json.dumps(key, indent=2))
    return outcomes


def empirical_summary(valves: np.ndarray, outcomes: np.ndarray) -> pd.DataFrame:
    r"""The mean and std of the performance over the storms per opening.

    ``std`` is the population std (``ddof=0``): the storms are the whole ensemble the env
    draws from uniformly, so it is exactly the std of the noise of ``env(x)``.

    Args:
        valves: ``n_valves`` openings.
        outcomes: ``n_valves x n_storms`` performances.

    Returns:
        DataFrame of ``n_valves`` rows: ``valve``, ``mean``, ``std``.
    """
    outcomes = np.asarray(outcomes, dtype=np.float64)
    return pd.DataFrame({"valve": np.asarray(valves, dtype=np.float64), "mean": outcomes.mean(axis=1),
                         "std": outcomes.std(axis=1, ddof=0)})


def noise_dependence(valves: np.ndarray, outcomes: np.ndarray) -> dict:
    r"""Evidence that the noise depends on the opening.

    Args:
        valves: ``n_valves`` openings.
        outcomes: ``n_valves x n_storms`` performances.

    Returns:
        Plain data: the smallest and largest empirical std and where, their quartiles over
        the grid, and the Brown-Forsythe test (Levene's with medians) of equal spread across
        openings (``levene_p``, over the openings whose outcomes vary; NaN if fewer than
        two do; the storms are shared between openings, so read it as a descriptive
        statistic).
    """
    from scipy.stats import levene

    valves = np.asarray(valves, dtype=np.float64)
    outcomes = np.asarray(outcomes, dtype=np.float64)
    std = outcomes.std(axis=1, ddof=0)
    lo, hi = int(np.argmin(std)), int(np.argmax(std))
    q25, q50, q75 = np.percentile(std, [25, 50, 75])
    varying = [row for row in outcomes if np.ptp(row) > 0]
    p = float(levene(*varying, center="median").pvalue) if len(varying) >= 2 else float("nan")
    return {"std_min": float(std[lo]), "valve_of_std_min": float(valves[lo]),
            "std_max": float(std[hi]), "valve_of_std_max": float(valves[hi]),
            "std_q25": float(q25), "std_median": float(q50), "std_q75": float(q75),
            "std_max_over_median": float(std[hi] / q50) if q50 > 0 else float("inf"),
            "levene_p": p}


def _cache_key(env: UncertainTheta, valves: np.ndarray) -> dict:
    """What the cached table was computed for (the JSON beside it)."""
    storms = env.storms
    digest = hashlib.sha256(storms.intensity.tobytes() + repr((storms.step_minutes, storms.names)).encode())
    return {"scenario": env.name, "objective": repr(env.objective), "fixed": env.fixed,
            "drain_hours": env.drain_hours, "storms_sha256": digest.hexdigest(), "n_valves": len(valves)}
