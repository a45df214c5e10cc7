import os
from pathlib import Path

import pytest
from swmm.toolkit import shared_enum

from stormbo.engine.inp import hhmm, read_network, resolve_inp, sections, self_contained, set_end, tokens, write_rain
from stormbo.engine.readings import swmm as _swmm
from stormbo.engine.run import _LOCK, check_inp

THETA = resolve_inp("pystorms:theta")
_LINK_TYPES = {"CONDUIT": "conduit", "PUMP": "pump", "ORIFICE": "orifice", "WEIR": "weir", "OUTLET": "outlet"}
_NODE_TYPES = {"JUNCTION": "junction", "OUTFALL": "outfall", "STORAGE": "storage", "DIVIDER": "divider"}


def _engine_network(inp, tmp):
    """The ids, types and connections SWMM itself reads from ``inp`` (the oracle)."""
    L, N, P = (shared_enum.ObjectType[k].value for k in ("LINK", "NODE", "POLLUT"))
    with _LOCK:
        _swmm.swmm_open(inp, os.path.join(tmp, "r.rpt"), os.path.join(tmp, "r.out"))
        try:
            nodes = {_swmm.project_get_id(N, i): _NODE_TYPES[shared_enum.NodeType(_swmm.node_get_type(i)).name]
                     for i in range(_swmm.project_get_count(N))}
            links, ends = {}, {}
            for i in range(_swmm.project_get_count(L)):
                name = _swmm.project_get_id(L, i)
                links[name] = _LINK_TYPES[shared_enum.LinkType(_swmm.link_get_type(i)).name]
                ends[name] = tuple(_swmm.project_get_id(N, j) for j in _swmm.link_get_connections(i))
            pollutants = [_swmm.project_get_id(P, i) for i in range(_swmm.project_get_count(P))]
            units = shared_enum.FlowUnits(_swmm.simulation_get_unit(shared_enum.UnitProperty.FLOW_UNIT.value)).name
        finally:
            _swmm.swmm_close()
    return links, nodes, ends, pollutants, units


@pytest.mark.parametrize("name", ["theta", "gamma", "epsilon", "alpha"])
def test_read_network_equals_what_swmm_reads(name, tmp_path):
    inp = resolve_inp(f"pystorms:{name}")
    links, nodes, ends, pollutants, units = _engine_network(inp, str(tmp_path))
    net = read_network(inp)
    assert net.links == links and net.nodes == nodes
    assert net.link_nodes == ends
    assert net.pollutants == pollutants
    assert net.flow_units == units
    assert net.m3_per_s == pytest.approx({"CFS": 0.3048**3, "CMS": 1.0}[units], rel=1e-5)
    assert net.length_units == ("ft" if units == "CFS" else "m")


def test_tokens_sections_and_hhmm():
    assert tokens("  J1  99.5 1.5 ; a comment ; more") == ["J1", "99.5", "1.5"]
    assert tokens(";; only a comment") == []
    lines = ["[TITLE]", "x", "[options]", "A 1", ";c", "[END]"]
    assert sections(lines) == {"TITLE": [1], "OPTIONS": [3, 4], "END": []}
    assert [hhmm(m) for m in (0, 5, 90, 1440, 1441.4)] == ["0:00", "0:05", "1:30", "24:00", "24:01"]


def test_set_end_replaces_or_inserts_the_end():
    lines = ["[OPTIONS]", "START_DATE 02/28/2024", "START_TIME 23:00", "END_DATE 02/28/2024", "X 1"]
    out = set_end(lines, 120.0)  # across midnight into a leap day
    assert [line.split() for line in out] == [["[OPTIONS]"], ["START_DATE", "02/28/2024"],
                                              ["END_TIME", "01:00:00"],  # inserted after START_DATE
                                              ["START_TIME", "23:00"], ["END_DATE", "02/29/2024"], ["X", "1"]]
    assert lines[3] == "END_DATE 02/28/2024"  # the input is not modified
    bare = set_end(["START_DATE 12/31/2023"], 24 * 60.0 + 30)
    assert [line.split() for line in bare] == [["START_DATE", "12/31/2023"], ["END_DATE", "01/01/2024"],
                                               ["END_TIME", "00:30:00"]]
    with pytest.raises(ValueError, match="no START_DATE"):
        set_end(["END_DATE 01/01/2020"], 10.0)
    with pytest.raises(ValueError, match="unreadable START_DATE"):
        set_end(["START_DATE 2020-01-01"], 10.0)


def test_write_rain_changes_only_the_gage_the_series_and_the_end(tmp_path):
    base = Path(THETA).read_text().splitlines()
    out = write_rain(THETA, tmp_path / "copy.inp", [1.0, 2.5, 0.25], 10, gage="1", drain_hours=2.0)
    new = out.read_text().splitlines()
    series = [line for line in new if tokens(line)[:1] == ["T"]]
    assert [tokens(line)[1:] for line in series] == [["0:00", "1.0"], ["0:10", "2.5"], ["0:20", "0.25"],
                                                    ["0:30", "0.0"]]
    gage = [line for line in new if tokens(line)[:1] == ["1"] and "TIMESERIES" in line]
    assert len(gage) == 1 and tokens(gage[0])[1:3] == ["INTENSITY", "0:10"]
    assert [tokens(line)[1] for line in new if tokens(line)[:1] == ["END_TIME"]] == ["02:30:00"]
    # every other line is the base's, in order
    def edited(line):
        words = tokens(line)
        return bool(words) and (words[0] in ("T", "END_DATE", "END_TIME") or words[-2:] == ["TIMESERIES", "T"])

    kept = [line for line in base if not edited(line)]
    assert len(kept) > 100 and [line for line in new if not edited(line)] == kept
    assert Path(THETA).read_text().splitlines() == base  # the base is never written
    with pytest.raises(ValueError, match="no rain gage '9'"):
        write_rain(THETA, tmp_path / "x.inp", [1.0], 5, gage="9")
    with pytest.raises(ValueError, match="drain_hours"):
        write_rain(THETA, tmp_path / "x.inp", [1.0], 5, drain_hours=0.0)
    no_series = tmp_path / "dry.inp"
    no_series.write_text("[RAINGAGES]\n1 INTENSITY 0:05 1.0 TIMESERIES T\n")
    with pytest.raises(ValueError, match=r"no \[RAINGAGES\] or \[TIMESERIES\] section"):
        write_rain(no_series, tmp_path / "x.inp", [1.0], 5)


RULES = """
[CONTROLS]
;; a comment naming ORIFICE 2 SETTING = 1 is not a rule
RULE R1
IF SIMULATION TIME < 1
THEN ORIFICE 1 SETTING = 0.5

RULE R2
IF NODE P1 DEPTH > 1
AND LINK 2 FLOW > 0.1
OR  ORIFICE 2 SETTING > 0.3
THEN ORIFICE 1 SETTING = 1
AND CONDUIT 8 STATUS = OPEN
ELSE ORIFICE 1 SETTING = 0
PRIORITY 2
"""


def test_read_network_finds_what_would_switch_a_link(tmp_path):
    beta = read_network(resolve_inp("pystorms:beta"))
    assert beta.pump_switches == {"P0": (1.0, 0.5)} and beta.rules == {}  # [PUMPS]: P0 ... OFF 1 0.5
    assert beta.overrides("P0") == ["its start-up/shut-off depths 1/0.5 of [PUMPS]"] and beta.overrides("R2") == []
    inp = tmp_path / "theta.inp"
    inp.write_text(Path(THETA).read_text() + RULES)
    check_inp(inp)  # SWMM reads these rules
    net = read_network(inp)
    # actions only (THEN, ELSE and the AND that follows them), never the links a condition reads
    assert net.rules == {"1": ["R1", "R2"], "8": ["R2"]}
    assert net.overrides("1") == ["rule R1 of [CONTROLS]", "rule R2 of [CONTROLS]"] and net.overrides("2") == []
    assert read_network(THETA).rules == {} and read_network(THETA).pump_switches == {}


def test_a_network_that_names_a_file_is_not_self_contained():
    gamma = Path(resolve_inp("pystorms:gamma")).read_text().splitlines()
    assert self_contained(gamma)  # its rain is a time series in the file ("RptFile" in a comment only)
    gage = ["[RAINGAGES]", ";;Name Format Interval SCF Source", "RG1 INTENSITY 0:15 1.0 FILE rain.dat RG1 IN"]
    assert not self_contained(gamma + gage)
    assert not self_contained(gamma + ["[FILES]", "USE HOTSTART start.hsf"])
    assert self_contained(gamma + ["[FILES]", ";; none"])
