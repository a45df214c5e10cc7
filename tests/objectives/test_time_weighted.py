import numpy as np
import pytest
from pystorms.utilities import exponentialpenalty  # pystorms' own penalty: the oracle

from stormbo.objectives import (
    CLOCK,
    FLOW_UNITS,
    DepthBand,
    ExponentialDepthBand,
    FinalDepth,
    FloodedVolume,
    Flooding,
    FlowChange,
    FlowExceedance,
    FlowVolume,
    LoadingExceedance,
    MassExceedance,
    Reading,
    VolumeExceedance,
    step_lengths,
)


@pytest.fixture
def timed():
    """A small hand-built run: SWMM-like clock (whole seconds, a short first step)."""
    rng = np.random.default_rng(5)
    n = 40
    clock = np.cumsum(np.concatenate([[1.0], rng.integers(1, 30, n - 1).astype(float)]))
    return {
        CLOCK: clock,
        Reading("link", "W1", "flow"): rng.uniform(-1, 3, n),
        Reading("node", "J1", "flooding"): np.where(rng.random(n) < 0.3, rng.random(n), 0.0),
        Reading("node", "B", "depth"): rng.uniform(0, 12, n),
        Reading("node", "001", "pollutant", "TSS"): rng.uniform(0, 200, n),
        Reading("link", "001", "flow"): rng.uniform(0, 300, n),
        FLOW_UNITS: np.array([0.0]),  # CFS (SWMM's code 0), read once after the run
    }


def loop_dt(clock, pystorms=False):
    """Step lengths by a loop over the clock; pystorms' version copies its time-log logic."""
    out, log = [], []
    for t in clock:
        if pystorms:
            prev = log[-1] if len(log) > 1 else 0.0
        else:
            prev = log[-1] if log else 0.0
        out.append(t - prev)
        log.append(t)
    return out


def test_step_lengths_sum_to_the_clock_and_follow_pystorms_log(timed):
    clock = timed[CLOCK]
    assert step_lengths(clock).tolist() == loop_dt(clock)
    assert step_lengths(clock, "pystorms").tolist() == loop_dt(clock, pystorms=True)
    assert float(np.sum(step_lengths(clock))) == clock[-1]
    assert step_lengths(clock, "pystorms")[1] == clock[1] != step_lengths(clock)[1]


def test_volume_terms_weight_by_the_step(timed):
    q, f = timed[Reading("link", "W1", "flow")], timed[Reading("node", "J1", "flooding")]
    for timing in ("swmm", "pystorms"):
        dt = loop_dt(timed[CLOCK], timing == "pystorms")
        volume = sum(d * max(v - 0.5, 0.0) for d, v in zip(dt, q))
        assert VolumeExceedance("W1", 0.5, weight=2.0, timing=timing).value(timed) == pytest.approx(2 * volume, rel=1e-12)
        signed = sum(d * v for d, v in zip(dt, q))
        assert FlowVolume("W1", weight=-0.1, timing=timing).value(timed) == pytest.approx(-0.1 * signed, rel=1e-12)
        flooded = sum(d * v * 7.48 for d, v in zip(dt, f) if v > 0.0)
        assert FloodedVolume("J1", weight=7.48, timing=timing).value(timed) == pytest.approx(flooded, rel=1e-12)
    assert min(q) < 0.0 < VolumeExceedance("W1", 0.0).value(timed) != FlowVolume("W1").value(timed)


def test_mass_exceedance_is_the_load_over_time(timed):
    c, q = timed[Reading("node", "001", "pollutant", "TSS")], timed[Reading("link", "001", "flow")]
    dt = loop_dt(timed[CLOCK])
    mass = sum(d * max(ci * qi * 28.3168 / 10**6 - 1.0, 0.0) for d, ci, qi in zip(dt, c, q))
    assert mass > 0.0
    assert MassExceedance("001", "001", "TSS", threshold=1.0).value(timed) == pytest.approx(mass, rel=1e-12)


def test_depth_band_per_step_and_time_weighted(timed):
    d, dt = timed[Reading("node", "B", "depth")], loop_dt(timed[CLOCK])
    outside = [(2.0 - v if v < 2.0 else v - 9.0 if v > 9.0 else 0.0) for v in d]
    per_step = sum(3.0 * e + (100.0 if e > 0 else 0.0) for e in outside)
    assert DepthBand("B", 2.0, 9.0, weight=3.0, penalty=100.0).value(timed) == pytest.approx(per_step, rel=1e-12)
    timed_value = sum(w * (3.0 * e + (100.0 if e > 0 else 0.0)) for w, e in zip(dt, outside))
    band = DepthBand("B", 2.0, 9.0, weight=3.0, penalty=100.0, time_weighted=True)
    assert band.value(timed) == pytest.approx(timed_value, rel=1e-12)
    assert CLOCK in band.readings and CLOCK not in DepthBand("B", 2.0, 9.0).readings
    with pytest.raises(ValueError, match="low <= high"):
        DepthBand("B", 3.0, 1.0)


def pystorms_delta_penalty(depth, temp):
    """pystorms' delta, one basin, one step: its branches, its exponentialpenalty."""
    if len(temp) == 2:
        if depth > temp[1]:
            return 10**6
        if depth > temp[0]:
            return exponentialpenalty((depth - temp[0]) / (temp[1] - temp[0]), max_penalty=10**6)
        return 0.0
    if depth > temp[0] or depth < temp[1]:
        return 10**6
    if depth > temp[2]:
        return exponentialpenalty((depth - temp[2]) / (temp[0] - temp[2]), max_penalty=10**6)
    if depth < temp[3]:
        return exponentialpenalty((temp[3] - depth) / (temp[3] - temp[1]), max_penalty=10**6)
    return 0.0


def test_exponential_depth_band_is_pystorms_delta_penalty(timed):
    d = timed[Reading("node", "B", "depth")]
    expected = sum(pystorms_delta_penalty(v, (10.0, 2.0, 7.0, 4.0)) for v in d)  # (max, min, high, low)
    assert 0 < expected
    band = ExponentialDepthBand("B", low=4.0, high=7.0, floor=2.0, ceiling=10.0, max_penalty=1e6)
    assert band.value(timed) == pytest.approx(expected, rel=1e-12)
    upper = ExponentialDepthBand("B", high=6.55, ceiling=9.5)  # basin_S: no lower band
    assert upper.value(timed) == pytest.approx(sum(pystorms_delta_penalty(v, (6.55, 9.5)) for v in d), rel=1e-12)
    assert not band.time_weighted and CLOCK not in band.readings
    with pytest.raises(ValueError, match="floor < low"):
        ExponentialDepthBand("B", low=4.0, high=7.0, floor=5.0, ceiling=10.0)


def test_flow_change_is_pystorms_zeta_roughness(timed):
    q, log, total = timed[Reading("link", "W1", "flow")], [], 0.0
    for qt, dt in zip(q, loop_dt(timed[CLOCK], pystorms=True)):  # pystorms' zeta: the log holds q_t already
        log.append(qt)
        prev = log[-2] if len(log) > 1 else qt
        total += abs(prev - qt) * dt * 0.01
    term = FlowChange("W1", weight=0.01, time_weighted=True, timing="pystorms")
    assert term.value(timed) == pytest.approx(total, rel=1e-12)
    per_step = sum(abs(a - b) for a, b in zip(q[1:], q[:-1]))
    assert FlowChange("W1").value(timed) == pytest.approx(per_step, rel=1e-12)


def test_every_term_says_whether_it_weights_by_time():
    per_step = [FlowExceedance("O1", 4.0), Flooding("1"), FinalDepth("1", 0.1),
                LoadingExceedance("001", "001", "TSS", 1.0), DepthBand("1", 0.0, 1.0), FlowChange("O1")]
    timed_terms = [VolumeExceedance("O1", 0.0), FlowVolume("O1"), FloodedVolume("1"),
                   MassExceedance("001", "001", "TSS", 1.0), DepthBand("1", 0.0, 1.0, time_weighted=True)]
    assert not any(t.time_weighted or CLOCK in t.readings for t in per_step)
    assert all(t.time_weighted and CLOCK in t.readings for t in timed_terms)
    with pytest.raises(ValueError, match="timing"):
        FloodedVolume("1", timing="hourly")
    with pytest.raises(ValueError, match="threshold must be finite"):
        VolumeExceedance("O1", float("nan"))
