r"""Closed-loop control: policies whose parameters an optimizer tunes.

A :class:`Policy` sets the controlled links of a SWMM network from what it observes
(depths, flows, ...) at every control step; its decision ``params`` (``n_params`` values
in [0, 1]) is what :class:`~stormbo.envs.SWMMEnv` exposes as ``X``::

    >>> from stormbo.control import DepthRule
    >>> env = SWMMEnv("my.inp", objective, policy=DepthRule(["OR1", "OR2"], ["SU1", "SU2"]),
    ...               control_step=900.0)    # env.dim == 6: (a, b, h) per link

Built in: :class:`Static` (``controls=[...]``: settings held, the paper's strategy),
:class:`Schedule` (piecewise constant over equal time windows), :class:`DepthRule` (two
openings per link around a depth threshold at its sensor); write your own rule by
subclassing :class:`Policy`. The timing (when ``act`` is called and on what) is
:class:`Policy`'s docstring; the loop that runs it is :mod:`stormbo.engine.closed_loop`.

Torch-free and picklable: policies run inside the worker processes that run SWMM.
"""

from stormbo.control.constant_flow import ConstantFlow
from stormbo.control.depth_rule import DepthRule
from stormbo.control.equal_filling import EqualFilling
from stormbo.control.registry import POLICIES, make_policy, with_policy
from stormbo.control.schedule import Schedule
from stormbo.engine.policy import Observation, Policy, Static

__all__ = ["Observation", "Policy", "Static", "Schedule", "DepthRule", "ConstantFlow", "EqualFilling",
           "POLICIES", "make_policy", "with_policy"]
