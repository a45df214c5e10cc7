r"""Synthetic design-storm ensembles, written into private copies of a network's rain series.

A design storm is a hyetograph: a rain intensity (mm/h) held over each of ``n_steps``
equal steps. An ensemble is ``n_storms`` of them on the same steps, e.g. SCS Type II
24-h storms whose depths are drawn from a lognormal fitted to a design depth and its
uncertainty (the paper's Section 4.2 used the NOAA Atlas 14 Ann Arbor 24-h / 10-yr depth,
mean 3.26 in, each member an SCS Type II 24-h hyetograph at 5-min steps)::

    >>> from stormbo.storms.ensemble import StormEnsemble
    >>> storms = StormEnsemble.scs_type_ii(20, mean_depth=82.8, depth_cv=0.1, seed=0)
    >>> storms.depths          # 20 depths in mm
    >>> storms.to_csv("storms.csv"); StormEnsemble.from_csv("storms.csv") == storms
    True
    >>> storms.write_inp("theta.inp", "storm3.inp", 3)   # a copy with storm 3 as rain

An ensemble is plain data: the CSV has one row per step (``minute``: start of the step
in minutes from the start of the simulation) and one column per storm (intensity in
mm/h, or in/h for US-unit networks: whatever the network's rain gage expects); floats
are written with ``repr``, so a round trip is exact. Recorded or designed events of your own
(one CSV of ``time, intensity`` each) become an ensemble with :meth:`StormEnsemble.from_events`;
:meth:`StormEnsemble.features` describes each storm by numbers (depth, peak, timing) for models
that generalize across storms. :meth:`StormEnsemble.write_inp` rewrites every rain gage of the
network (or the ones named) to read a storm.

Storms that differ in more than depth (:meth:`StormEnsemble.perturbed_design`): each member
draws its depth, its duration (the depth scaled to it by a depth-duration power law), its SCS
type (I, IA, II or III: the peak's position and sharpness) and a linear gradient of depth
across the network's gages (``gage_factors``: the rain of gage ``g`` in storm ``k`` is
``gage_factors[g][k]`` times the storm's hyetograph; their mean over the gages is 1); the
draws and the hyetographs are in :mod:`stormbo.storms.hyetographs`.

This module imports numpy only (plotting imports matplotlib when called).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from stormbo.engine.inp import write_rain
from stormbo.storms.events import read_event
from stormbo.storms.gages import own_series, rain_gages
from stormbo.storms.hyetographs import (
    ATLAS14_ANN_ARBOR_24H_10YR_MM,
    _n_steps,
    design_storm_draws,
    gradient_factors,
    lognormal_depths,
    scs_hyetograph,
    scs_type_ii,
)
from stormbo.storms.tables import read_ensemble, write_ensemble
from stormbo.validation import integer

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["StormEnsemble"]
@dataclass(frozen=True, eq=False)
class StormEnsemble:
    r"""``n_storms`` hyetographs on the same ``n_steps`` steps of ``step_minutes``.

    Attributes:
        intensity: ``n_storms x n_steps`` float64 array of intensities (depth units per
            hour; mm/h for SI networks such as theta), step ``k`` covering minutes
            ``[k * step_minutes, (k + 1) * step_minutes)`` from the start of the run.
        step_minutes: Length of a step in whole minutes.
        names: One name per storm (default ``storm_00``, ``storm_01``, ...).
        gage_factors: ``{gage id: n_storms array}`` of relative depths, > 0: gage ``g``
            reads ``gage_factors[g][k] * intensity[k]`` in storm ``k`` (a storm that varies
            in space); a gage not named reads ``intensity[k]``. Empty by default (the same
            rain on every gage).
    """

    intensity: np.ndarray
    step_minutes: int
    names: tuple[str, ...] = field(default=())
    gage_factors: dict[str, np.ndarray] = field(default_factory=dict)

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
        object.__setattr__(self, "step_minutes", integer(self.step_minutes, "step_minutes"))
        names = tuple(str(n) for n in self.names) or tuple(f"storm_{i:02d}" for i in range(x.shape[0]))
        if len(names) != x.shape[0]:
            raise ValueError(f"{len(names)} names for {x.shape[0]} storms")
        if len(set(names)) != len(names) or any(n == "minute" or not n or "," in n for n in names):
            raise ValueError(f"storm names must be distinct, non-empty, without commas, not 'minute': {names}")
        object.__setattr__(self, "names", names)
        factors = {}
        for gage, values in dict(self.gage_factors).items():
            f = np.array(values, dtype=np.float64).reshape(-1)
            if len(f) != x.shape[0] or not np.all(np.isfinite(f)) or np.any(f <= 0.0):
                raise ValueError(f"gage_factors[{gage!r}] must be {x.shape[0]} finite factors > 0, got {values!r}")
            if not str(gage) or "," in str(gage) or str(gage) != str(gage).strip():
                raise ValueError(f"gage ids must be non-empty, without commas or blanks around, got {gage!r}")
            f.setflags(write=False)
            factors[str(gage)] = f
        object.__setattr__(self, "gage_factors", factors)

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
        n_storms = integer(n_storms, "n_storms")
        if depths is None:
            if not (math.isfinite(depth_cv) and depth_cv >= 0.0):
                raise ValueError(f"depth_cv must be finite and >= 0, got {depth_cv!r}")
            depths = lognormal_depths(mean_depth, depth_cv * mean_depth, n_storms, seed)
        depths = np.asarray(depths, dtype=np.float64).reshape(-1)
        if len(depths) != n_storms:
            raise ValueError(f"{len(depths)} depths given for {n_storms} storms")
        rows = [scs_type_ii(d, duration_hours, step_minutes) for d in depths]
        return cls(np.vstack(rows), step_minutes)

    @classmethod
    def perturbed_design(
        cls,
        n_storms: int,
        mean_depth: float,
        gages: dict[str, tuple[float, float]] | None = None,
        depth_cv: float = 0.25,
        seed: int = 0,
        design_hours: float = 6.0,
        duration_range: tuple[float, float] = (3.0, 12.0),
        duration_exponent: float = 0.25,
        types: Sequence[str] = ("I", "IA", "II", "III"),
        max_gradient: float = 0.3,
        step_minutes: int = 5,
    ) -> StormEnsemble:
        r"""Perturbed design storms: depth, duration, SCS type and a spatial gradient drawn
        per storm (:func:`design_storm_draws`, whose arguments these are).

        Storm ``k`` is :func:`scs_hyetograph` of ``depth[k]``, ``types[type[k]]`` and
        ``duration_hours[k]``, dry after its end up to the longest duration of the range; on
        gage ``g`` of ``gages`` (``{id: (x, y)}``, e.g. the network's ``[SYMBOLS]``) it is
        scaled by the linear field's factor (:func:`gradient_factors`; None: the same rain
        everywhere).

        Returns:
            The ensemble, storms in the order drawn, named ``storm_00``...
        """
        draws = design_storm_draws(n_storms, mean_depth, depth_cv=depth_cv, seed=seed, design_hours=design_hours,
                                   duration_range=duration_range, duration_exponent=duration_exponent,
                                   types=types, max_gradient=max_gradient, step_minutes=step_minutes)
        width = _n_steps(math.ceil(max(duration_range) * 60.0 / step_minutes) * step_minutes / 60.0, step_minutes)
        rows = [scs_hyetograph(d, types[int(t)], float(h), step_minutes, n_steps=width)
                for d, t, h in zip(draws["depth"], draws["type"], draws["duration_hours"])]
        factors = {} if not gages else gradient_factors(gages, draws["gradient"], draws["direction"])
        return cls(np.vstack(rows), step_minutes, gage_factors=factors)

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

    def gage_intensity(self, index: int, gage: str) -> np.ndarray:
        """The ``n_steps`` intensities gage ``gage`` reads in storm ``index``."""
        factor = self.gage_factors.get(gage)
        return self.intensity[index] if factor is None else self.intensity[index] * factor[index]

    def features(self) -> dict[str, np.ndarray]:
        r"""Numbers that describe each storm, for models that generalize across storms.

        Returns:
            ``{name: n_storms array}``: ``depth`` (depth units), ``peak`` (peak intensity,
            per hour), ``centroid_minute`` (the rain's centre of mass in time, from the start
            of the run; 0 for a dry storm), ``peak_minute`` (middle of the first step of
            peak intensity) and ``wet_minutes`` (minutes with rain); with ``gage_factors``
            also ``rain_<gage>`` (the gage's relative depth) for each gage named.
        """
        x, step = self.intensity, self.step_minutes
        mid = (np.arange(self.n_steps) + 0.5) * step
        total = x.sum(axis=1)
        centroid = np.divide(x @ mid, total, out=np.zeros(self.n_storms), where=total > 0)
        out = {"depth": self.depths, "peak": self.peaks, "centroid_minute": centroid,
               "peak_minute": mid[np.argmax(x, axis=1)], "wet_minutes": (x > 0).sum(axis=1) * float(step)}
        out.update({f"rain_{g}": f.copy() for g, f in self.gage_factors.items()})
        return out

    def __len__(self) -> int:
        return self.n_storms

    def __getitem__(self, index: int | slice | Sequence[int]) -> StormEnsemble:
        """A sub-ensemble: ``storms[:5]``, ``storms[[0, 3]]``."""
        rows = np.arange(self.n_storms)[index]
        rows = np.atleast_1d(rows)
        return StormEnsemble(self.intensity[rows], self.step_minutes, tuple(self.names[i] for i in rows),
                             {g: f[rows] for g, f in self.gage_factors.items()})

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, StormEnsemble):
            return NotImplemented
        return (self.step_minutes == other.step_minutes and self.names == other.names
                and self.intensity.shape == other.intensity.shape
                and bool(np.array_equal(self.intensity, other.intensity))
                and list(self.gage_factors) == list(other.gage_factors)
                and all(np.array_equal(f, other.gage_factors[g]) for g, f in self.gage_factors.items()))

    def __hash__(self):
        return hash((self.step_minutes, self.names, self.intensity.tobytes(),
                     tuple((g, f.tobytes()) for g, f in self.gage_factors.items())))

    def __repr__(self) -> str:
        d = self.depths
        return (f"StormEnsemble({self.n_storms} storms x {self.n_steps} steps of {self.step_minutes} min, "
                f"depths {d.min():.4g}-{d.max():.4g})")

    # --- plain data ----------------------------------------------------------------------

    def to_csv(self, path: str | os.PathLike) -> Path:
        r"""Write the ensemble: ``minute`` (start of each step), then one column per storm;
        with ``gage_factors``, one more row per gage after the steps, its first cell
        ``gage:<id>``, then the gage's factor in each storm.

        Returns:
            The path written.
        """
        return write_ensemble(path, self.names, self.step_minutes, self.intensity, self.gage_factors)

    @classmethod
    def from_csv(cls, path: str | os.PathLike) -> StormEnsemble:
        r"""Read an ensemble written by :meth:`to_csv` (steps must be equal and start at 0).

        Raises:
            ValueError: the file is not such a table.
        """
        intensity, step, names, factors = read_ensemble(path)
        return cls(intensity, step, names, factors)

    @classmethod
    def from_events(cls, events: Sequence[str | os.PathLike], names: Sequence[str] | None = None) -> StormEnsemble:
        r"""An ensemble of your own events, one CSV of ``time, intensity`` per storm.

        Each file has two columns (a header row is optional): the time a rain intensity
        starts, and the intensity (the rain gage's units per hour), held until the next
        row; the last row is held for one step. Times are minutes from the start of the run
        (``0, 5, 10``), SWMM's ``H:MM`` from the start (``0:00, 0:05``), or date-times
        (``2024-07-05 12:00``, ``07/05/2024 12:00``; then relative to the first row). The
        steps of one file must be equal (SWMM's INTENSITY gages read a fixed interval); files
        with different steps are put on their greatest common step (each value repeated,
        so the depths are unchanged), a file starting after minute 0 gets dry steps before
        it, and shorter events get dry steps after them, up to the longest.

        Args:
            events: The CSV paths, one per storm.
            names: One name per storm (default: the files' stems).

        Returns:
            The ensemble, storms in the order given.

        Raises:
            ValueError: an unreadable file (naming it and the row), unequal steps, a
                negative or non-finite intensity.
        """
        events = [Path(e) for e in events]
        if not events:
            raise ValueError("events is empty: give at least one CSV of time, intensity")
        tables = [read_event(path) for path in events]
        step = math.gcd(*(s for _, _, s in tables))
        rows = []
        for start, values, s in tables:
            rows.append(np.concatenate([np.zeros(start // step), np.repeat(values, s // step)]))
        width = max(len(r) for r in rows)
        intensity = np.vstack([np.pad(r, (0, width - len(r))) for r in rows])
        names = tuple(names) if names is not None else tuple(p.stem for p in events)
        return cls(intensity, step, names)

    def plot(self, ax: Axes | None = None, cumulative: bool = False) -> Figure:
        r"""Every hyetograph (or mass curve) against hours, the heaviest storm darkest
        (:func:`stormbo.storms.plot.plot_ensemble`)."""
        from stormbo.storms.plot import plot_ensemble  # matplotlib only when asked

        return plot_ensemble(self, ax, cumulative)

    # --- into a network ------------------------------------------------------------------

    def write_inp(
        self,
        base_inp: str | os.PathLike,
        path: str | os.PathLike,
        index: int,
        gage: str | Sequence[str] | None = None,
        drain_hours: float | None = 12.0,
    ) -> Path:
        r"""Write a copy of ``base_inp`` whose rain gages read storm ``index`` (their series
        replaced, the run ending ``drain_hours`` after the storm; see
        :func:`stormbo.engine.inp.write_rain`).

        Args:
            base_inp: The network (read, never written).
            path: Where to write the copy.
            index: Storm index in ``[0, n_storms)``.
            gage: The rain gage(s) to rewrite, one id or several; default: every gage of
                the network (:func:`stormbo.storms.gages.rain_gages`). Each must read a TIMESERIES; the same
                storm falls on all of them, scaled on each gage of ``gage_factors`` (such a
                gage gets a series of its own, ``STORM_<id>``; the others keep theirs).
            drain_hours: Simulated hours after the storm, > 0, or None (the network's end).

        Returns:
            The path written.

        Raises:
            ValueError: a bad index, a network without rain gages, an unknown gage (the
                network's gages are named), a gage not reading a TIMESERIES, or a gage left
                out that reads the same series as one rewritten (it would get the storm too).
        """
        integer(index, "storm index", 0, self.n_storms - 1, bounds=f"[0, {self.n_storms})")
        gages = rain_gages(base_inp)
        if not gages:
            raise ValueError(f"{base_inp} has no rain gage in [RAINGAGES]")
        chosen = list(gages) if gage is None else [gage] if isinstance(gage, str) else [str(g) for g in gage]
        if not chosen:
            raise ValueError("gage is empty: name at least one rain gage (or None for all)")
        for g in chosen:
            if g not in gages:
                raise ValueError(f"no rain gage {g!r} in {base_inp}; its gages: {', '.join(gages)}")
            if gages[g] is None:
                raise ValueError(f"rain gage {g!r} of {base_inp} does not read a TIMESERIES")
        series = {gages[g] for g in chosen}
        shared = [g for g, s in gages.items() if g not in chosen and s in series]
        if shared:
            raise ValueError(f"rain gage(s) {', '.join(shared)} of {base_inp} read the same TIMESERIES as "
                             f"{', '.join(chosen)} and would get the storm too; name them as well")
        unknown = [g for g in self.gage_factors if g not in gages]
        if unknown:
            raise ValueError(f"gage_factors name gage(s) {', '.join(unknown)} not in {base_inp}; its gages: "
                             f"{', '.join(gages)}")
        source = base_inp
        scaled = [g for g in dict.fromkeys(chosen) if g in self.gage_factors]
        if scaled:  # each scaled gage reads a series of its own
            source = own_series(base_inp, path, scaled)
        for g in dict.fromkeys(chosen):
            source = write_rain(source, path, self.gage_intensity(index, g), self.step_minutes, gage=g,
                                drain_hours=drain_hours)
        return Path(path)
