"""Scenario beta: a stormwater network under a tidal outfall (pystorms' beta)."""

from stormbo.envs.swmm import SWMMEnv
from stormbo.objectives import FloodedVolume

FLOODING_NODES = ["J4", "J8", "J13", "J33", "J53", "J54", "J64", "J65", "J98", "J102", "J145", "J146"]
GALLONS_PER_FT3 = 7.48  # pystorms' factor


class Beta(SWMMEnv):
    r"""pystorms' beta: orifice R2, pump P0 and weir W0 controlled, flooding at 12 nodes
    minimized.

    Per routing step (pystorms' ``beta().performance()`` exactly)::

        7.48 * dt_t * flooding_t(n) for each of the 12 nodes     flooded volume, gallons

    with ``dt_t`` pystorms' step lengths (``timing="pystorms"``), time-weighted. Pump P0
    has start-up/shut-off depths (1 and 0.5 ft), so SWMM switches it itself; ``SWMMEnv``
    finds them and, as pystorms does, sets the decision again before every routing step
    (``env.reapply``), so that SWMM's switch does not carry into the next step (held once,
    P0's setting would not matter; SWMM still switches it inside the steps whose depth calls
    for it). Runs with ``THREADS 1`` (``SWMMEnv``'s default; the shipped
    file asks for 4: the same results, several times slower in parallel). Decision: R2,
    P0, W0 in [0, 1].
    """

    def __init__(self, **kwargs):
        objective = sum(FloodedVolume(n, weight=GALLONS_PER_FT3, timing="pystorms") for n in FLOODING_NODES)
        super().__init__("pystorms:beta", controls=["R2", "P0", "W0"], objective=objective, name="beta", **kwargs)
