r"""Uncertainty quantification under a storm ensemble (paper Section 4.2, Fig. 6).

One basin (theta's P1, :class:`~stormbo.scenarios.UncertainTheta`) experiences one storm of an
ensemble, drawn uniformly at each evaluation; the performance of a valve opening is then a
random variable whose spread depends on the opening. The experiment asks whether a GP
surrogate learns that spread from noisy evaluations. Its parts:

- :mod:`stormbo.experiments.uq.grid`: the empirical truth, every opening of a grid under every storm
  (cached), its mean and std per opening, the evidence that the noise depends on the opening;
- :mod:`stormbo.experiments.uq.sampling`: BO's and uniform samples, one random storm each;
- :mod:`stormbo.experiments.uq.metrics`: the models fitted to them, their predictions on the grid,
  ``std_error`` and ``coverage95``;
- :mod:`stormbo.experiments.uq.recommendation`: the risk-aware decision, its numbers and its wording;
- :mod:`stormbo.experiments.uq.io`: :class:`UQResult` and its files;
- :mod:`stormbo.experiments.uq.run`: :func:`run_uq`, the whole experiment (``stormbo uq --out DIR``).

The figure (the paper's Fig. 6) is :func:`stormbo.experiments.uq.figure.plot_uq`.
"""

from stormbo.experiments.uq.figure import plot_uq
from stormbo.experiments.uq.grid import empirical_outcomes, empirical_summary, noise_dependence, valve_grid
from stormbo.experiments.uq.io import UQResult, read_table, read_uq, write_table, write_uq
from stormbo.experiments.uq.metrics import fit_model, predict, sampled_valves, uq_metrics
from stormbo.experiments.uq.recommendation import (
    RiskAwareRecommendation,
    describe_model,
    describe_risk,
    describe_risk_bo,
    model_recommendation,
    risk_aware,
    risk_bo_decision,
)
from stormbo.experiments.uq.run import UQConfig, run_uq
from stormbo.experiments.uq.sampling import bo_samples, samples_frame, uniform_samples

__all__ = [
    "RiskAwareRecommendation", "UQConfig", "UQResult", "bo_samples", "describe_model", "describe_risk", "describe_risk_bo",
    "empirical_outcomes", "empirical_summary", "fit_model", "model_recommendation", "noise_dependence", "plot_uq",
    "predict", "read_table", "read_uq", "risk_aware", "risk_bo_decision", "run_uq", "sampled_valves", "samples_frame",
    "uniform_samples", "uq_metrics", "valve_grid", "write_table", "write_uq",
]
