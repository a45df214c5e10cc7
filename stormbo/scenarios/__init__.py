r"""The problems stormbo ships, by name, and problem files of your own.

Each scenario is one small class on :class:`~stormbo.envs.SWMMEnv`, its objective readable
in one screen: the paper's :class:`Gamma` and pystorms' seven (:class:`GammaPystorms`,
:class:`Epsilon`, :class:`Theta`, :class:`Alpha`, :class:`Beta`, :class:`Delta`,
:class:`Zeta`), and the storm-ensemble ones (:class:`UncertainTheta`,
:class:`UncertainGamma`). :data:`SCENARIOS` and :func:`make_env` name them (``stormbo
scenarios``); :func:`load_problem` reads a TOML problem file (:mod:`~stormbo.scenarios.problem`).
"""

from stormbo.scenarios.alpha import Alpha
from stormbo.scenarios.beta import Beta
from stormbo.scenarios.delta import Delta
from stormbo.scenarios.epsilon import Epsilon
from stormbo.scenarios.gamma import Gamma, GammaPystorms
from stormbo.scenarios.problem import ProblemError, load_problem
from stormbo.scenarios.registry import SCENARIOS, is_problem_file, make_env
from stormbo.scenarios.theta import Theta
from stormbo.scenarios.uncertain_gamma import UncertainGamma
from stormbo.scenarios.uncertain_theta import UncertainTheta
from stormbo.scenarios.zeta import Zeta

__all__ = ["Alpha", "Beta", "Delta", "Epsilon", "Gamma", "GammaPystorms", "ProblemError", "SCENARIOS", "Theta",
           "UncertainGamma", "UncertainTheta", "Zeta", "is_problem_file", "load_problem", "make_env"]
