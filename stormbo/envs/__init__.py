r"""SWMM networks as black-box functions ``f(X) -> performance`` (lower is better).

Torch-free at import: simulation workers import this package only.
"""

from stormbo.envs.epsilon import Epsilon
from stormbo.envs.gamma import Gamma, GammaPystorms
from stormbo.envs.objectives import (
    Exp,
    FinalDepth,
    Flooding,
    FlowExceedance,
    LoadingExceedance,
    Objective,
    PerInflow,
    Reading,
    Term,
)
from stormbo.envs.simulation import SimulationError
from stormbo.envs.storms import StormEnsemble
from stormbo.envs.swmm import SWMMEnv
from stormbo.envs.scenarios import SCENARIOS, make_env
from stormbo.envs.theta import Theta
from stormbo.envs.uncertain_theta import UncertainTheta

__all__ = [
    "SCENARIOS", "make_env", "SWMMEnv", "Gamma", "GammaPystorms", "Epsilon", "Theta", "SimulationError",
    "Objective", "Term", "Reading", "FlowExceedance", "Flooding", "FinalDepth", "LoadingExceedance",
    "PerInflow", "Exp", "StormEnsemble", "UncertainTheta",
]
