r"""Uncertainty quantification under a storm ensemble (paper Section 4.2, Fig. 6).

See :mod:`stormbo.uq.experiment`; ``stormbo uq --out DIR`` runs it.
"""

from stormbo.uq.experiment import (
    RiskAwareRecommendation,
    UQConfig,
    UQResult,
    bo_samples,
    empirical_outcomes,
    empirical_summary,
    fit_model,
    model_recommendation,
    noise_dependence,
    plot_uq,
    predict,
    risk_aware,
    read_uq,
    run_uq,
    sampled_valves,
    uniform_samples,
    uq_metrics,
    valve_grid,
)

__all__ = [
    "RiskAwareRecommendation", "UQConfig", "UQResult", "bo_samples", "empirical_outcomes", "empirical_summary",
    "fit_model", "model_recommendation", "noise_dependence", "plot_uq", "predict", "read_uq", "risk_aware", "run_uq", "sampled_valves",
    "uniform_samples", "uq_metrics", "valve_grid",
]
