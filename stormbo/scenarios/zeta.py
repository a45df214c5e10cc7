"""Scenario zeta: a combined sewer network with six tanks (pystorms' zeta)."""

from stormbo.envs.swmm import SWMMEnv
from stormbo.objectives import FloodedVolume, FlowChange, FlowVolume

#: Overflow nodes and their weights: 2 for the overflows to the creek, 1 to the river.
OVERFLOWS = {"T1": 1.0, "T2": 1.0, "T3": 1.0, "T4": 1.0, "T5": 1.0, "CSO8": 1.0, "CSO10": 1.0,
             "T6": 2.0, "CSO7": 2.0, "CSO9": 2.0}


class Zeta(SWMMEnv):
    r"""pystorms' zeta (the Astlingen benchmark): the outflow valves V2, V3, V4, V6 of
    four tanks controlled.

    Per routing step, time-weighted (pystorms' ``zeta().performance()`` exactly)::

        w_n * dt_t * flooding_t(n) for the 10 overflows     m3, w_n = 2 to the creek, 1 to the river
        - 0.1 * dt_t * q_t(C14)                             m3 sent to the treatment plant
        + 0.01 * dt_t * |q_t(V_i) - q_{t-1}(V_i)|           roughness of the outflows V1..V6

    with ``dt_t`` pystorms' step lengths (``timing="pystorms"``). Decision: the settings
    of V2, V3, V4, V6 in [0, 1].
    """

    def __init__(self, **kwargs):
        objective = sum(FloodedVolume(n, weight=w, timing="pystorms") for n, w in OVERFLOWS.items())
        objective += FlowVolume("C14", weight=-0.1, timing="pystorms")
        objective += sum(FlowChange(f"V{i}", weight=0.01, time_weighted=True, timing="pystorms") for i in range(1, 7))
        super().__init__("pystorms:zeta", controls=["V2", "V3", "V4", "V6"], objective=objective, name="zeta", **kwargs)
