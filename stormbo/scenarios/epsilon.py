"""Scenario epsilon: a combined sewer network with 11 inflatable dams (pystorms' epsilon)."""

from typing import Any

from stormbo.envs.swmm import SWMMEnv
from stormbo.objectives import Flooding, LoadingExceedance

FLOODING_NODES = ["004", "006", "011", "022", "027", "030", "033", "039", "044", "050", "060"]


class Epsilon(SWMMEnv):
    r"""pystorms' epsilon: 11 inflatable storage dams ISD001..ISD011, 15 days of dry and
    wet weather, the TSS load to the treatment plant kept below 1.075 kg/s.

    Per routing step (pystorms' ``epsilon().performance()`` exactly)::

        max(TSS_t(node 001) * q_t(link 001) * 28.3168 / 1e6 - 1.075, 0)    kg/s above 1.075
        + 1e9 for each of 11 nodes flooding at that step

    Decision: the 11 dam settings in [0, 1]. Uncontrolled (all open): 7688.
    """

    def __init__(self, **kwargs: Any):
        objective = LoadingExceedance("001", "001", "TSS", threshold=1.075)
        objective += sum(Flooding(n, weight=0.0, penalty=1e9) for n in FLOODING_NODES)
        super().__init__(
            "pystorms:epsilon",
            controls=[f"ISD{i:03d}" for i in range(1, 12)],
            objective=objective,
            name="epsilon",
            **kwargs,
        )
