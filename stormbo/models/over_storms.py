r"""A model fitted on (decision, storm features) as a model of the decision under every storm
of an ensemble: :class:`OverStorms` (BoTorch's ``AppendFeatures``), the model that risk-aware
BO's acquisition reads (:mod:`stormbo.acquisition.risk`, :class:`~stormbo.optim.risk_bo.RiskAwareBO`),
and the storms as its inputs (:func:`storm_features`)."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import torch
from botorch.models.model import Model
from botorch.models.transforms.input import AppendFeatures
from botorch.posteriors import Posterior
from torch import Tensor

__all__ = ["OverStorms", "storm_features"]


class OverStorms(Model):
    r"""The fitted model's posterior at a decision taken at every storm: ``batch x q x d``
    inputs become ``batch x (q * n_w) x (d + p)`` by BoTorch's ``AppendFeatures``."""

    def __init__(self, model: Model, features: Tensor) -> None:
        super().__init__()
        self.model = model
        self.append = AppendFeatures(feature_set=features)
        self.append.eval()

    @property
    def num_outputs(self) -> int:
        return 1

    @property
    def batch_shape(self) -> torch.Size:
        return self.model.batch_shape

    def posterior(self, X: Tensor, output_indices: Any = None, observation_noise: bool = False,
                  posterior_transform: Any = None, **kwargs: Any) -> Posterior:
        return self.model.posterior(self.append(X), observation_noise=observation_noise,
                                    posterior_transform=posterior_transform)


def storm_features(storms: Any, features: Sequence[str] | np.ndarray | None = None) -> tuple[np.ndarray, list[str]]:
    r"""The storms as model inputs: ``n_w x p`` features scaled to [0, 1], and their names.

    Args:
        storms: A :class:`~stormbo.storms.ensemble.StormEnsemble`.
        features: None (default): every feature of ``storms.features()``, leaving out the
            constant ones and those affine in one kept before them (an SCS Type II ensemble
            keeps ``depth`` alone: its peaks are proportional to it); names of those features;
            or your own ``n_w x p`` array.

    Returns:
        ``(F, names)``: ``n_w x p`` array in [0, 1] (min-max over the ensemble) and the
        ``p`` names (``feature_0..`` for an array).
    """
    if features is not None and not isinstance(features, (list, tuple)):
        F = np.asarray(features, dtype=np.float64)
        if F.ndim == 1:
            F = F[:, None]
        if F.ndim != 2 or F.shape[0] != storms.n_storms or not np.all(np.isfinite(F)):
            raise ValueError(f"features must be a finite n_storms x p array ({storms.n_storms} rows), got "
                             f"shape {F.shape}")
        names = [f"feature_{j}" for j in range(F.shape[1])]
        columns = dict(zip(names, F.T))
        keep = names
    else:
        columns = storms.features()
        if features is not None:
            unknown = [f for f in features if f not in columns]
            if unknown or not features:
                raise ValueError(f"unknown storm features {unknown}; choose among {', '.join(columns)}")
            keep = list(dict.fromkeys(features))
        else:
            keep = []
            for name, v in columns.items():
                if np.ptp(v) <= 1e-9 * max(1.0, float(np.max(np.abs(v)))):
                    continue
                if any(abs(np.corrcoef(v, columns[k])[0, 1]) > 1 - 1e-9 for k in keep):
                    continue
                keep.append(name)
            keep = keep or ["depth"]
    F = np.column_stack([columns[k] for k in keep])
    span = np.ptp(F, axis=0)
    F = (F - F.min(axis=0)) / np.where(span > 0, span, 1.0)
    return F, list(keep)
