r"""The scenarios by name (``SCENARIOS``) and :func:`make_env`: a scenario name or a
problem file (TOML, :func:`stormbo.scenarios.problem.load_problem`) to an env."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from stormbo.envs.swmm import SWMMEnv
from stormbo.scenarios.alpha import Alpha
from stormbo.scenarios.beta import Beta
from stormbo.scenarios.delta import Delta
from stormbo.scenarios.epsilon import Epsilon
from stormbo.scenarios.gamma import Gamma, GammaPystorms
from stormbo.scenarios.theta import Theta
from stormbo.scenarios.uncertain_gamma import UncertainGamma
from stormbo.scenarios.uncertain_theta import UncertainTheta
from stormbo.scenarios.zeta import Zeta

#: name -> env class; the names of ``stormbo scenarios``.
SCENARIOS: dict[str, type[SWMMEnv]] = {
    "gamma": Gamma,
    "gamma-pystorms": GammaPystorms,
    "epsilon": Epsilon,
    "theta": Theta,
    "uncertain-theta": UncertainTheta,
    "uncertain-gamma": UncertainGamma,
    "alpha": Alpha,
    "beta": Beta,
    "delta": Delta,
    "zeta": Zeta,
}


def is_problem_file(name: str | os.PathLike) -> bool:
    """Whether ``name`` names a problem file (ends in ``.toml``) rather than a scenario."""
    return str(name).lower().endswith(".toml")


def make_env(name: str | os.PathLike, **options: Any) -> SWMMEnv:
    r"""An env from a scenario name (``stormbo scenarios``) or a problem file's path.

    Args:
        name: A key of :data:`SCENARIOS`, or the path of a TOML problem file.
        **options: Keyword arguments of the env (e.g. ``max_workers``).

    Returns:
        The env.
    """
    if is_problem_file(name):
        from stormbo.scenarios.problem import load_problem

        return load_problem(Path(name), **options)
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; one of {', '.join(SCENARIOS)}, or a problem file (.toml)")
    return SCENARIOS[name](**options)
