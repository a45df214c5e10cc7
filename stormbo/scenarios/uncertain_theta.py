r"""``UncertainTheta``: one basin of theta under one storm of an ensemble (paper Section 4.2).

The network is pystorms' theta; valve 1 (below basin P1) is the decision and valve 2 is
held fully open. Each evaluation draws one storm of ``env.storms`` uniformly at random
(seeded by the env), as the paper's experiment does, so the performance of a decision is
a random variable whose spread depends on the decision. ``env.evaluate_storms(X)`` gives
the whole distribution: the performance of every decision under every storm. The storm
machinery is :class:`~stormbo.envs.storm_env.StormEnsembleEnv`'s.

Torch-free at import, like every module of :mod:`stormbo.envs`.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from stormbo.envs.storm_env import StormEnsembleEnv
from stormbo.objectives import Exp, Flooding, FlowExceedance, PerInflow
from stormbo.storms.ensemble import StormEnsemble

__all__ = ["UncertainTheta", "default_storms", "DEFAULT_MEAN_DEPTH_MM", "DEFAULT_DEPTH_CV"]

#: Design depth of the default ensemble (mm): 1 in over 24 h.
DEFAULT_MEAN_DEPTH_MM = 25.4
#: Its uncertainty: coefficient of variation of the lognormal depth.
DEFAULT_DEPTH_CV = 0.25


def default_storms(n_storms: int = 20, seed: int = 0) -> StormEnsemble:
    r"""The default ensemble of :class:`UncertainTheta`: ``n_storms`` SCS Type II 24-h
    storms at 5-min steps, depths lognormal with mean 25.4 mm (1 in) and CV 0.25.

    Why not the paper's 3.26 in (82.8 mm, NOAA Atlas 14 Ann Arbor 24-h / 10-yr)? theta's
    basins hold 2,000 m3 each below 100 ha catchments (sized for pystorms' own 16 mm
    storm). Measured on 11 openings of valve 1: at 80 mm every opening loses at least a
    third of the inflow to flooding or exceedance (``F/I + E/I`` from 0.33 at 0.2 to 0.36
    fully open, 0.98 closed), so no decision meets the objective and the performance
    is flat beyond 0.2. Around 25 mm the three regimes the experiment needs coexist:
    closed valves flood by storm size (empirical std of the performance up to 0.22),
    openings near 0.16 hold both constraints under every storm (std 0) and wide openings
    exceed 1 m3/s in proportion to the storm (std 0.023). Pass any other ensemble to
    :class:`UncertainTheta` (e.g. ``StormEnsemble.scs_type_ii(20)``: the paper's depth);
    the 1 in design depth and its CV are this package's choice, not an Atlas 14 value.

    Args:
        n_storms: Ensemble size (the paper: 20).
        seed: Seed of the lognormal depth draws.
    """
    return StormEnsemble.scs_type_ii(n_storms, mean_depth=DEFAULT_MEAN_DEPTH_MM, depth_cv=DEFAULT_DEPTH_CV,
                                     seed=seed, duration_hours=24.0, step_minutes=5)


class UncertainTheta(StormEnsembleEnv):
    r"""theta's basin P1 under one random storm of an ensemble (the paper's Fig. 6 scenario).

    Objective (the paper's Eq. perf-unq, negated so that lower is better)::

        exp( F / I + E / I ),   F = sum_t f_t,  E = sum_t max(q_t - 1.0, 0),  I = sum_t i_t

    with ``f_t`` the flooding of P1, ``q_t`` the flow through valve 1 (m3/s) and ``i_t``
    the total inflow of P1, per routing step. ``F / I`` is the fraction of the inflow
    lost to flooding and ``E / I`` the exceedance of 1.0 m3/s relative to the inflow,
    so the performance lies in ``[1, e^2]`` and equals 1 exactly when the basin neither
    floods nor releases more than 1.0 m3/s: the control objective is met. (The paper
    maximizes ``-exp(...)``; its per-step ratios are read as ratios of the sums, see
    :class:`~stormbo.objectives.PerInflow`.)

    Decision: the setting of valve 1 in [0, 1] (``d = 1``); valve 2 is held at 1.0.

    Each storm runs from a private copy of theta's ``.inp`` with the storm as its rain
    series (gage 1, series T; see :class:`~stormbo.envs.storm_env.StormEnsembleEnv`). The
    simulation ends ``drain_hours`` after the storm.

    Example:
        >>> with UncertainTheta(seed=0) as env:
        ...     Y = env(torch.rand(8, 1, dtype=torch.double))   # 8 x 1, one random storm each
        ...     env.last_storms                                  # which storms they were
        ...     Z = env.evaluate_storms([[0.2], [0.5]])           # 2 x 20 numpy array

    Args:
        storms: The ensemble (default: :func:`default_storms` of ``n_storms``), or the
            path of a CSV written by :meth:`StormEnsemble.to_csv`.
        n_storms: Size of the default ensemble (ignored when ``storms`` is given).
        seed: Seed of the storm draws of ``env(X)``: the same seed gives the same draws
            (in call order; :meth:`reset` restarts them).
        threshold: Outflow threshold of valve 1 in m3/s (the paper: 1.0).
        drain_hours: Simulated hours after the end of the storm.
        **kwargs: ``max_workers`` and ``record`` as for :class:`SWMMEnv`.

    Attributes: those of :class:`~stormbo.envs.storm_env.StormEnsembleEnv` (``storms``,
    ``seed``, ``last_storms``, ``drawn``).
    """

    def __init__(
        self,
        storms: StormEnsemble | str | os.PathLike | None = None,
        n_storms: int = 20,
        seed: int = 0,
        threshold: float = 1.0,
        drain_hours: float = 12.0,
        **kwargs: Any,
    ):
        threshold = float(threshold)
        if not (np.isfinite(threshold) and threshold >= 0.0):
            raise ValueError(f"threshold must be finite and >= 0, got {threshold!r}")
        if drain_hours is None or not (np.isfinite(drain_hours) and drain_hours > 0.0):
            raise ValueError(f"drain_hours must be finite and > 0, got {drain_hours!r}")
        objective = Exp(PerInflow(Flooding("P1"), "P1") + PerInflow(FlowExceedance("1", threshold), "P1"))
        super().__init__("pystorms:theta", controls=["1"], objective=objective,
                         storms=default_storms(n_storms) if storms is None else storms, seed=seed, gages="1",
                         drain_hours=drain_hours, fixed={"2": 1.0}, name="uncertain-theta", **kwargs)
        self.threshold = threshold
