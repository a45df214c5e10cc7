import numpy as np
import pytest

from stormbo.objectives import FLOW_UNITS, FinalDepth, Flooding, FlowExceedance, LoadingExceedance, Objective, Reading


def loop_sum(values, f):
    return sum(f(v) for v in values)


@pytest.fixture
def series():
    rng = np.random.default_rng(3)
    return {
        Reading("link", "O1", "flow"): rng.uniform(0, 8, 500),
        Reading("node", "1", "flooding"): np.where(rng.random(500) < 0.1, rng.random(500), 0.0),
        Reading("node", "1", "depth"): rng.uniform(0, 2, 500),
        Reading("node", "001", "pollutant", "TSS"): rng.uniform(0, 200, 500),
        Reading("link", "001", "flow"): rng.uniform(0, 300, 500),
        FLOW_UNITS: np.array([0.0]),  # CFS, read once after the run
    }


def test_flow_exceedance(series):
    q = series[Reading("link", "O1", "flow")]
    term = FlowExceedance("O1", threshold=4.0, weight=2.5)
    expected = 2.5 * loop_sum(q, lambda v: max(v - 4.0, 0.0))
    assert term.value(series) == pytest.approx(expected, rel=1e-12)
    assert FlowExceedance("O1", threshold=100.0).value(series) == 0.0


def test_flooding_weight_and_penalty(series):
    f = series[Reading("node", "1", "flooding")]
    n_flooded = int((f > 0).sum())
    assert n_flooded > 0
    assert Flooding("1", weight=1e4).value(series) == pytest.approx(1e4 * f.sum(), rel=1e-12)
    assert Flooding("1", weight=0.0, penalty=1e6).value(series) == 1e6 * n_flooded


def test_final_depth_uses_the_last_value(series):
    d = series[Reading("node", "1", "depth")]
    assert FinalDepth("1", above=d[-1] - 0.01, weight=1e3).value(series) == pytest.approx(1e3 * d[-1])
    assert FinalDepth("1", above=d[-1] + 0.01, weight=1e3).value(series) == 0.0
    assert FinalDepth("1", above=d[-1] - 0.01, weight=0.0, penalty=7e5).value(series) == 7e5
    assert FinalDepth("1", 0.1).final_readings == (Reading("node", "1", "depth"),)
    assert FinalDepth("1", 0.1).readings == ()


def test_loading_exceedance_matches_pystorms_arithmetic(series):
    c = series[Reading("node", "001", "pollutant", "TSS")]
    q = series[Reading("link", "001", "flow")]
    expected = loop_sum(zip(c, q), lambda cq: max(cq[0] * cq[1] * 28.3168 / 10**6 - 1.075, 0.0))
    term = LoadingExceedance("001", "001", "TSS", threshold=1.075)
    assert expected > 0
    assert term.value(series) == pytest.approx(expected, rel=1e-12)


def test_composition_sums_terms_and_shares_readings(series):
    a, b = FlowExceedance("O1", 4.0), Flooding("1", weight=10.0)
    c = FinalDepth("1", 0.1, weight=1e3)
    objective = a + b + c
    assert isinstance(objective, Objective)
    assert objective.terms == (a, b, c)
    assert objective.value(series) == pytest.approx(a.value(series) + b.value(series) + c.value(series))
    summed = sum([a, b, FlowExceedance("O1", 5.0)])
    assert summed.readings == (Reading("link", "O1", "flow"), Reading("node", "1", "flooding"))
    assert "FlowExceedance(link='O1', threshold=4.0, weight=1.0)" in repr(objective)


# --- time-weighted terms (and the per-step depth bands) -----------------------------------


@pytest.mark.parametrize("make", [
    lambda: FlowExceedance("O1", float("nan")),
    lambda: FlowExceedance("O1", 4.0, weight=float("inf")),
    lambda: Flooding("1", penalty=float("nan")),
    lambda: FinalDepth("1", above=float("nan")),
    lambda: LoadingExceedance("001", "001", "TSS", float("-inf")),
])
def test_a_non_finite_number_is_refused_where_the_term_is_built(make):
    with pytest.raises(ValueError, match="must be finite"):
        make()
