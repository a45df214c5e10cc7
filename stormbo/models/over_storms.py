r"""A model fitted on (decision, storm features) as a model of the decision under every storm
of an ensemble: :class:`OverStorms` (BoTorch's ``AppendFeatures``), the model that risk-aware
BO's acquisition reads (:mod:`stormbo.acquisition.risk`, :class:`~stormbo.optim.risk_bo.RiskAwareBO`)."""

from __future__ import annotations

from typing import Any

import torch
from botorch.models.model import Model
from botorch.models.transforms.input import AppendFeatures
from botorch.posteriors import Posterior
from torch import Tensor

__all__ = ["OverStorms"]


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
