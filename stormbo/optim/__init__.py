r"""Optimizers behind one interface: ``Optimizer(objective, budget, seed, ...).run()``."""

from stormbo.optim.base import Optimizer
from stormbo.optim.objective import BatchObjective, Objective, TermObjective
from stormbo.optim.evaluations import Evaluations, OptimizationResult
from stormbo.optim.log import ResumeError
from stormbo.optim.ga import GeneticAlgorithm
from stormbo.optim.random_search import RandomSearch
from stormbo.optim.registry import OPTIMIZERS, make_optimizer

__all__ = ["OPTIMIZERS", "make_optimizer", "Objective", "BatchObjective", "TermObjective", "Optimizer", "OptimizationResult",
           "Evaluations", "ResumeError", "GeneticAlgorithm", "RandomSearch"]

from stormbo.optim.bo import BayesianOptimization  # noqa: E402  (imports torch and BoTorch)
from stormbo.optim.risk_bo import RiskAwareBO  # noqa: E402

__all__ += ["BayesianOptimization", "RiskAwareBO"]
