r"""``UncertainGamma``: gamma's four controlled basins under one storm of an ensemble.

The network, decision and objective are :class:`~stormbo.scenarios.Gamma`'s (O1..O4 controlled,
O5..O11 open; outflow above 4 cfs, flooding, water left at the end); the storm is one of a
seeded ensemble of perturbed design storms (:func:`gamma_storms`) around gamma's 3.75-in
6-h design storm (:func:`nominal_storm`): each member draws its depth, its duration (3-12 h),
its SCS type (I, IA, II, III: where the peak falls and how sharp it is) and a gradient of
depth across the three rain gages gamma's subcatchments read. A 4-D uncertain scenario
where the decision that is best for the design storm is not the one that holds under the
ensemble (measured in ``docs/tutorial_uncertain_gamma.md``).

Torch-free at import, like every module of :mod:`stormbo.envs`.
"""

from __future__ import annotations

import os
from typing import Any

from stormbo.engine.inp import resolve_inp
from stormbo.envs.storm_env import StormEnsembleEnv
from stormbo.scenarios.gamma import Gamma
from stormbo.storms.ensemble import StormEnsemble
from stormbo.storms.gages import gage_coordinates, gages_in_use
from stormbo.storms.hyetographs import scs_hyetograph

__all__ = ["UncertainGamma", "gamma_storms", "nominal_storm", "GAMMA_DEPTH_IN", "GAMMA_DEPTH_CV",
           "GAMMA_DURATION_RANGE", "GAMMA_DURATION_EXPONENT", "GAMMA_MAX_GRADIENT"]

#: Depth of gamma's own design storm (the sum of its series DESIGN_10YR12HR_ALT, 76 five-minute
#: volumes over 6 h 20 min), in inches.
GAMMA_DEPTH_IN = 3.75
#: Uncertainty of the depth: coefficient of variation of the lognormal (UncertainTheta's; this
#: package's choice, not an Atlas 14 confidence band).
GAMMA_DEPTH_CV = 0.25
#: Range of the storm durations (hours) around the 6-h design duration: half to twice it.
GAMMA_DURATION_RANGE = (3.0, 12.0)
#: Exponent of the depth-duration law ``depth ~ duration ** b`` of the same frequency: the
#: nested SCS Type II curve's own (the depth in its 3, 12 and 24 h around the peak, over the
#: depth in its 6 h: exponents 0.242, 0.250 and 0.254).
GAMMA_DURATION_EXPONENT = 0.25
#: Largest relative depth difference between a gage and the gages' centroid (3-5 km
#: away): an assumption of this package, a moderate gradient for a convective storm.
GAMMA_MAX_GRADIENT = 0.3


def gamma_storms(n_storms: int = 20, seed: int = 0) -> StormEnsemble:
    r"""The default ensemble of :class:`UncertainGamma`: ``n_storms`` perturbed versions of the
    design storm (:meth:`StormEnsemble.perturbed_design`, 5-min steps, in/h, 12 h long).

    Each storm draws (one ``default_rng(seed)``, :func:`~stormbo.storms.hyetographs.design_storm_draws`):

    - the 6-h depth, lognormal with mean 3.75 in (gamma's own storm) and CV 0.25
      (:data:`GAMMA_DEPTH_CV`);
    - the duration, uniform on 3-12 h (:data:`GAMMA_DURATION_RANGE`), the depth scaled by
      ``(duration / 6 h) ** 0.25`` (:data:`GAMMA_DURATION_EXPONENT`: the same frequency's
      depth grows with duration, as the nested Type II curve's does);
    - the SCS type, I, IA, II or III with equal chances: the hours of its 24-h curve around
      its peak (nested, :func:`~stormbo.storms.hyetographs.scs_hyetograph`), so the peak falls at
      31% (IA), 41% (I) or 49% (II, III) of the storm, sharp (II) or broad (IA) (TR-55's
      four temporal patterns, Chow, Maidment & Mays 1988, Table 14.4.1);
    - a linear gradient of depth across the three gages gamma's subcatchments read (R9163,
      R9164, R9294, their ``[SYMBOLS]`` coordinates), up to +-30% from their centroid
      (:data:`GAMMA_MAX_GRADIENT`) in a uniform direction: which basins get the most rain.

    Args:
        n_storms: Ensemble size, >= 1 (the scenario's default: 20).
        seed: Seed of the draws.
    """
    inp = resolve_inp("pystorms:gamma")
    coordinates = gage_coordinates(inp)
    gages = {g: coordinates[g] for g in gages_in_use(inp)}
    return StormEnsemble.perturbed_design(n_storms, GAMMA_DEPTH_IN, gages=gages, depth_cv=GAMMA_DEPTH_CV, seed=seed,
                                          design_hours=6.0, duration_range=GAMMA_DURATION_RANGE,
                                          duration_exponent=GAMMA_DURATION_EXPONENT, max_gradient=GAMMA_MAX_GRADIENT,
                                          step_minutes=5)


def nominal_storm() -> StormEnsemble:
    r"""The design storm of the ensemble: the 6 h around the peak of the SCS Type II curve
    (:func:`~stormbo.storms.hyetographs.scs_hyetograph`, nested), 3.75 in on every gage, at 5-min
    steps: the generator's central member (mean depth, design duration, type II, no gradient).
    ``UncertainGamma(storms=nominal_storm())`` is gamma under it (a deterministic env)."""
    return StormEnsemble(scs_hyetograph(GAMMA_DEPTH_IN, "II", 6.0, 5)[None, :], 5, ("nominal",))


class UncertainGamma(StormEnsembleEnv):
    r"""Gamma's objective on O1..O4 under one random storm of an ensemble.

    For each controlled basin ``i`` in 1..4 (as :class:`~stormbo.scenarios.Gamma`)::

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
