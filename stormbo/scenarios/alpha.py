"""Scenario alpha: a combined sewer network with five regulators (pystorms' alpha)."""

from stormbo.envs.swmm import SWMMEnv
from stormbo.objectives import Flooding, VolumeExceedance

WEIRS = ["W1", "W2", "W3", "W4", "W5"]
FLOODING_NODES = ["J1", "J2", "J3", "J4", "J5a", "J5b", "JC1a", "JC1b", "JC2", "JC3a", "JC3b", "JC4a",
                  "JC4b", "JC4c", "JC5", "JI1", "JI2", "JI3a", "JI3b", "JI4", "JI5", "R1", "R2", "R3", "R4", "R5"]


class Alpha(SWMMEnv):
    r"""pystorms' alpha (SWMM's Example 8, a 2-year storm): orifices Or1..Or5 of the five
    regulators controlled, the overflows over weirs W1..W5 to the stream minimized.

    Per routing step (pystorms' ``alpha().performance()`` exactly)::

        dt_t * max(q_t(W_i), 0) for each weir W1..W5      overflow volume, ft3 (time-weighted)
        + 1e6 * flooding_t(n) for each of 26 nodes        flooding rate, cfs (per step)

    with ``dt_t`` pystorms' step lengths (``timing="pystorms"``). Runs with ``THREADS 1``
    (``SWMMEnv``'s default; the shipped file asks for 4: the same results, slower in
    parallel). Decision: the settings of Or1..Or5 in [0, 1].
    """

    def __init__(self, **kwargs):
        objective = sum(VolumeExceedance(w, threshold=0.0, timing="pystorms") for w in WEIRS)
        objective += sum(Flooding(n, weight=1e6) for n in FLOODING_NODES)
        super().__init__("pystorms:alpha", controls=[f"Or{i}" for i in range(1, 6)], objective=objective, name="alpha", **kwargs)
