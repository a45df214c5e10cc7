from pathlib import Path

import pytest

from stormbo.engine.inp import resolve_inp, sections, tokens
from stormbo.envs import SWMMEnv
from stormbo.envs.checks import did_you_mean
from stormbo.objectives import Flooding, FlowExceedance

THETA = resolve_inp("pystorms:theta")


def _ids(*names):
    """The ids of the sections ``names`` of theta.inp, read line by line."""
    lines = Path(THETA).read_text().splitlines()
    found = sections(lines)
    return [tokens(lines[i])[0] for name in names for i in found.get(name, []) if tokens(lines[i])]


def test_did_you_mean_offers_the_closest_ids_or_says_how_many_there_are():
    assert did_you_mean("C7x", ["C7", "C17", "J3"], "link") == "; did you mean 'C7' or 'C17'?"
    assert did_you_mean("zzz", ["C7", "C17", "J3"], "link") == " (it has 3 links)"


def test_an_unknown_id_names_the_files_closest_ids():
    objective = FlowExceedance("8", 0.5)
    settable = _ids("ORIFICES", "WEIRS", "PUMPS", "OUTLETS")
    assert settable == ["1", "2"]
    with pytest.raises(ValueError, match=r"unknown link 'O1': not in theta.inp; did you mean '1'\?"):
        SWMMEnv(THETA, ["O1"], objective)
    with pytest.raises(ValueError, match=r"unknown link 'nope': not in theta.inp \(it has 2 settable links\)"):
        SWMMEnv(THETA, ["nope"], objective)
    nodes = _ids("JUNCTIONS", "OUTFALLS", "STORAGE", "DIVIDERS")
    assert {"P1", "P2", "PJ3"} <= set(nodes)
    with pytest.raises(ValueError, match=r"unknown node 'P3': not in theta.inp; did you mean 'PJ3' or 'P2' or 'P1'\?"):
        SWMMEnv(THETA, ["1"], objective + Flooding("P3"))


def test_a_decision_by_link_id_is_the_decision_in_the_controls_order():
    objective = FlowExceedance("8", 0.5)
    with SWMMEnv(THETA, ["1", "2"], objective, max_workers=0) as env:
        assert env.check({"2": 0.7, "1": 0.3}).tolist() == [[0.3, 0.7]]
        by_id = env.summary({"2": 0.7, "1": 0.3})
        assert by_id.equals(env.summary([0.3, 0.7]))
        for bad, message in [({"1": 0.3}, r"missing \['2'\]"), ({"1": 0.3, "2": 0.7, "8": 1.0}, r"unknown \['8'\]"),
                             ({"1": 0.3, "2": 1.5}, "outside")]:
            with pytest.raises(ValueError, match=message):
                env.check(bad)
