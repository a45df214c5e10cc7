r"""Design hyetographs and their random draws: the SCS (NRCS) 24-h mass curves of types I,
IA, II and III, a hyetograph of any depth, duration and step cut from them, lognormal depths,
the draws of perturbed design storms (depth, duration, type, spatial gradient) and the
gradient's factor at each rain gage. Plain numpy; :class:`stormbo.storms.ensemble.StormEnsemble`
builds ensembles from them.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from stormbo.validation import integer

__all__ = [
    "SCS_TYPE_II",
    "SCS_TYPES",
    "ATLAS14_ANN_ARBOR_24H_10YR_MM",
    "scs_type_ii",
    "scs_hyetograph",
    "scs_peak_hour",
    "lognormal_depths",
    "design_storm_draws",
    "gradient_factors",
]


#: SCS (NRCS) Type II 24-h mass curve: ``(hour, cumulative fraction of the depth)``,
#: the ordinates tabulated in TR-55 (1986) and Chow, Maidment & Mays (1988), Table 14.4.1.
SCS_TYPE_II = np.array([
    (0.0, 0.000), (2.0, 0.022), (4.0, 0.048), (6.0, 0.080), (7.0, 0.098), (8.0, 0.120),
    (8.5, 0.133), (9.0, 0.147), (9.5, 0.163), (9.75, 0.172), (10.0, 0.181), (10.5, 0.204),
    (11.0, 0.235), (11.5, 0.283), (11.75, 0.357), (12.0, 0.663), (12.5, 0.735), (13.0, 0.772),
    (13.5, 0.799), (14.0, 0.820), (16.0, 0.880), (20.0, 0.952), (24.0, 1.000),
])

#: The four SCS (NRCS) 24-h mass curves, ``{type: (hour, cumulative fraction)}``: the ordinates
#: of TR-55 (1986) as tabulated in Chow, Maidment & Mays (1988), Table 14.4.1 (Type I and IA:
#: Pacific coast, the peak near hour 10 and 8; Type II: most of the US, the sharpest peak, at
#: hour 12; Type III: Gulf and Atlantic coasts, a broader peak at hour 12).
SCS_TYPES: dict[str, np.ndarray] = {
    "I": np.column_stack([SCS_TYPE_II[:, 0], [
        0.000, 0.035, 0.076, 0.125, 0.156, 0.194, 0.219, 0.254, 0.303, 0.362, 0.515, 0.583,
        0.624, 0.654, 0.669, 0.682, 0.706, 0.727, 0.748, 0.767, 0.830, 0.926, 1.000]]),
    "IA": np.column_stack([SCS_TYPE_II[:, 0], [
        0.000, 0.050, 0.116, 0.206, 0.268, 0.425, 0.480, 0.520, 0.550, 0.564, 0.577, 0.601,
        0.624, 0.645, 0.655, 0.664, 0.683, 0.701, 0.719, 0.736, 0.800, 0.906, 1.000]]),
    "II": SCS_TYPE_II,
    "III": np.column_stack([SCS_TYPE_II[:, 0], [
        0.000, 0.020, 0.043, 0.072, 0.089, 0.115, 0.130, 0.148, 0.167, 0.178, 0.189, 0.216,
        0.250, 0.298, 0.339, 0.500, 0.702, 0.751, 0.785, 0.811, 0.886, 0.957, 1.000]]),
}
for _table in SCS_TYPES.values():
    _table.setflags(write=False)

#: NOAA Atlas 14 point estimate of the Ann Arbor 24-h / 10-yr depth the paper's code used
#: (3.26 in), in mm.
ATLAS14_ANN_ARBOR_24H_10YR_MM = 3.26 * 25.4


def scs_type_ii(depth: float, duration_hours: float = 24.0, step_minutes: int = 5) -> np.ndarray:
    r"""An SCS Type II hyetograph: intensity per step, its integral exactly ``depth``.

    The 24-h mass curve :data:`SCS_TYPE_II` is interpolated linearly (times scaled by
    ``duration_hours / 24`` for other durations) at the step boundaries; each step's
    intensity is its depth increment over its length.

    Args:
        depth: Storm depth (mm, or in), >= 0.
        duration_hours: Storm duration, > 0.
        step_minutes: Step of the hyetograph in whole minutes; must divide the duration.

    Returns:
        ``n_steps`` array of intensities (depth units per hour),
        ``n_steps = 60 * duration_hours / step_minutes``.
    """
    n_steps = _n_steps(duration_hours, step_minutes)
    depth = float(depth)
    if not math.isfinite(depth) or depth < 0.0:
        raise ValueError(f"depth must be finite and >= 0, got {depth!r}")
    edges = np.arange(n_steps + 1) * (24.0 / n_steps)  # on the 24-h clock of the table
    mass = np.interp(edges, SCS_TYPE_II[:, 0], SCS_TYPE_II[:, 1])
    return np.diff(mass) * depth / (step_minutes / 60.0)


def lognormal_depths(mean: float, std: float, n: int, seed: int | np.random.Generator = 0) -> np.ndarray:
    r"""``n`` depths from the lognormal with the given mean and standard deviation.

    Moment matching: ``sigma^2 = log(1 + (std / mean)^2)``, ``mu = log(mean) - sigma^2 / 2``.

    Args:
        mean: Mean depth, > 0.
        std: Standard deviation of the depth, >= 0 (0: every depth equals ``mean``).
        n: Number of depths, >= 1.
        seed: Seed (or a ``numpy.random.Generator``).

    Returns:
        ``n`` array of depths.
    """
    if not (math.isfinite(mean) and mean > 0.0):
        raise ValueError(f"mean depth must be finite and > 0, got {mean!r}")
    if not (math.isfinite(std) and std >= 0.0):
        raise ValueError(f"depth std must be finite and >= 0, got {std!r}")
    n = integer(n, "n")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(_seed(seed))
    sigma2 = math.log1p((std / mean) ** 2)
    return rng.lognormal(math.log(mean) - sigma2 / 2.0, math.sqrt(sigma2), n)


def scs_peak_hour(kind: str) -> float:
    """Hour of the 24-h curve's peak: the middle of the steepest segment of its table."""
    table = SCS_TYPES[kind]
    k = int(np.argmax(np.diff(table[:, 1]) / np.diff(table[:, 0])))
    return float(0.5 * (table[k, 0] + table[k + 1, 0]))


def scs_hyetograph(depth: float, kind: str = "II", duration_hours: float = 24.0, step_minutes: int = 5,
                   n_steps: int | None = None, window: str = "nested") -> np.ndarray:
    r"""An SCS hyetograph of type ``kind`` (:data:`SCS_TYPES`), its integral exactly ``depth``.

    The SCS curves are built *nested* (TR-55: the window of the 24-h curve around its peak
    holds the depth of that shorter duration), so a storm shorter than 24 h is the
    ``duration_hours`` of the curve around the peak, renormalized to ``depth`` (``window="nested"``, the default;
    the window starts at ``t_p (1 - D / 24)`` for the peak hour ``t_p`` (:func:`scs_peak_hour`)
    and duration ``D``, so the peak falls at the same fraction ``t_p / 24`` of the storm).
    The peak intensity then hardly depends on the duration (type II, 5-min steps, 3.75 in
    in 6 h: 6.5 in/h, gamma's own storm 7.3 in/h). ``window="stretch"`` squeezes the whole
    24-h curve into the duration instead (:func:`scs_type_ii`'s way; a 6-h type II storm then
    peaks at 4x the 24-h intensity, 14 in/h for 3.75 in). The curve is interpolated
    linearly at the step boundaries; dry steps after the storm up to ``n_steps``.

    Args:
        depth: Storm depth, >= 0.
        kind: ``"I"``, ``"IA"``, ``"II"`` or ``"III"``.
        duration_hours: Storm duration, > 0 and <= 24, a whole number of steps.
        step_minutes: Step of the hyetograph in whole minutes.
        n_steps: Length of the returned series (default: the storm's own steps).
        window: ``"nested"`` or ``"stretch"``.

    Returns:
        ``n_steps`` array of intensities (depth units per hour).
    """
    if kind not in SCS_TYPES:
        raise ValueError(f"unknown SCS type {kind!r}; choose among {', '.join(SCS_TYPES)}")
    if window not in ("nested", "stretch"):
        raise ValueError(f"window must be 'nested' or 'stretch', got {window!r}")
    steps = _n_steps(duration_hours, step_minutes)
    if window == "nested" and duration_hours > 24.0 + 1e-12:
        raise ValueError(f"a nested SCS storm lasts at most 24 h, got {duration_hours!r}")
    depth = float(depth)
    if not math.isfinite(depth) or depth < 0.0:
        raise ValueError(f"depth must be finite and >= 0, got {depth!r}")
    n_steps = steps if n_steps is None else integer(n_steps, "n_steps")
    if n_steps < steps:
        raise ValueError(f"n_steps={n_steps} is shorter than the {steps}-step storm")
    table = SCS_TYPES[kind]
    if window == "stretch":
        edges = np.arange(steps + 1) * (24.0 / steps)
    else:
        start = scs_peak_hour(kind) * (1.0 - duration_hours / 24.0)
        edges = start + np.arange(steps + 1) * (duration_hours / steps)
    mass = np.interp(edges, table[:, 0], table[:, 1])
    fraction = np.diff(mass) / (mass[-1] - mass[0])
    return np.pad(fraction * depth / (step_minutes / 60.0), (0, n_steps - steps))


def design_storm_draws(
    n_storms: int,
    mean_depth: float,
    depth_cv: float = 0.25,
    seed: int = 0,
    design_hours: float = 6.0,
    duration_range: tuple[float, float] = (3.0, 12.0),
    duration_exponent: float = 0.25,
    types: Sequence[str] = ("I", "IA", "II", "III"),
    max_gradient: float = 0.3,
    step_minutes: int = 5,
) -> dict[str, np.ndarray]:
    r"""The random parameters of :meth:`StormEnsemble.perturbed_design`, drawn in this order
    from one ``numpy.random.default_rng(seed)``:

    - ``design_depth``: lognormal, mean ``mean_depth``, std ``depth_cv * mean_depth`` (the
      depth the storm would have at the design duration);
    - ``duration_hours``: uniform on ``duration_range``, rounded to whole steps;
      ``depth = design_depth * (duration_hours / design_hours) ** duration_exponent``
      (a longer storm of the same frequency is deeper, less intense);
    - ``type``: uniform among ``types`` (index into it);
    - ``gradient`` uniform on ``[0, max_gradient]`` and ``direction`` uniform on
      ``[0, 2 pi)``: a linear field of relative depth ``1 + gradient * (u . r) / R`` across
      the gages (``u`` the direction, ``r`` a gage's offset from the gages' centroid, ``R``
      the largest ``|r|``), i.e. a gage's depth differs from the centroid's by up to ``+-gradient``.

    Args:
        n_storms: Number of storms, >= 1.
        mean_depth: Mean depth at the design duration.
        depth_cv: Coefficient of variation of that depth, >= 0.
        seed: Seed: the same seed gives the same draws.
        design_hours: The design duration.
        duration_range: ``(shortest, longest)`` duration in hours.
        duration_exponent: Exponent of the depth-duration law, >= 0.
        types: SCS types to draw from (keys of :data:`SCS_TYPES`).
        max_gradient: Largest relative depth difference from the centroid, in [0, 1).
        step_minutes: Step the durations are rounded to.

    Returns:
        ``{name: n_storms array}`` with ``design_depth``, ``depth``, ``duration_hours``,
        ``type`` (int index into ``types``), ``gradient``, ``direction``.
    """
    n_storms = integer(n_storms, "n_storms")
    step_minutes = integer(step_minutes, "step_minutes")
    lo, hi = (float(v) for v in duration_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
        raise ValueError(f"duration_range must be 0 < shortest <= longest, got {duration_range!r}")
    if not (math.isfinite(duration_exponent) and duration_exponent >= 0.0):
        raise ValueError(f"duration_exponent must be finite and >= 0, got {duration_exponent!r}")
    if not types or any(t not in SCS_TYPES for t in types):
        raise ValueError(f"types must be among {', '.join(SCS_TYPES)}, got {types!r}")
    if not (math.isfinite(max_gradient) and 0.0 <= max_gradient < 1.0):
        raise ValueError(f"max_gradient must be in [0, 1), got {max_gradient!r}")
    if not (math.isfinite(design_hours) and design_hours > 0.0):
        raise ValueError(f"design_hours must be finite and > 0, got {design_hours!r}")
    rng = np.random.default_rng(_seed(seed))
    design = lognormal_depths(mean_depth, depth_cv * mean_depth, n_storms, rng)
    step_hours = step_minutes / 60.0
    duration = np.maximum(np.round(rng.uniform(lo, hi, n_storms) / step_hours), 1.0) * step_hours
    kind = rng.integers(0, len(types), n_storms)
    gradient = rng.uniform(0.0, max_gradient, n_storms)
    direction = rng.uniform(0.0, 2.0 * math.pi, n_storms)
    depth = design * (duration / design_hours) ** duration_exponent
    return {"design_depth": design, "depth": depth, "duration_hours": duration, "type": kind,
            "gradient": gradient, "direction": direction}


def gradient_factors(coordinates: dict[str, tuple[float, float]], gradient: np.ndarray,
                     direction: np.ndarray) -> dict[str, np.ndarray]:
    r"""Relative depths of a linear rain field at each gage (see :func:`design_storm_draws`).

    Args:
        coordinates: ``{gage: (x, y)}``, at least one gage.
        gradient: ``n_storms`` largest relative differences, in [0, 1).
        direction: ``n_storms`` directions of increasing rain (radians).

    Returns:
        ``{gage: n_storms factors}``, their mean over the gages exactly 1 (up to rounding).
    """
    names = list(coordinates)
    if not names:
        raise ValueError("coordinates is empty: give at least one gage")
    xy = np.array([coordinates[g] for g in names], dtype=np.float64).reshape(len(names), 2)
    r = xy - xy.mean(axis=0)
    reach = float(np.sqrt((r ** 2).sum(axis=1)).max())
    r = r / reach if reach > 0 else r
    u = np.column_stack([np.cos(direction), np.sin(direction)])  # n_storms x 2
    fields = 1.0 + np.asarray(gradient, dtype=np.float64)[:, None] * (u @ r.T)  # n_storms x n_gages
    return {g: fields[:, j].copy() for j, g in enumerate(names)}


def _seed(seed) -> int:
    return integer(seed, "seed", low=0)


def _n_steps(duration_hours: float, step_minutes: int) -> int:
    step_minutes = integer(step_minutes, "step_minutes")
    if not (math.isfinite(duration_hours) and duration_hours > 0):
        raise ValueError(f"duration_hours must be finite and > 0, got {duration_hours!r}")
    total = duration_hours * 60.0
    n = round(total / step_minutes)
    if n < 1 or abs(n * step_minutes - total) > 1e-9:
        raise ValueError(f"step_minutes={step_minutes} does not divide a {duration_hours} h storm")
    return int(n)
