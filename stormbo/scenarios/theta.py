"""Scenario theta: two basins in parallel draining to one outlet (pystorms' theta)."""

from typing import Any

from stormbo.envs.swmm import SWMMEnv
from stormbo.objectives import Flooding, FlowExceedance


class Theta(SWMMEnv):
    r"""pystorms' theta: both valves (links 1 and 2, below basins P1 and P2) controlled.

    Per routing step (pystorms' ``theta().performance()`` exactly)::

        10 * max(q_t(link 8) - 0.5, 0)      outflow above the threshold
        + 1e6 for each basin (P1, P2) flooding at that step

    Decision: the settings of valves 1 and 2 in [0, 1]. Uncontrolled: 1630.34.
    """

    def __init__(self, **kwargs: Any):
        objective = FlowExceedance("8", threshold=0.5, weight=10.0)
        objective += Flooding("P1", weight=0.0, penalty=1e6) + Flooding("P2", weight=0.0, penalty=1e6)
        super().__init__("pystorms:theta", controls=["1", "2"], objective=objective, name="theta", **kwargs)
