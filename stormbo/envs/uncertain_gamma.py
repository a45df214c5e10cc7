r"""``UncertainGamma``: gamma's four controlled basins under one storm of an ensemble.

The network, decision and objective are :class:`~stormbo.envs.Gamma`'s (O1..O4 controlled,
O5..O11 open; outflow above 4 cfs, flooding, water left at the end); the storm is one of a
seeded ensemble of SCS Type II 6-h storms (the generator of
:class:`~stormbo.envs.UncertainTheta`) falling on all 10 of gamma's rain gages, their depths
lognormal around gamma's own 3.75 in. A 4-D uncertain scenario: the decision that is best
for the design storm is not the one that holds under the ensemble.

Torch-free at import, like every module of :mod:`stormbo.envs`.
"""

from __future__ import annotations

import os
from typing import Any

from stormbo.envs.ensemble import StormEnsembleEnv
from stormbo.envs.gamma import Gamma
from stormbo.envs.storms import StormEnsemble

__all__ = ["UncertainGamma", "gamma_storms", "nominal_storm", "GAMMA_DEPTH_IN", "GAMMA_DEPTH_CV"]

#: Depth of gamma's own design storm (the sum of its series DESIGN_10YR12HR_ALT, 76 five-minute
#: volumes over 6 h 20 min), in inches.
GAMMA_DEPTH_IN = 3.75
#: Uncertainty of the depth: coefficient of variation of the lognormal (as UncertainTheta's).
GAMMA_DEPTH_CV = 0.25


def gamma_storms(n_storms: int = 20, seed: int = 0) -> StormEnsemble:
    r"""The default ensemble of :class:`UncertainGamma`: ``n_storms`` SCS Type II 6-h storms
    at 5-min steps (in/h), depths lognormal with mean 3.75 in (gamma's own storm) and CV 0.25.

    Args:
        n_storms: Ensemble size, >= 1 (the scenario's default: 20).
        seed: Seed of the depth draws.
    """
    return StormEnsemble.scs_type_ii(n_storms, mean_depth=GAMMA_DEPTH_IN, depth_cv=GAMMA_DEPTH_CV, seed=seed,
                                     duration_hours=6.0, step_minutes=5)


def nominal_storm() -> StormEnsemble:
    r"""The design storm of the ensemble: one SCS Type II 6-h storm of the mean depth, 3.75 in.
    ``UncertainGamma(storms=nominal_storm())`` is gamma under it (a deterministic env)."""
    ensemble = StormEnsemble.scs_type_ii(1, depths=[GAMMA_DEPTH_IN], duration_hours=6.0, step_minutes=5)
    return StormEnsemble(ensemble.intensity, ensemble.step_minutes, ("nominal",))


class UncertainGamma(StormEnsembleEnv):
    r"""Gamma's objective on O1..O4 under one random storm of an ensemble.

    For each controlled basin ``i`` in 1..4 (as :class:`~stormbo.envs.Gamma`)::

        sum_t max(q_t(O_i) - 4 cfs, 0) + 1e4 * sum_t flooding_t(i) + 1e3 * d_T(i) [d_T(i) > 0.1 ft]

    per routing step, under the storm of the evaluation on all 10 rain gages. The run keeps
    gamma's own end (7 days after the start: the final-depth term is read there), so
    ``drain_hours`` is None by default.

    Example:
        >>> with UncertainGamma(seed=0) as env:
        ...     Y = env(torch.rand(4, 4, dtype=torch.double))   # 4 x 1, one random storm each
        ...     Z = env.evaluate_storms([[0.5] * 4])            # 1 x 20

    Args:
        storms: The ensemble (default: :func:`gamma_storms` of ``n_storms``), or a CSV path.
        n_storms: Size of the default ensemble (at least 20 makes the scenario; ignored when
            ``storms`` is given).
        seed: Seed of the storm draws of ``env(X)``.
        ensemble_seed: Seed of the default ensemble's depths.
        drain_hours: Simulated hours after the storm, or None (gamma's own end).
        **kwargs: ``max_workers``, ``record``, ``threads`` as for :class:`SWMMEnv`.
    """

    def __init__(
        self,
        storms: StormEnsemble | str | os.PathLike | None = None,
        n_storms: int = 20,
        seed: int = 0,
        ensemble_seed: int = 0,
        drain_hours: float | None = None,
        **kwargs: Any,
    ):
        objective, controls, fixed = _gamma_definition()
        super().__init__("pystorms:gamma", controls=controls, objective=objective,
                         storms=gamma_storms(n_storms, ensemble_seed) if storms is None else storms, seed=seed,
                         gages=None, drain_hours=drain_hours, fixed=fixed, name="uncertain-gamma", **kwargs)


def _gamma_definition():
    """Gamma's objective, controls and held settings (its own constructor's)."""
    env = Gamma(max_workers=0)
    try:
        return env.objective, list(env.controls), dict(env.fixed)
    finally:
        env.close()
