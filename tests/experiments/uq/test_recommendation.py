import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import norm

from stormbo.experiments.uq import (
    RiskAwareRecommendation,
    describe_model,
    describe_risk,
    model_recommendation,
    risk_aware,
    valve_grid,
)


def _quantile(values, q):
    """Linear interpolation between order statistics (numpy's default, Hyndman-Fan type 7)."""
    x = sorted(values)
    h = (len(x) - 1) * q
    lo = math.floor(h)
    return x[lo] + (h - lo) * (x[min(lo + 1, len(x) - 1)] - x[lo])


@pytest.fixture
def constructed():
    """11 openings x 4 storms: small openings flood, 0.3-0.5 meet every storm, wide ones exceed."""
    valves = valve_grid(11)
    outcomes = np.ones((11, 4))
    outcomes[:3] += np.array([[0.9, 0.5, 0.3, 0.2], [0.4, 0.2, 0.1, 0.05], [0.1, 0.0, 0.0, 0.0]])
    outcomes[6:] += np.linspace(0.01, 0.05, 5)[:, None] * np.array([0.0, 1.0, 2.0, 3.0])
    return valves, outcomes


def test_risk_aware_on_a_constructed_grid(constructed):
    valves, outcomes = constructed
    rec = risk_aware(valves, outcomes, quantile=0.95)
    assert rec.meets == [0.3, 0.4, 0.5] and rec.ranges == [[0.3, 0.5]]
    assert rec.valve in rec.meets and rec.value == 1.0 and rec.mean == 1.0 and rec.worst_deviation == 0.0
    assert rec.storms_met_at_valve == 4
    # 0.2 fails under 1 storm; 0.6 exceeds under 3 of 4 (its first storm adds 0)
    assert rec.failed_below == 1 and rec.failed_above == 3
    assert rec.extra == {}  # the openings meeting 95% of the storms are exactly those meeting all
    # with a tolerance of 5% of the inflow, 0.6 (at most 3% over) is accepted
    loose = risk_aware(valves, outcomes, tolerance=math.log(1.05))
    assert loose.ranges == [[0.3, 0.6]]
    assert loose.worst_deviation == pytest.approx(0.03 - 0.015)
    none = risk_aware(valves, outcomes + 0.5)
    assert none.meets == [] and none.ranges == [] and none.failed_below is None and none.failed_above is None


def test_risk_aware_against_a_loop():
    rng = np.random.default_rng(2)
    valves = valve_grid(21)
    # met under every storm at 0.4 (the excess is at most 0 there), never at 0 or 1, by chance in between
    outcomes = 1.0 + np.maximum(rng.uniform(-0.05, 0.05, (21, 15)) + 2.0 * (valves[:, None] - 0.4) ** 2 - 0.05, 0.0)
    for q in (0.5, 0.8, 0.95):
        rec = risk_aware(valves, outcomes, quantile=q)
        upper = [_quantile(row, q) for row in outcomes]
        assert rec.value == pytest.approx(min(upper), rel=1e-14)
        assert upper[list(valves).index(rec.valve)] == pytest.approx(min(upper), rel=1e-14)
        meets = [float(v) for v, row in zip(valves, outcomes) if all(x <= 1.0 for x in row)]
        assert rec.meets == meets and len(meets) > 0
        rows = [row for row in outcomes if all(x <= 1.0 for x in row)]
        assert rec.worst_deviation == pytest.approx(max(abs(x - row.mean()) for row in rows for x in row), abs=1e-15)
        best = outcomes[list(valves).index(rec.valve)]
        assert rec.storms_met_at_valve == sum(x <= 1.0 for x in best)
        assert rec.mean == pytest.approx(sum(best) / len(best), rel=1e-14)
        below = [sum(x > 1.0 for x in row) for v, row in zip(valves, outcomes) if v < meets[0]]
        assert rec.failed_below == (min(below) if below else None)


def test_risk_aware_refuses_bad_input(constructed):
    valves, outcomes = constructed
    for kwargs, match in ((dict(outcomes=outcomes[:5]), "n_valves x n_storms"), (dict(quantile=1.0), "quantile"),
                          (dict(quantile=0.4), "quantile"), (dict(tolerance=-0.1), "tolerance"),
                          (dict(tolerance=math.nan), "tolerance")):
        args = {"valves": valves, "outcomes": outcomes, **kwargs}
        with pytest.raises(ValueError, match=match):
            risk_aware(**args)


def test_model_recommendation_minimizes_the_predicted_quantile():
    valves = valve_grid(5)
    outcomes = np.array([[1.2, 1.4], [1.0, 1.1], [1.0, 1.0], [1.0, 1.3], [1.5, 1.6]])
    # lowest mean at 0.25, lowest std at 0.75: the median picks the mean, a high quantile the std
    prediction = pd.DataFrame({"valve": valves, "mean": [1.3, 1.0, 1.05, 1.1, 1.5],
                               "std": [0.1, 0.2, 0.1, 0.01, 0.1], "noise_std": 0.0})
    assert model_recommendation(prediction, valves, outcomes, quantile=0.5)["valve"] == 0.25
    high = model_recommendation(prediction, valves, outcomes, quantile=0.99)
    z = norm.ppf(0.99)
    predicted = [m + z * s for m, s in zip(prediction["mean"], prediction["std"])]
    assert high["valve"] == valves[int(np.argmin(predicted))] == 0.75
    assert high["predicted_quantile"] == pytest.approx(1.1 + 0.01 * z, rel=1e-14)
    assert high["empirical_quantile"] == pytest.approx(_quantile([1.0, 1.3], 0.99), rel=1e-14)
    assert high["storms_met"] == 1 and high["n_storms"] == 2
    assert model_recommendation(prediction, valves, outcomes, 0.99, tolerance=math.log(1.3))["storms_met"] == 2


def _rec(**changes):
    numbers = dict(valve=0.16, quantile=0.95, value=1.0, meets=[0.15, 0.16, 0.17], ranges=[[0.15, 0.17]],
                   worst_deviation=0.0, n_storms=20, storms_met_at_valve=20, mean=1.0, failed_below=2,
                   failed_above=5)
    return RiskAwareRecommendation(**{**numbers, **changes})


def test_the_wording_says_the_numbers():
    assert describe_risk(_rec()) == (
        "Valve openings 0.15 to 0.17 keep the outflow below 1 m3/s without flooding under every one of the 20 "
        "storms; there the performance deviates from its expected value by at most 0.000, whichever storm occurs. "
        "Every smaller opening fails under at least 2 and every wider one under at least 5 of the 20 storms. "
        "The opening that minimizes the 95% quantile of the performance over the storms is 0.16 (95% quantile "
        "1.0000, mean 1.0000); it meets the objective under 20 of 20 storms.")
    one = describe_risk(_rec(meets=[1.0], ranges=[[1.0, 1.0]], valve=1.0, failed_above=None, threshold=2.5,
                             tolerance=0.05))
    assert one.startswith("Only the valve opening 1.00 keeps flooding plus exceedance of 2.5 m3/s below 5% of the "
                          "inflow under every one of the 20 storms;")
    assert "Every smaller opening fails under at least 2 of the 20 storms. " in one and "wider" not in one
    none = describe_risk(_rec(meets=[], ranges=[], worst_deviation=0.1234, value=1.05, mean=1.01, failed_below=None,
                              failed_above=None, storms_met_at_valve=17,
                              extra={"near_range": [0.1, 0.2], "near_worst_deviation": 0.05}))
    assert none == (
        "No valve opening keeps the outflow below 1 m3/s without flooding under all 20 storms; at the least risky "
        "one the performance deviates from its expected value by up to 0.123. Openings 0.10 to 0.20 meet it "
        "under at least 95% of the storms, deviating from their expected performance by at most 0.050. The "
        "opening that minimizes the 95% quantile of the performance over the storms is 0.16 (95% quantile 1.0500, "
        "mean 1.0100); it meets the objective under 17 of 20 storms.")
    decision = {"valve": 0.18, "predicted_quantile": 1.01234, "empirical_quantile": 1.0, "storms_met": 19,
                "n_storms": 20}
    assert describe_model(decision, 200, 0.95) == (
        "The MLH-GP fitted to the 200 BO evaluations recommends 0.18 (predicted 95% quantile 1.0123; empirically "
        "1.0000, meeting the objective under 19 of 20 storms).")


def test_risk_aware_text_is_its_wording(constructed):
    rec = risk_aware(*constructed)
    assert rec.text == describe_risk(rec)
    assert "Valve openings 0.30 to 0.50 keep the outflow below 1 m3/s without flooding" in rec.text
    assert "Every smaller opening fails under at least 1 and every wider one under at least 3 of the 4" in rec.text
