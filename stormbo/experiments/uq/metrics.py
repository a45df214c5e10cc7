r"""The models fitted to a sample set, their predictions on the grid, and how well those
match the empirical truth.

For each (model, sampling):

- ``std_error = mean_v |sigma_model(v) - s(v)| / mean_v s(v)``, with ``sigma_model =
  sqrt(noise_variance)`` the predicted noise std and ``s`` the empirical std, over the grid;
- ``coverage95``: share of all grid-by-storm outcomes inside the model's 95% predictive
  interval, ``mean +- 1.96 sqrt(latent variance + noise variance)``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import torch
from botorch.models.model import Model

from stormbo.models import MODELS

Z95 = 1.959963984540054  # 97.5% quantile of N(0, 1)


def fit_model(name: str, train_X: np.ndarray, train_Y: np.ndarray, seed: int = 0, **options) -> Model:
    r"""The model ``stormbo.models.MODELS[name]`` fitted to a sample set.

    Args:
        name: A key of :data:`stormbo.models.MODELS` (``"gp"``, ``"mlhgp"``).
        train_X: ``n x 1`` (or ``n``) openings in [0, 1].
        train_Y: ``n`` (or ``n x 1``) performances, original orientation and units.
        seed: Seed of the fit.
        **options: Keyword options of the model (e.g. ``input_warping=True``, ``max_iter``).

    Returns:
        The fitted model, on the bounds ``[0, 1]^d``.
    """
    if name not in MODELS:
        raise ValueError(f"model must be one of {list(MODELS)}, got {name!r}")
    X = torch.tensor(np.array(train_X, dtype=np.float64).reshape(len(train_Y), -1), dtype=torch.double)
    Y = torch.tensor(np.array(train_Y, dtype=np.float64).reshape(-1, 1), dtype=torch.double)
    bounds = torch.tensor([[0.0] * X.shape[1], [1.0] * X.shape[1]], dtype=torch.double)
    return MODELS[name](X, Y, bounds=bounds, seed=seed, **options).fit()


def predict(model: Model, valves: np.ndarray) -> pd.DataFrame:
    r"""A fitted model's predictions on the grid.

    Args:
        model: A model of :data:`stormbo.models.MODELS`, fitted.
        valves: ``n_valves`` openings.

    Returns:
        DataFrame of ``n_valves`` rows: ``valve``, ``mean``, ``std`` (predictive: latent
        plus noise) and ``noise_std`` (the predicted noise std, ``sqrt(noise_variance)``).
    """
    grid = torch.tensor(np.array(valves, dtype=np.float64).reshape(-1, 1), dtype=torch.double)
    with torch.no_grad():
        posterior = model.posterior(grid, observation_noise=True)
        mean = posterior.mean.reshape(-1).numpy()
        var = posterior.variance.reshape(-1).numpy()
        noise = model.noise_variance(grid).reshape(-1).numpy()
    return pd.DataFrame({"valve": grid.reshape(-1).numpy(), "mean": mean, "std": np.sqrt(np.maximum(var, 0.0)),
                         "noise_std": np.sqrt(np.maximum(noise, 0.0))})


def uq_metrics(prediction: pd.DataFrame, outcomes: np.ndarray, where: np.ndarray | None = None) -> dict:
    r"""``std_error`` and ``coverage95`` of one model's grid predictions.

    Args:
        prediction: :func:`predict` on the grid of ``outcomes``.
        outcomes: ``n_valves x n_storms`` empirical outcomes.
        where: Optional ``n_valves`` boolean mask: the metrics over those openings only
            (e.g. :func:`sampled_valves`).

    Returns:
        ``{"std_error": ..., "coverage95": ...}``; ``std_error`` is NaN when the empirical
        std is 0 at every opening considered.
    """
    outcomes = np.asarray(outcomes, dtype=np.float64)
    if len(prediction) != outcomes.shape[0]:
        raise ValueError(f"{len(prediction)} predictions for {outcomes.shape[0]} valve positions")
    rows = np.ones(len(outcomes), dtype=bool) if where is None else np.asarray(where, dtype=bool)
    if rows.shape != (len(outcomes),) or not rows.any():
        raise ValueError(f"where must be a non-empty mask of {len(outcomes)} openings")
    s = outcomes[rows].std(axis=1, ddof=0)
    sigma = prediction["noise_std"].to_numpy()[rows]
    # Undefined (NaN) where no opening has any spread: nothing to be relative to.
    std_error = float(np.mean(np.abs(sigma - s)) / np.mean(s)) if np.mean(s) > 0 else float("nan")
    mean, sd = prediction["mean"].to_numpy()[rows, None], prediction["std"].to_numpy()[rows, None]
    inside = np.abs(outcomes[rows] - mean) <= Z95 * sd
    return {"std_error": std_error, "coverage95": float(inside.mean())}


def sampled_valves(valves: np.ndarray, X: np.ndarray, radius: float = 0.02, min_samples: int = 3) -> np.ndarray:
    r"""The openings of the grid a sample set covers: at least ``min_samples`` samples
    within ``radius``.

    BO spends its evaluations where the performance is good; a model cannot know the
    noise where it has no samples. The metrics over these openings separate what a model
    learned from its samples from what it extrapolated.

    Args:
        valves: ``n_valves`` grid.
        X: ``n`` (or ``n x 1``) sampled openings.
        radius: Half-width of the neighbourhood (0.02: two grid steps of 0.01).
        min_samples: Samples needed in it.

    Returns:
        ``n_valves`` boolean mask.
    """
    valves = np.asarray(valves, dtype=np.float64)
    X = np.asarray(X, dtype=np.float64).reshape(-1)
    counts = (np.abs(valves[:, None] - X[None, :]) <= radius + 1e-12).sum(axis=1)
    return counts >= min_samples
