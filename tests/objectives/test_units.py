import numpy as np
import pytest

from stormbo.objectives import CLOCK, FLOW_UNITS, FloodedVolume, Objective, Reading, SystemFlooding, VolumeExceedance
from stormbo.objectives.units import (
    CODES,
    check_units,
    flow_units_of,
    length_unit,
    litres_per_second,
    system_of,
    to_system,
    volume_per_flow_second,
    volume_unit,
)

FT = 0.3048  # m in a foot, exact
FT3 = FT**3
GALLON = 231 * 0.0254**3  # m3 in a US gallon, exact
#: Volume of the system's unit carried by one flow unit in one second, from the units' definitions.
EXACT = {"CFS": 1.0, "GPM": GALLON / FT3 / 60, "MGD": 1e6 * GALLON / FT3 / 86400,
         "CMS": 1.0, "LPS": 1e-3, "MLD": 1e3 / 86400}


@pytest.mark.parametrize("units", CODES)
def test_swmms_factors_are_the_units_definitions_to_swmms_rounding(units):
    # SWMM's own factors (ucf.c) are rounded to about 5 digits; stormbo uses them, as the report does
    assert volume_per_flow_second(units) == pytest.approx(EXACT[units], rel=2e-4)
    assert system_of(units) == ("US" if units in ("CFS", "GPM", "MGD") else "SI")
    assert volume_unit(units) == ("ft3" if system_of(units) == "US" else "m3")
    assert length_unit(units) == ("ft" if system_of(units) == "US" else "m")
    assert flow_units_of(CODES.index(units)) == units
    assert to_system("volume", units, system_of(units)) == 1.0 == to_system("flow", units, system_of(units))
    m3_per_flow = EXACT[units] * (FT3 if system_of(units) == "US" else 1.0)
    assert litres_per_second(units) == pytest.approx(1e3 * m3_per_flow, rel=2e-4)


def test_conversions_between_systems():
    assert to_system("volume", "CFS", "SI") == pytest.approx(FT3, rel=2e-4)
    assert to_system("length", "CMS", "US") == pytest.approx(1 / FT, rel=1e-12)
    assert to_system("flow", "MGD", "SI") == pytest.approx(1e6 * GALLON / 86400, rel=2e-4)  # cms per MGD
    assert to_system("flow", "LPS", "US") == pytest.approx(1e-3 / FT3, rel=2e-4)  # cfs per LPS
    with pytest.raises(ValueError, match="unknown FLOW_UNITS 'CFM'.*CFS, GPM, MGD, CMS, LPS, MLD"):
        check_units("CFM")


@pytest.mark.parametrize("units", CODES)
def test_a_time_weighted_term_is_a_volume_in_the_models_system(units):
    rng = np.random.default_rng(1)
    seconds = rng.integers(1, 30, 50).astype(float)
    q = rng.uniform(-1.0, 4.0, 50)
    series = {CLOCK: np.cumsum(seconds), Reading("link", "W", "flow"): q, Reading("node", "J", "flooding"): q.clip(0),
              FLOW_UNITS: np.array([float(CODES.index(units))])}
    loop = sum(max(v, 0.0) * dt for v, dt in zip(q, seconds))  # flow units x s
    for term in (VolumeExceedance("W", 0.0), FloodedVolume("J")):
        assert term.value(series) == pytest.approx(loop * volume_per_flow_second(units), rel=1e-12)
        assert term.unit(units) == volume_unit(units)
    assert (VolumeExceedance("W", 0.0) + SystemFlooding()).unit(units) == volume_unit(units)
    weighted = VolumeExceedance("W", 0.0, weight=7.48)
    assert weighted.unit(units) == volume_unit(units)  # a term's unit: before its weight
    assert Objective.unit(weighted, units) == f"weighted {volume_unit(units)}"  # as a performance


def test_a_series_of_your_own_names_its_flow_units_or_is_told_how():
    q = np.array([1.0, 2.0])
    series = {CLOCK: np.array([10.0, 20.0]), Reading("link", "W", "flow"): q}
    with pytest.raises(ValueError, match=r"VolumeExceedance needs the model's flow units: add FLOW_UNITS"):
        VolumeExceedance("W", 0.0).value(series)
    by_name = VolumeExceedance("W", 0.0).value({**series, FLOW_UNITS: ["MGD"]})  # the name, or SWMM's code
    assert by_name == VolumeExceedance("W", 0.0).value({**series, FLOW_UNITS: np.array([2.0])})
    assert by_name == pytest.approx(30.0 * volume_per_flow_second("MGD"), rel=1e-15)
