r"""The two sample sets the models learn from: BO's evaluations and uniform openings, each
evaluation under one storm drawn at random (as the paper's experiment does).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from stormbo.optim import BayesianOptimization, OptimizationResult
from stormbo.validation import integer

if TYPE_CHECKING:
    from stormbo.scenarios import UncertainTheta


def bo_samples(
    env: UncertainTheta,
    budget: int = 200,
    seed: int = 0,
    n_init: int = 5,
    q: int = 1,
    model_options: dict | None = None,
    progress: bool | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, OptimizationResult]:
    r"""BO with the MLH-GP on the noisy objective: one random storm per evaluation.

    ``BayesianOptimization(env, budget, seed, model="mlhgp", acquisition="ts",
    transform="none", deduplicate=False)``: Thompson sampling, since the EI forms fail on
    this noisy objective (see :mod:`stormbo.acquisition.thompson`) and qLogNEI took 5-9 s
    per iteration at n = 200 here (over 20 minutes for the run). No transform: the
    performance lies in [1, e^2] and its scale is what is modelled. Repeats are allowed (a
    repeat is a new storm). The env's storm draws are reset to ``seed`` first.

    Args:
        env: An :class:`~stormbo.scenarios.UncertainTheta`.
        budget: BO evaluations.
        seed: Seed of BO and of the storm draws.
        n_init: BO's initial Sobol design.
        q: BO batch size.
        model_options: Options of the MLH-GP inside BO.
        progress: BO's progress report (as for :class:`~stormbo.optim.Optimizer`).

    Returns:
        ``(X, y, storms, result)``: ``budget x 1`` openings, ``budget`` performances, the
        ``budget`` storm indices drawn, and the ``OptimizationResult``.
    """
    env.reset(seed)
    optimizer = BayesianOptimization(env, budget=budget, seed=seed, n_init=n_init, model="mlhgp",
                                     acquisition="ts", q=q, transform="none",
                                     model_options=model_options, deduplicate=False, progress=progress)
    result = optimizer.run()
    storms = np.asarray(env.drawn, dtype=np.int64)
    history = result.history
    X = history[list(env.decision_names)].to_numpy(dtype=np.float64)
    y = history["y"].to_numpy(dtype=np.float64)
    if len(storms) != len(y):  # pragma: no cover - every evaluation is simulated here
        raise RuntimeError(f"{len(storms)} storm draws for {len(y)} evaluations")
    return X, y, storms, result


def uniform_samples(env: UncertainTheta, n: int = 200, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""``n`` openings uniform in [0, 1], one random storm each (``env(X)``).

    The openings come from ``SeedSequence([seed, 1])``; the env's draws are reset to a
    seed derived from ``SeedSequence([seed, 2])``.

    Args:
        env: An :class:`~stormbo.scenarios.UncertainTheta`.
        n: Number of samples, at least 2.
        seed: Seed of the openings and of the storm draws.

    Returns:
        ``(X, y, storms)``: ``n x 1`` openings, ``n`` performances, ``n`` storm indices.
    """
    integer(n, "n_uniform", low=2)
    X = np.random.default_rng(np.random.SeedSequence([seed, 1])).random((int(n), 1))
    env.reset(int(np.random.SeedSequence([int(seed), 2]).generate_state(1)[0]))
    y = env.values(X)
    return X, y, env.last_storms.astype(np.int64)


def samples_frame(X: np.ndarray, storms: np.ndarray, y: np.ndarray) -> pd.DataFrame:
    r"""A sample set as a table.

    Args:
        X: ``n x 1`` (or ``n``) openings.
        storms: ``n`` storm indices.
        y: ``n`` performances.

    Returns:
        DataFrame of ``n`` rows: ``valve``, ``storm``, ``y``.
    """
    return pd.DataFrame({"valve": np.asarray(X, dtype=np.float64).reshape(-1),
                         "storm": np.asarray(storms, dtype=np.int64), "y": np.asarray(y, dtype=np.float64)})
