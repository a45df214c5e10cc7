from stormbo.engine.inp import resolve_inp
from stormbo.storms.gages import gage_coordinates, gages_in_use, own_series, rain_gages

NETWORK = """[TITLE]
a network of three gages

[RAINGAGES]
;;Name  Format    Interval SCF  Source
G1      INTENSITY 0:05     1.0  TIMESERIES  S1
G2      INTENSITY 0:05     1.0  TIMESERIES  S1
G3      INTENSITY 0:05     1.0  FILE        "rain.dat" STA MM

[SUBCATCHMENTS]
;;Name  Gage  Outlet  Area
C1      G2    J1      1.0
C2      G3    J1      1.0

[SYMBOLS]
;;Gage  X-Coord  Y-Coord
G1      10.5     -2.0
G2      0        1e3
"""


def test_the_gages_of_a_written_network(tmp_path):
    inp = tmp_path / "net.inp"
    inp.write_text(NETWORK)
    assert rain_gages(inp) == {"G1": "S1", "G2": "S1", "G3": None}  # G3 reads a FILE
    assert gage_coordinates(inp) == {"G1": (10.5, -2.0), "G2": (0.0, 1000.0)}
    assert gages_in_use(inp) == ["G2", "G3"]  # G1 rains on no subcatchment
    copy = own_series(inp, tmp_path / "copy.inp", ["G2"])
    assert rain_gages(copy) == {"G1": "S1", "G2": "STORM_G2", "G3": None}
    kept = [line for line in NETWORK.splitlines() if not line.startswith("G2 ")]
    assert [line for line in copy.read_text().splitlines() if not line.startswith("G2 ")] == kept


def test_the_gages_of_pystorms_networks():
    alpha, gamma = resolve_inp("pystorms:alpha"), resolve_inp("pystorms:gamma")
    assert rain_gages(alpha) == {"RainGage": "2-yr"} and len(rain_gages(gamma)) == 10
    assert gages_in_use(gamma) == ["R9163", "R9164", "R9294"]  # the three gages gamma's 19 subcatchments read
    coordinates = gage_coordinates(gamma)
    assert len(coordinates) == 10 and coordinates["R9164"] == (41115.887, 64707.014)
