r"""SWMM networks as black-box functions ``f(X) -> performance`` (lower is better).

- :class:`SWMMEnv` (:mod:`~stormbo.envs.swmm`): any ``.inp``, its controlled links (or a
  policy's parameters) as the decision, an objective of public terms (:mod:`stormbo.objectives`);
  its construction checks (:mod:`~stormbo.envs.checks`), its summaries (:mod:`~stormbo.envs.summary`);
- :class:`StormEnsembleEnv` (:mod:`~stormbo.envs.storm_env`): the same under a storm ensemble.

The scenarios built on them are :mod:`stormbo.scenarios`. Torch-free at import: simulation
workers import the engine below it only.
"""

from stormbo.envs.storm_env import StormEnsembleEnv
from stormbo.envs.summary import summarize
from stormbo.envs.swmm import SWMMEnv

__all__ = ["SWMMEnv", "StormEnsembleEnv", "summarize"]
