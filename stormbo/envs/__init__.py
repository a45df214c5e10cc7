r"""SWMM networks as black-box functions ``f(X) -> performance`` (lower is better).

Torch-free at import: simulation workers import this package only.
"""

from stormbo.envs.alpha import Alpha
from stormbo.envs.beta import Beta
from stormbo.envs.delta import Delta
from stormbo.envs.epsilon import Epsilon
from stormbo.envs.gamma import Gamma, GammaPystorms
from stormbo.envs.objectives import (
    DepthBand,
    Exp,
    ExponentialDepthBand,
    FinalDepth,
    FloodedVolume,
    Flooding,
    FlowChange,
    FlowExceedance,
    FlowVolume,
    LoadingExceedance,
    MassExceedance,
    Objective,
    PerInflow,
    Reading,
    Term,
    VolumeExceedance,
)
from stormbo.envs.problem import ProblemError, load_problem
from stormbo.envs.simulation import SimulationError
from stormbo.envs.storms import StormEnsemble
from stormbo.envs.swmm import SWMMEnv
from stormbo.envs.scenarios import SCENARIOS, make_env
from stormbo.envs.theta import Theta
from stormbo.envs.uncertain_gamma import UncertainGamma
from stormbo.envs.uncertain_theta import UncertainTheta
from stormbo.envs.zeta import Zeta

__all__ = [
    "Alpha", "Beta", "Delta", "Zeta", "VolumeExceedance", "FlowVolume", "FloodedVolume", "MassExceedance",
    "DepthBand", "ExponentialDepthBand", "FlowChange",
    "SCENARIOS", "make_env", "SWMMEnv", "Gamma", "GammaPystorms", "Epsilon", "Theta", "SimulationError",
    "Objective", "Term", "Reading", "FlowExceedance", "Flooding", "FinalDepth", "LoadingExceedance",
    "PerInflow", "Exp", "StormEnsemble", "UncertainTheta", "UncertainGamma", "load_problem", "ProblemError",
]
