r"""Optimizers behind one interface: ``Optimizer(objective, budget, seed, ...).run()``.

Importing :mod:`stormbo.optim` is cheap (no torch, no BoTorch): ``BayesianOptimization`` and
``RiskAwareBO`` are imported when first used, the peers when the registry builds them.
"""

from typing import Any

from stormbo.optim.base import Optimizer
from stormbo.optim.evaluations import Evaluations, OptimizationResult
from stormbo.optim.ga import GeneticAlgorithm
from stormbo.optim.log import ResumeError
from stormbo.optim.objective import BatchObjective, BlackBox, TermObjective
from stormbo.optim.random_search import RandomSearch
from stormbo.optim.registry import OPTIMIZERS, make_optimizer

__all__ = ["OPTIMIZERS", "make_optimizer", "BlackBox", "BatchObjective", "TermObjective", "Optimizer", "OptimizationResult",
           "Evaluations", "ResumeError", "GeneticAlgorithm", "RandomSearch", "BayesianOptimization", "RiskAwareBO"]

#: The names imported on first use (they import torch and BoTorch), and their modules.
_LAZY = {"BayesianOptimization": "stormbo.optim.bo", "RiskAwareBO": "stormbo.optim.risk_bo"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from importlib import import_module

        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'stormbo.optim' has no attribute {name!r}")
