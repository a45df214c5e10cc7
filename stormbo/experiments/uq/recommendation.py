r"""The risk-aware recommendation: its numbers (:func:`risk_aware`,
:func:`model_recommendation`) and, separately, its wording (:func:`describe_risk`,
:func:`describe_model`).

The objective is met under a storm when the performance is at most ``exp(tolerance)``
(1 for ``tolerance = 0``: no flooding, the outflow never above the threshold).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd


@dataclass
class RiskAwareRecommendation:
    r"""The opening of least risk and the openings that meet the objective under every storm.

    Attributes:
        valve: The opening that minimizes the ``quantile`` of the performance over the storms.
        quantile: The upper quantile used (e.g. 0.95).
        value: That quantile at ``valve``.
        meets: Openings (grid values) whose performance is at most ``exp(tolerance)``
            under every storm, i.e. flooding plus exceedance at most ``tolerance`` of the
            inflow (0: no flooding and the outflow never above the threshold).
        ranges: ``meets`` as contiguous ``[low, high]`` runs of the grid.
        worst_deviation: Over ``meets`` (or at ``valve`` when ``meets`` is empty), the
            largest ``|performance under a storm - mean over the storms|``.
        n_storms: Storms in the ensemble.
        storms_met_at_valve: How many storms ``valve`` meets the objective under.
        tolerance: Share of the inflow allowed to flood or exceed.
        text: The finding in words (:func:`describe_risk`, plus :func:`describe_model`
            once :func:`~stormbo.experiments.uq.run_uq` adds the model's decision).
        extra: ``near_range`` (openings meeting the objective under at least ``quantile``
            of the storms, around ``valve``; absent when they are exactly ``meets``) and its
            ``near_worst_deviation``; ``mlhgp_bo``, the model's recommendation, once
            :func:`~stormbo.experiments.uq.run_uq` adds it.
        threshold: The outflow threshold (m3/s).
        mean: The mean performance over the storms at ``valve``.
        failed_below: Fewest storms under which an opening below the first range of
            ``meets`` fails (None: no such opening, or ``meets`` is empty).
        failed_above: The same above the last range.
    """

    valve: float
    quantile: float
    value: float
    meets: list[float]
    ranges: list[list[float]]
    worst_deviation: float
    n_storms: int
    storms_met_at_valve: int
    tolerance: float = 0.0
    text: str = ""
    extra: dict = field(default_factory=dict)
    threshold: float = 1.0
    mean: float = float("nan")
    failed_below: int | None = None
    failed_above: int | None = None


def risk_aware(valves: np.ndarray, outcomes: np.ndarray, quantile: float = 0.95, tolerance: float = 0.0,
               threshold: float = 1.0) -> RiskAwareRecommendation:
    r"""The risk-aware recommendation from the outcomes of a grid under every storm.

    Args:
        valves: ``n_valves`` openings, increasing.
        outcomes: ``n_valves x n_storms`` performances (``exp(F/I + E/I)``, lower is better).
        quantile: Upper quantile minimized (numpy's linear interpolation over the storms).
        tolerance: Share of the inflow that may flood or exceed the threshold, >= 0.
        threshold: The outflow threshold (m3/s), for the text.

    Returns:
        A :class:`RiskAwareRecommendation`, its ``text`` from :func:`describe_risk`.
    """
    valves = np.asarray(valves, dtype=np.float64)
    outcomes = np.asarray(outcomes, dtype=np.float64)
    if outcomes.ndim != 2 or outcomes.shape[0] != len(valves):
        raise ValueError(f"outcomes must be n_valves x n_storms ({len(valves)} rows), got {outcomes.shape}")
    _check_quantile(quantile)
    if not (math.isfinite(tolerance) and tolerance >= 0.0):
        raise ValueError(f"tolerance must be finite and >= 0, got {tolerance!r}")
    upper = np.quantile(outcomes, quantile, axis=1)
    best = int(np.argmin(upper))
    met = outcomes <= math.exp(tolerance)
    idx = np.flatnonzero(met.all(axis=1))
    ranges = _runs(idx, valves)
    rows = idx if len(idx) else np.array([best])
    failed, failed_below, failed_above = (~met).sum(axis=1), None, None
    if len(idx):
        below, above = valves < ranges[0][0], valves > ranges[-1][1]
        failed_below = int(failed[below].min()) if below.any() else None
        failed_above = int(failed[above].min()) if above.any() else None
    near = np.flatnonzero(met.mean(axis=1) >= quantile)
    extra = {}
    if len(near) and not np.array_equal(near, idx):
        runs = _runs(near, valves)
        run = next((r for r in runs if r[0] <= valves[best] <= r[1]), runs[0])
        inside = (valves >= run[0]) & (valves <= run[1])
        extra = {"near_range": run, "near_worst_deviation": _worst_deviation(outcomes[inside])}
    rec = RiskAwareRecommendation(
        valve=float(valves[best]), quantile=float(quantile), value=float(upper[best]),
        meets=[float(v) for v in valves[idx]], ranges=ranges, worst_deviation=_worst_deviation(outcomes[rows]),
        n_storms=outcomes.shape[1], storms_met_at_valve=int(met[best].sum()), tolerance=float(tolerance),
        extra=extra, threshold=float(threshold), mean=float(outcomes[best].mean()),
        failed_below=failed_below, failed_above=failed_above)
    rec.text = describe_risk(rec)
    return rec


def model_recommendation(prediction: pd.DataFrame, valves: np.ndarray, outcomes: np.ndarray,
                         quantile: float = 0.95, tolerance: float = 0.0) -> dict:
    r"""The risk-aware decision a model would make, checked against the empirical outcomes.

    The model's decision is the argmin over the grid of its predictive ``quantile``,
    ``mean + z_q std`` (Gaussian, ``z_q`` the standard normal ``quantile``).

    Args:
        prediction: :func:`~stormbo.experiments.uq.predict` on ``valves``.
        valves: ``n_valves`` openings.
        outcomes: ``n_valves x n_storms`` empirical performances.
        quantile: The upper quantile.
        tolerance: As for :func:`risk_aware`.

    Returns:
        Plain data: ``valve``, ``predicted_quantile``, ``empirical_quantile`` (numpy's
        linear interpolation over the storms there), ``storms_met`` and ``n_storms``.
    """
    from scipy.stats import norm

    _check_quantile(quantile)
    predicted = prediction["mean"].to_numpy() + float(norm.ppf(quantile)) * prediction["std"].to_numpy()
    best = int(np.argmin(predicted))
    outcomes = np.asarray(outcomes, dtype=np.float64)
    return {"valve": float(np.asarray(valves)[best]), "predicted_quantile": float(predicted[best]),
            "empirical_quantile": float(np.quantile(outcomes[best], quantile)),
            "storms_met": int((outcomes[best] <= math.exp(tolerance)).sum()), "n_storms": int(outcomes.shape[1])}


def risk_bo_decision(optimizer: Any, valves: np.ndarray, outcomes: np.ndarray, tolerance: float = 0.0) -> dict:
    r"""Run a :class:`~stormbo.optim.RiskAwareBO` and check its decision against the grid.

    The recommended opening is simulated under every storm (``evaluate_storms``, ``n_w``
    simulations beyond the optimizer's budget), its empirical risk set beside the grid's best.

    Args:
        optimizer: A ``RiskAwareBO`` on the experiment's env (not yet run).
        valves: ``n_valves`` openings of the grid.
        outcomes: ``n_valves x n_storms`` empirical performances of the grid.
        tolerance: As for :func:`risk_aware` (a storm is met when its outcome is at most
            ``exp(tolerance)``).

    Returns:
        Plain data: ``valve``, ``simulations`` (the budget), ``risk``, ``alpha``,
        ``predicted`` (the optimizer's predicted risk), ``empirical`` (over every storm),
        ``grid_best`` and ``grid_best_valve`` (the grid's least risky opening), ``gap``
        (``empirical / grid_best - 1``), ``storms_met`` and ``n_storms``.
    """
    from stormbo.acquisition.risk import empirical_risk

    result = optimizer.run()
    x = np.asarray(result.recommended_x, dtype=np.float64)
    truth = optimizer.env.evaluate_storms(x[None, :])[0]
    grid = empirical_risk(outcomes, optimizer.risk, optimizer.alpha)
    best = int(np.argmin(grid))
    empirical = float(empirical_risk(truth, optimizer.risk, optimizer.alpha)[0])
    return {"valve": float(x[0]), "simulations": int(optimizer.budget), "risk": optimizer.risk,
            "alpha": float(optimizer.alpha), "predicted": float(result.risk), "empirical": empirical,
            "grid_best": float(grid[best]), "grid_best_valve": float(np.asarray(valves)[best]),
            "gap": empirical / float(grid[best]) - 1.0,
            "storms_met": int((truth <= math.exp(tolerance)).sum()), "n_storms": int(len(truth))}


# --- wording ---------------------------------------------------------------------------------

def describe_risk(rec: RiskAwareRecommendation) -> str:
    r"""The finding of :func:`risk_aware` in words, from its numbers alone."""
    n, pct = rec.n_storms, f"{100 * rec.quantile:g}%"
    what = (f"keep the outflow below {rec.threshold:g} m3/s without flooding" if rec.tolerance == 0.0 else
            f"keep flooding plus exceedance of {rec.threshold:g} m3/s below {100 * rec.tolerance:g}% of the inflow")
    keeps = what.replace("keep ", "keeps ", 1)
    if rec.meets:
        spans = " and ".join(f"{lo:.2f}" if lo == hi else f"{lo:.2f} to {hi:.2f}" for lo, hi in rec.ranges)
        single = len(rec.meets) == 1
        verb = keeps if single else what
        subject = f"Only the valve opening {spans}" if single else f"Valve openings {spans}"
        text = (f"{subject} {verb} under every one of the {n} storms; there the performance "
                f"deviates from its expected value by at most {rec.worst_deviation:.3f}, whichever storm occurs. ")
        parts = []
        if rec.failed_below is not None:
            parts.append(f"every smaller opening fails under at least {rec.failed_below}")
        if rec.failed_above is not None:
            parts.append(f"every wider one under at least {rec.failed_above}")
        if parts:
            sentence = " and ".join(parts)
            text += sentence[0].upper() + sentence[1:] + f" of the {n} storms. "
    else:
        text = (f"No valve opening {keeps} under all {n} storms; at the least risky one the "
                f"performance deviates from its expected value by up to {rec.worst_deviation:.3f}. ")
    if "near_range" in rec.extra:
        lo, hi = rec.extra["near_range"]
        text += (f"Openings {lo:.2f} to {hi:.2f} meet it under at least {pct} of the storms, deviating "
                 f"from their expected performance by at most {rec.extra['near_worst_deviation']:.3f}. ")
    text += (f"The opening that minimizes the {pct} quantile of the performance over the storms is "
             f"{rec.valve:.2f} ({pct} quantile {rec.value:.4f}, mean {rec.mean:.4f}); "
             f"it meets the objective under {rec.storms_met_at_valve} of {n} storms.")
    return text.strip()


def describe_model(decision: dict, n_samples: int, quantile: float, model: str = "MLH-GP") -> str:
    r"""A model's risk-aware decision (:func:`model_recommendation`) in one sentence.

    Args:
        decision: :func:`model_recommendation`.
        n_samples: The BO evaluations the model was fitted to.
        quantile: The upper quantile.
        model: The model's name in the text.
    """
    return (f"The {model} fitted to the {n_samples} BO evaluations recommends {decision['valve']:.2f} "
            f"(predicted {100 * quantile:g}% quantile {decision['predicted_quantile']:.4f}; empirically "
            f"{decision['empirical_quantile']:.4f}, meeting the objective under {decision['storms_met']} of "
            f"{decision['n_storms']} storms).")


def describe_risk_bo(decision: dict) -> str:
    r"""A :func:`risk_bo_decision` in one sentence."""
    name = {"cvar": "CVaR", "var": "VaR"}.get(decision["risk"], decision["risk"])
    level = f"_{decision['alpha']:g}" if decision["risk"] in ("cvar", "var") else ""
    return (f"Risk-aware BO ({name}{level}, {decision['simulations']} simulations of (opening, storm) pairs) "
            f"recommends {decision['valve']:.3f} (predicted {name}{level} {decision['predicted']:.4f}; empirically "
            f"{decision['empirical']:.4f} over the {decision['n_storms']} storms, {100 * decision['gap']:+.2f}% from "
            f"the grid's best {decision['grid_best']:.4f} at {decision['grid_best_valve']:.2f}; it meets the "
            f"objective under {decision['storms_met']} of {decision['n_storms']} storms).")


# --- helpers ---------------------------------------------------------------------------------

def _check_quantile(quantile: float) -> None:
    if not 0.5 <= quantile < 1.0:
        raise ValueError(f"quantile must be in [0.5, 1), got {quantile!r}")


def _worst_deviation(outcomes: np.ndarray) -> float:
    """Largest ``|outcome - mean over the storms|`` over the rows of ``outcomes``."""
    return float(np.abs(outcomes - outcomes.mean(axis=1, keepdims=True)).max())


def _runs(idx: np.ndarray, valves: np.ndarray) -> list[list[float]]:
    """The grid indices ``idx`` (increasing) as contiguous ``[low valve, high valve]`` runs."""
    runs = []
    for i in idx:
        if runs and i == runs[-1][2] + 1:
            runs[-1][1], runs[-1][2] = float(valves[i]), int(i)
        else:
            runs.append([float(valves[i]), float(valves[i]), int(i)])
    return [[lo, hi] for lo, hi, _ in runs]
