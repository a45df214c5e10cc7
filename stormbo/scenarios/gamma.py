"""Scenario gamma: a separated stormwater network of 11 basins (pystorms' gamma)."""

from typing import Any

from stormbo.envs.swmm import SWMMEnv
from stormbo.objectives import FinalDepth, Flooding, FlowExceedance


class Gamma(SWMMEnv):
    r"""The paper's gamma: the 4 most downstream basins controlled, O5..O11 fully open.

    A 25-year, 6-hour SCS type II storm over 11 basins in series and parallel. For each
    controlled basin ``i`` in 1..4 (the objective of the paper's code, kLabUM/BaeOpt)::

        sum_t max(q_t(O_i) - 4 cfs, 0)          outflow above 4 cfs (0.11 m3/s)
        + 1e4 * sum_t flooding_t(i)             flooding, per routing step
        + 1e3 * d_T(i)   if d_T(i) > 0.1 ft     water left in the basin at the end

    Decision: the settings of O1..O4 in [0, 1]. Uncontrolled (all open): 1.211e5.
    """

    def __init__(self, **kwargs: Any):
        basins = ["1", "2", "3", "4"]
        objective = sum(
            FlowExceedance(f"O{b}", threshold=4.0)
            + Flooding(b, weight=1e4)
            + FinalDepth(b, above=0.1, weight=1e3)
            for b in basins
        )
        super().__init__(
            "pystorms:gamma",
            controls=[f"O{b}" for b in basins],
            objective=objective,
            fixed={f"O{i}": 1.0 for i in range(5, 12)},
            name="gamma",
            **kwargs,
        )


class GammaPystorms(SWMMEnv):
    r"""pystorms' own gamma: all 11 valves controlled, pystorms' objective.

    For each basin ``i`` in 1..11: ``sum_t max(q_t(O_i) - 4 cfs, 0)``, plus 1e6 for every
    step in which node ``i`` floods, plus 7e5 if its final depth exceeds 0.1 ft.
    Uncontrolled: 4.002e8.
    """

    def __init__(self, **kwargs: Any):
        basins = [str(i) for i in range(1, 12)]
        objective = sum(FlowExceedance(f"O{b}", threshold=4.0) for b in basins)
        objective += sum(Flooding(b, weight=0.0, penalty=1e6) for b in basins)
        objective += sum(FinalDepth(b, above=0.1, weight=0.0, penalty=7e5) for b in basins)
        super().__init__(
            "pystorms:gamma",
            controls=[f"O{b}" for b in basins],
            objective=objective,
            name="gamma-pystorms",
            **kwargs,
        )
