"""Scenario delta: detention ponds kept within depth bands (pystorms' delta)."""

from stormbo.engine.inp import cap_column, private_copy
from stormbo.envs.swmm import SWMMEnv
from stormbo.objectives import ExponentialDepthBand, Flooding, FlowExceedance

#: pystorms' bands: ``{basin: (floor, low, high, ceiling)}`` in ft (basin_S: no lower band).
BANDS = {"basin_C": (2.21, 3.28, 3.8, 5.7), "basin_S": (float("-inf"), float("-inf"), 6.55, 9.5),
         "basin_N1": (2.11, 5.2, 5.8, 5.92), "basin_N2": (4.04, 4.44, 5.04, 6.59),
         "basin_N3": (5.28, 5.32, 5.92, 11.99)}
FLOODING_NODES = ["junc_N4sc", "basin_N4", "junc_N3sc", "basin_N3", "junc_N2sc", "basin_N2", "junc_N1sc",
                  "basin_N1", "junc_Csc", "basin_C", "junc_Ssc", "basin_S", "junc_EinflowA"]


def valid_infiltration(lines: list[str]) -> list[str]:
    r"""delta's ``.inp`` with its Green-Ampt initial moisture deficits capped at 1.

    Seven subcatchments (sc_N2B, sc_N1B, sc_centralA, sc_south, sc_N2A, sc_N3, sc_N4) read
    ``3 0.5 4``, SWMM's default *Horton* parameters, under ``INFILTRATION GREEN_AMPT``:
    suction 3 in, conductivity 0.5 in/h and an initial moisture deficit of 4. The deficit
    is a fraction of the soil volume; SWMM 5.2 refuses values above 1 (ERROR 235 at line
    85 of [INFIL]), SWMM 5.1 accepted them. 1 is the nearest valid value (the driest
    soil); nothing else changes.
    """
    return cap_column(lines, "INFILTRATION", 3, 1.0)[0]


class Delta(SWMMEnv):
    r"""pystorms' delta: weirs weir_N3, weir_N2, weir_N1, weir_C and orifice_S controlled,
    five ponds kept in their depth bands, the outflow below 12 cfs.

    Per routing step, not time-weighted (pystorms' ``delta().performance()`` exactly)::

        (1e6 + 1) ** u_t - 1 for each pond, u_t the fraction of the way from its band
            [low, high] to its limit (floor or ceiling), 1e6 beyond the limits
        + 1e6 for each of 13 nodes flooding at that step
        + 10 * max(q_t(conduit_Eout) - 12, 0)

    Runs on a private copy of pystorms' network whose invalid infiltration parameters are
    capped (:func:`valid_infiltration`): the shipped file does not load on SWMM 5.2.
    Decision: the five settings in [0, 1].
    """

    def __init__(self, **kwargs):
        objective = sum(ExponentialDepthBand(b, low, high, floor, ceiling, max_penalty=1e6)
                        for b, (floor, low, high, ceiling) in BANDS.items())
        objective += sum(Flooding(n, weight=0.0, penalty=1e6) for n in FLOODING_NODES)
        objective += FlowExceedance("conduit_Eout", threshold=12.0, weight=10.0)
        inp = private_copy("pystorms:delta", valid_infiltration, self)
        controls = ["weir_N3", "weir_N2", "weir_N1", "weir_C", "orifice_S"]
        super().__init__(inp, controls=controls, objective=objective, name="delta", **kwargs)
