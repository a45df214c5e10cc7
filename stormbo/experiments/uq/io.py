r"""The experiment's result and its files: :class:`UQResult`, :func:`write_uq`, :func:`read_uq`.

Every table is a CSV written by pandas (floats as their shortest round-trip repr) and read
back with round-trip float parsing, so a result read from disk equals the one written, bit
for bit; a figure or a table of a 20-minute run is redrawn from the files in a second.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from stormbo.experiments.uq.recommendation import RiskAwareRecommendation

if TYPE_CHECKING:
    from stormbo.scenarios import UncertainTheta

SAMPLINGS = ("uniform", "bo")

# pandas >= 3.1 parses every float round-trip and deprecates the option; older pandas needs it.
_ROUND_TRIP = {} if tuple(int(p) for p in pd.__version__.split(".")[:2]) >= (3, 1) else {"float_precision": "round_trip"}


def read_csv(path: str | Path) -> pd.DataFrame:
    r"""A CSV of this package as a DataFrame, every float exactly as written."""
    return pd.read_csv(path, **_ROUND_TRIP)


def read_table(path: str | Path) -> tuple[list[str], np.ndarray]:
    r"""A numeric CSV (e.g. ``empirical_outcomes.csv``): its header and values.

    Returns:
        ``(header, rows x columns float64 array)``, every float exactly as written.

    Raises:
        ValueError: naming the file if it is empty or not numeric.
    """
    try:
        frame = read_csv(path)
    except pd.errors.EmptyDataError:
        raise ValueError(f"{path} is empty") from None
    try:
        values = frame.to_numpy(dtype=np.float64)
    except ValueError as exc:
        raise ValueError(f"{path}: not a numeric table: {exc}") from None
    return [str(c) for c in frame.columns], values


def write_table(path: str | Path, header: list[str], values: np.ndarray) -> None:
    r"""Write ``rows x len(header)`` float values as a CSV that :func:`read_table` reads back
    bit for bit."""
    pd.DataFrame(np.asarray(values, dtype=np.float64), columns=header).to_csv(path, index=False)


@dataclass
class UQResult:
    r"""What :func:`~stormbo.experiments.uq.run_uq` returns (everything it also writes).

    Attributes:
        valves: ``n_valves`` grid.
        outcomes: ``n_valves x n_storms`` empirical performances.
        empirical: ``valve``, ``mean``, ``std`` (:func:`~stormbo.experiments.uq.empirical_summary`).
        samples: ``{"bo" | "uniform": DataFrame valve, storm, y}``.
        predictions: ``{(model, sampling): DataFrame valve, mean, std, noise_std}`` of
            ``n_valves`` rows each.
        metrics: ``model``, ``sampling``, ``std_error``, ``coverage95``.
        noise: :func:`~stormbo.experiments.uq.noise_dependence`.
        recommendation: :func:`~stormbo.experiments.uq.risk_aware` on the empirical outcomes.
        model_recommendation: :func:`~stormbo.experiments.uq.model_recommendation` of the MLH-GP
            fitted to the BO samples.
        seconds: Wall time of each stage.
        fits: ``{sampling: {"passes": n, "converged": bool, "changes": [...]}}`` of the
            final MLH-GPs.
        metrics_sampled: ``model``, ``sampling``, ``n_valves``, ``std_error``,
            ``coverage95`` over the openings the sampling covers
            (:func:`~stormbo.experiments.uq.sampled_valves`).
    """

    valves: np.ndarray
    outcomes: np.ndarray
    empirical: pd.DataFrame
    samples: dict[str, pd.DataFrame]
    predictions: dict[tuple[str, str], pd.DataFrame]
    metrics: pd.DataFrame
    noise: dict
    recommendation: RiskAwareRecommendation
    model_recommendation: dict
    seconds: dict[str, float]
    fits: dict = field(default_factory=dict)
    metrics_sampled: pd.DataFrame | None = None


def write_uq(out: str | Path, result: UQResult, config: Any, env: UncertainTheta) -> None:
    r"""Write a result into ``out`` (which exists); :func:`read_uq` reads it back.

    Writes ``empirical.csv``, ``samples_bo.csv``, ``samples_uniform.csv``,
    ``predictions.csv`` (``model``, ``sampling``, ``valve``, ``mean``, ``std``,
    ``noise_std``), ``metrics.csv``, ``metrics_sampled.csv``, ``recommendation.txt``,
    ``uq.json`` (config, timings, noise evidence, MLH-GP fits, recommendation, metrics).
    (The figures are :func:`~stormbo.experiments.uq.figure.write_figures`'; ``storms.csv`` and the grid's cache
    ``empirical_outcomes.csv`` are written by the run as soon as they exist.)

    Args:
        out: An existing directory.
        result: What :func:`~stormbo.experiments.uq.run_uq` computed.
        config: Its :class:`~stormbo.experiments.uq.run.UQConfig` (recorded in ``uq.json``).
        env: Its :class:`~stormbo.scenarios.UncertainTheta` (its name, objective and storms).
    """
    out = Path(out)
    result.empirical.to_csv(out / "empirical.csv", index=False)
    for sampling, frame in result.samples.items():
        frame.to_csv(out / f"samples_{sampling}.csv", index=False)
    frames = [p.assign(model=m, sampling=s) for (m, s), p in result.predictions.items()]
    pd.concat(frames)[["model", "sampling", "valve", "mean", "std", "noise_std"]].to_csv(
        out / "predictions.csv", index=False)
    result.metrics.to_csv(out / "metrics.csv", index=False)
    result.metrics_sampled.to_csv(out / "metrics_sampled.csv", index=False)
    (out / "recommendation.txt").write_text(result.recommendation.text + "\n")
    summary = {"config": asdict(config), "scenario": repr(env), "objective": repr(env.objective),
               "seconds": result.seconds, "noise": result.noise, "mlhgp_fits": result.fits,
               "recommendation": asdict(result.recommendation),
               "metrics": result.metrics.to_dict(orient="records"),
               "metrics_sampled": result.metrics_sampled.to_dict(orient="records")}
    (out / "uq.json").write_text(json.dumps(summary, indent=2))


def read_uq(out: str | Path) -> UQResult:
    r"""The :class:`UQResult` of a finished :func:`~stormbo.experiments.uq.run_uq`, read back from its
    directory; nothing is simulated or fitted.

    Args:
        out: The ``out`` directory of a finished ``run_uq``.

    Returns:
        The result, equal to the one written (every float bit for bit; ``recommendation``
        as recorded in ``uq.json``).

    Raises:
        FileNotFoundError: naming the first missing file.
    """
    out = Path(out)
    names = ["uq.json", "empirical_outcomes.csv", "empirical.csv", "samples_uniform.csv", "samples_bo.csv",
             "predictions.csv", "metrics.csv", "metrics_sampled.csv"]
    for name in names:
        if not (out / name).exists():
            raise FileNotFoundError(f"{out / name} is missing: is {out} the output of a finished `stormbo uq`?")
    summary = json.loads((out / "uq.json").read_text())
    _, table = read_table(out / "empirical_outcomes.csv")
    samples = {s: read_csv(out / f"samples_{s}.csv") for s in SAMPLINGS}
    frame = read_csv(out / "predictions.csv")
    predictions = {(m, s): g.drop(columns=["model", "sampling"]).reset_index(drop=True)
                   for (m, s), g in frame.groupby(["model", "sampling"], sort=False)}
    recommendation = RiskAwareRecommendation(**summary["recommendation"])
    return UQResult(table[:, 0], table[:, 1:], read_csv(out / "empirical.csv"), samples, predictions,
                    read_csv(out / "metrics.csv"), summary["noise"], recommendation,
                    recommendation.extra.get("mlhgp_bo", {}), summary["seconds"], summary.get("mlhgp_fits", {}),
                    read_csv(out / "metrics_sampled.csv"))
