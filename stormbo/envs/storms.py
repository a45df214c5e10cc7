r"""Synthetic design-storm ensembles, written into private copies of a network's rain series.

A design storm is a hyetograph: a rain intensity (mm/h) held over each of ``n_steps``
equal steps. An ensemble is ``n_storms`` of them on the same steps, e.g. SCS Type II
24-h storms whose depths are drawn from a lognormal fitted to a design depth and its
uncertainty (the paper's Section 4.2 used the NOAA Atlas 14 Ann Arbor 24-h / 10-yr depth,
mean 3.26 in, each member an SCS Type II 24-h hyetograph at 5-min steps)::

    >>> from stormbo.envs.storms import StormEnsemble
    >>> storms = StormEnsemble.scs_type_ii(20, mean_depth=82.8, depth_cv=0.1, seed=0)
    >>> storms.depths          # 20 depths in mm
    >>> storms.to_csv("storms.csv"); StormEnsemble.from_csv("storms.csv") == storms
    True
    >>> storms.write_inp("theta.inp", "storm3.inp", 3)   # a copy with storm 3 as rain

An ensemble is plain data: the CSV has one row per step (``minute``: start of the step
in minutes from the start of the simulation) and one column per storm (intensity in
mm/h, or in/h for US-unit networks: whatever the network's rain gage expects); floats
are written with ``repr``, so a round trip is exact.

This module imports numpy only (plotting imports matplotlib when called).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from stormbo.envs.inp import write_rain

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "SCS_TYPE_II",
    "ATLAS14_ANN_ARBOR_24H_10YR_MM",
    "StormEnsemble",
    "scs_type_ii",
    "lognormal_depths",
]

#: SCS (NRCS) Type II 24-h mass curve: ``(hour, cumulative fraction of the depth)``,
#: the ordinates tabulated in TR-55 (1986) and Chow, Maidment & Mays (1988), Table 14.4.1.
SCS_TYPE_II = np.array([
    (0.0, 0.000), (2.0, 0.022), (4.0, 0.048), (6.0, 0.080), (7.0, 0.098), (8.0, 0.120),
    (8.5, 0.133), (9.0, 0.147), (9.5, 0.163), (9.75, 0.172), (10.0, 0.181), (10.5, 0.204),
    (11.0, 0.235), (11.5, 0.283), (11.75, 0.357), (12.0, 0.663), (12.5, 0.735), (13.0, 0.772),
    (13.5, 0.799), (14.0, 0.820), (16.0, 0.880), (20.0, 0.952), (24.0, 1.000),
])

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
    n = _positive_int(n, "n")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(_seed(seed))
    sigma2 = math.log1p((std / mean) ** 2)
    return rng.lognormal(math.log(mean) - sigma2 / 2.0, math.sqrt(sigma2), n)


@dataclass(frozen=True, eq=False)
class StormEnsemble:
    r"""``n_storms`` hyetographs on the same ``n_steps`` steps of ``step_minutes``.

    Attributes:
        intensity: ``n_storms x n_steps`` float64 array of intensities (depth units per
            hour; mm/h for SI networks such as theta), step ``k`` covering minutes
            ``[k * step_minutes, (k + 1) * step_minutes)`` from the start of the run.
        step_minutes: Length of a step in whole minutes.
        names: One name per storm (default ``storm_00``, ``storm_01``, ...).
    """

    intensity: np.ndarray
    step_minutes: int
    names: tuple[str, ...] = field(default=())

    def __post_init__(self):
        x = np.array(self.intensity, dtype=np.float64)
        if x.ndim == 1:
            x = x[None, :]
        if x.ndim != 2 or x.shape[0] < 1 or x.shape[1] < 1:
            raise ValueError(f"intensity must be n_storms x n_steps, got shape {np.shape(self.intensity)}")
        if not np.all(np.isfinite(x)) or np.any(x < 0.0):
            raise ValueError("intensities must be finite and >= 0")
        x.setflags(write=False)
        object.__setattr__(self, "intensity", x)
        object.__setattr__(self, "step_minutes", _positive_int(self.step_minutes, "step_minutes"))
        names = tuple(str(n) for n in self.names) or tuple(f"storm_{i:02d}" for i in range(x.shape[0]))
        if len(names) != x.shape[0]:
            raise ValueError(f"{len(names)} names for {x.shape[0]} storms")
        if len(set(names)) != len(names) or any(n == "minute" or not n or "," in n for n in names):
            raise ValueError(f"storm names must be distinct, non-empty, without commas, not 'minute': {names}")
        object.__setattr__(self, "names", names)

    # --- generators ----------------------------------------------------------------------

    @classmethod
    def scs_type_ii(
        cls,
        n_storms: int,
        mean_depth: float = ATLAS14_ANN_ARBOR_24H_10YR_MM,
        depth_cv: float = 0.1,
        seed: int = 0,
        duration_hours: float = 24.0,
        step_minutes: int = 5,
        depths: Sequence[float] | None = None,
    ) -> StormEnsemble:
        r"""SCS Type II storms with lognormal depths (mean ``mean_depth``, std
        ``depth_cv * mean_depth``), or with the given ``depths``.

        Args:
            n_storms: Number of storms, >= 1.
            mean_depth: Design depth (mean of the lognormal), e.g. mm.
            depth_cv: Its uncertainty as a coefficient of variation (std / mean), >= 0.
            seed: Seed of the depth draws: the same seed gives the same ensemble.
            duration_hours: Storm duration (the mass curve is stretched to it).
            step_minutes: Step of the hyetographs, whole minutes dividing the duration.
            depths: Explicit depths (``n_storms`` of them) instead of random ones.

        Returns:
            The ensemble, storms in the order drawn.
        """
        n_storms = _positive_int(n_storms, "n_storms")
        if depths is None:
            if not (math.isfinite(depth_cv) and depth_cv >= 0.0):
                raise ValueError(f"depth_cv must be finite and >= 0, got {depth_cv!r}")
            depths = lognormal_depths(mean_depth, depth_cv * mean_depth, n_storms, seed)
        depths = np.asarray(depths, dtype=np.float64).reshape(-1)
        if len(depths) != n_storms:
            raise ValueError(f"{len(depths)} depths given for {n_storms} storms")
        rows = [scs_type_ii(d, duration_hours, step_minutes) for d in depths]
        return cls(np.vstack(rows), step_minutes)

    # --- views ---------------------------------------------------------------------------

    @property
    def n_storms(self) -> int:
        return self.intensity.shape[0]

    @property
    def n_steps(self) -> int:
        return self.intensity.shape[1]

    @property
    def duration_minutes(self) -> int:
        """Length of the hyetographs in minutes."""
        return self.n_steps * self.step_minutes

    @property
    def depths(self) -> np.ndarray:
        """``n_storms`` storm depths (intensity x step, summed)."""
        return self.intensity.sum(axis=1) * (self.step_minutes / 60.0)

    @property
    def peaks(self) -> np.ndarray:
        """``n_storms`` peak intensities."""
        return self.intensity.max(axis=1)

    def __len__(self) -> int:
        return self.n_storms

    def __getitem__(self, index: int | slice | Sequence[int]) -> StormEnsemble:
        """A sub-ensemble: ``storms[:5]``, ``storms[[0, 3]]``."""
        rows = np.arange(self.n_storms)[index]
        rows = np.atleast_1d(rows)
        return StormEnsemble(self.intensity[rows], self.step_minutes, tuple(self.names[i] for i in rows))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, StormEnsemble):
            return NotImplemented
        return (self.step_minutes == other.step_minutes and self.names == other.names
                and self.intensity.shape == other.intensity.shape
                and bool(np.array_equal(self.intensity, other.intensity)))

    def __hash__(self):
        return hash((self.step_minutes, self.names, self.intensity.tobytes()))

    def __repr__(self) -> str:
        d = self.depths
        return (f"StormEnsemble({self.n_storms} storms x {self.n_steps} steps of {self.step_minutes} min, "
                f"depths {d.min():.4g}-{d.max():.4g})")

    # --- plain data ----------------------------------------------------------------------

    def to_csv(self, path: str | os.PathLike) -> Path:
        r"""Write the ensemble: ``minute`` (start of each step), then one column per storm.

        Returns:
            The path written.
        """
        path = Path(path)
        with open(path, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["minute", *self.names])
            for k in range(self.n_steps):
                writer.writerow([k * self.step_minutes, *(repr(float(v)) for v in self.intensity[:, k])])
        return path

    @classmethod
    def from_csv(cls, path: str | os.PathLike) -> StormEnsemble:
        r"""Read an ensemble written by :meth:`to_csv` (steps must be equal and start at 0).

        Raises:
            ValueError: the file is not such a table.
        """
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        if len(rows) < 2 or not rows[0] or rows[0][0] != "minute" or len(rows[0]) < 2:
            raise ValueError(f"{path}: not a storm ensemble (header 'minute,<storm>,...' and one row per step)")
        names = tuple(rows[0][1:])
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
        return cls(values.T, step, names)

    def plot(self, ax: Axes | None = None, cumulative: bool = False) -> Figure:
        r"""Every hyetograph (or mass curve) against hours, the heaviest storm darkest.

        Args:
            ax: Axes to draw on (default: a new figure).
            cumulative: Plot cumulative depth instead of intensity.

        Returns:
            The matplotlib Figure.
        """
        import matplotlib.pyplot as plt

        if ax is None:
            fig, ax = plt.subplots(figsize=(6.4, 3.6))
        else:
            fig = ax.figure
        hours = np.arange(self.n_steps + 1) * self.step_minutes / 60.0
        depths = self.depths
        span = max(float(depths.max() - depths.min()), 1e-12)
        for i in np.argsort(depths):
            shade = plt.cm.Blues(0.35 + 0.6 * (depths[i] - depths.min()) / span)
            if cumulative:
                y = np.concatenate([[0.0], np.cumsum(self.intensity[i]) * self.step_minutes / 60.0])
                ax.plot(hours, y, color=shade, lw=1)
            else:
                ax.stairs(self.intensity[i], hours, color=shade, lw=1)
        ax.set_xlabel("hours")
        ax.set_ylabel("cumulative depth" if cumulative else "intensity (per hour)")
        ax.set_title(f"{self.n_storms} storms, depths {depths.min():.3g}-{depths.max():.3g}")
        fig.tight_layout()
        return fig

    # --- into a network ------------------------------------------------------------------

    def write_inp(
        self,
        base_inp: str | os.PathLike,
        path: str | os.PathLike,
        index: int,
        gage: str = "1",
        drain_hours: float | None = 12.0,
    ) -> Path:
        r"""Write a copy of ``base_inp`` whose rain gage ``gage`` reads storm ``index``
        (its series replaced, the run ending ``drain_hours`` after the storm; see
        :func:`stormbo.envs.inp.write_rain`).

        Args:
            base_inp: The network (read, never written).
            path: Where to write the copy.
            index: Storm index in ``[0, n_storms)``.
            gage: Id of the rain gage to rewrite; it must read a TIMESERIES.
            drain_hours: Simulated hours after the storm, > 0, or None (the network's end).

        Returns:
            The path written.
        """
        if not (isinstance(index, (int, np.integer)) and 0 <= index < self.n_storms):
            raise ValueError(f"storm index must be an integer in [0, {self.n_storms}), got {index!r}")
        return write_rain(base_inp, path, self.intensity[index], self.step_minutes, gage=gage,
                          drain_hours=drain_hours)


# --- helpers ----------------------------------------------------------------------------

def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def _n_steps(duration_hours: float, step_minutes: int) -> int:
    step_minutes = _positive_int(step_minutes, "step_minutes")
    if not (math.isfinite(duration_hours) and duration_hours > 0):
        raise ValueError(f"duration_hours must be finite and > 0, got {duration_hours!r}")
    total = duration_hours * 60.0
    n = round(total / step_minutes)
    if n < 1 or abs(n * step_minutes - total) > 1e-9:
        raise ValueError(f"step_minutes={step_minutes} does not divide a {duration_hours} h storm")
    return int(n)
