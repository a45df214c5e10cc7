import numpy as np
import pytest
from swmm.toolkit import shared_enum

from stormbo.envs.simulation import _LOCK, _swmm, resolve_inp
from stormbo.envs.storms import SCS_TYPE_II, StormEnsemble, lognormal_depths, rain_gages, scs_type_ii

THETA = resolve_inp("pystorms:theta")


def test_scs_type_ii_integrates_to_the_depth_and_peaks_before_noon():
    i = scs_type_ii(82.8, duration_hours=24, step_minutes=5)
    assert i.shape == (288,)
    assert i.sum() * 5 / 60 == pytest.approx(82.8, rel=1e-12)
    peak_hour = np.argmax(i) * 5 / 60
    assert 11.75 <= peak_hour < 12.0  # the steepest segment of the mass curve
    # the mass curve at the table's own ordinates
    mass = np.concatenate([[0.0], np.cumsum(i) * 5 / 60]) / 82.8
    for hour, fraction in SCS_TYPE_II:
        assert mass[int(round(hour * 12))] == pytest.approx(fraction, abs=1e-12)
    # a 6-h storm is the same curve stretched: same depth, 4x the peak intensity
    short = scs_type_ii(82.8, duration_hours=6, step_minutes=5)
    assert short.sum() * 5 / 60 == pytest.approx(82.8, rel=1e-12)
    assert short.max() == pytest.approx(4 * scs_type_ii(82.8, 24, 20).max(), rel=1e-12)


@pytest.mark.parametrize("kwargs", [dict(step_minutes=7), dict(step_minutes=0), dict(duration_hours=-1.0),
                                    dict(depth=-1.0), dict(depth=float("nan"))])
def test_scs_type_ii_rejects_bad_input(kwargs):
    args = dict(depth=10.0, duration_hours=24.0, step_minutes=5) | kwargs
    with pytest.raises(ValueError):
        scs_type_ii(**args)


def test_lognormal_depths_match_the_stated_mean_and_std():
    d = lognormal_depths(82.8, 8.28, 200_000, seed=1)
    assert d.mean() == pytest.approx(82.8, rel=2e-3)
    assert d.std() == pytest.approx(8.28, rel=1e-2)
    assert np.array_equal(lognormal_depths(82.8, 8.28, 20, seed=1), lognormal_depths(82.8, 8.28, 20, seed=1))
    assert np.all(lognormal_depths(10.0, 0.0, 5) == pytest.approx(10.0, rel=1e-14))
    for bad in [dict(mean=0.0, std=1.0, n=3), dict(mean=1.0, std=-1.0, n=3), dict(mean=1.0, std=1.0, n=0)]:
        with pytest.raises(ValueError):
            lognormal_depths(**bad)
    with pytest.raises(ValueError):
        lognormal_depths(1.0, 0.1, 3, seed=-2)


def test_ensemble_is_seeded_and_round_trips_through_csv_exactly(tmp_path):
    a = StormEnsemble.scs_type_ii(20, mean_depth=25.4, depth_cv=0.25, seed=7)
    assert a == StormEnsemble.scs_type_ii(20, mean_depth=25.4, depth_cv=0.25, seed=7)
    assert a != StormEnsemble.scs_type_ii(20, mean_depth=25.4, depth_cv=0.25, seed=8)
    assert a.intensity.shape == (20, 288) and a.n_storms == 20 and a.duration_minutes == 1440
    assert a.depths == pytest.approx(lognormal_depths(25.4, 6.35, 20, seed=7), rel=1e-12)
    path = a.to_csv(tmp_path / "storms.csv")
    b = StormEnsemble.from_csv(path)
    assert b == a and np.array_equal(b.intensity, a.intensity) and b.names == a.names
    assert path.read_text().splitlines()[0].startswith("minute,storm_00,storm_01")
    sub = a[[3, 5]]
    assert sub.names == ("storm_03", "storm_05") and np.array_equal(sub.intensity, a.intensity[[3, 5]])


def test_ensemble_rejects_bad_tables(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,a\n0,1.0\n")
    with pytest.raises(ValueError, match="not a storm ensemble"):
        StormEnsemble.from_csv(bad)
    bad.write_text("minute,a\n0,1.0\n7,x\n")
    with pytest.raises(ValueError, match="unreadable"):
        StormEnsemble.from_csv(bad)
    bad.write_text("minute,a\n0,1.0\n5,1.0\n15,1.0\n")
    with pytest.raises(ValueError, match="equal steps"):
        StormEnsemble.from_csv(bad)
    with pytest.raises(ValueError, match="finite"):
        StormEnsemble(np.array([[1.0, -1.0]]), 5)
    with pytest.raises(ValueError, match="names"):
        StormEnsemble(np.ones((2, 3)), 5, names=("a", "a"))


def test_plot_draws_every_storm():
    import matplotlib.pyplot as plt

    storms = StormEnsemble.scs_type_ii(4, seed=0)
    fig = storms.plot()
    assert len(fig.axes[0].patches) == 4  # one step outline per storm
    plt.close(fig)
    fig = storms.plot(cumulative=True)
    ends = sorted(line.get_ydata()[-1] for line in fig.axes[0].lines)  # each mass curve ends at its depth
    assert ends == pytest.approx(sorted(storms.depths), rel=1e-12)
    plt.close(fig)


def _rainfall_seen_by_swmm(inp):
    """Rain intensity of subcatchment SC1 and the elapsed time (days) after every step."""
    code = shared_enum.SubcatchResult.RAIN.value
    with _LOCK:
        _swmm.swmm_open(inp, inp + ".rpt", inp + ".out")
        try:
            _swmm.swmm_start(0)
            sc = _swmm.project_get_index(shared_enum.ObjectType.SUBCATCH.value, "SC1")
            rain, times = [], []
            while True:
                t = _swmm.swmm_step()
                if t <= 0.0:
                    break
                rain.append(_swmm.subcatch_get_result(sc, code))
                times.append(t)
            end = _swmm.simulation_get_datetime(shared_enum.TimeProperty.END_DATE.value)
            _swmm.swmm_end()
        finally:
            _swmm.swmm_close()
    return np.array(rain), np.array(times), end


def test_written_network_rains_the_storm_and_ends_after_drain_hours(tmp_path):
    storms = StormEnsemble.scs_type_ii(3, mean_depth=25.4, depth_cv=0.25, seed=0, duration_hours=6, step_minutes=15)
    inp = str(storms.write_inp(THETA, tmp_path / "s1.inp", 1, drain_hours=3.0))
    with open(inp) as f:
        text = f.read()
    assert "INTENSITY 0:15" in text
    assert "END_DATE             02/25/2018" in text and "END_TIME             09:00:00" in text
    assert text.count("\nT ") == storms.n_steps + 1  # the old series is gone
    rain, times, end = _rainfall_seen_by_swmm(inp)
    assert tuple(end[:5]) == (2018, 2, 25, 9, 0)
    minutes = times * 1440.0
    inside = minutes < storms.duration_minutes - 1e-6
    # each step's rain is the intensity of the 15-min block it falls in (SWMM reads it as is)
    block = np.floor((minutes[inside] - 1e-9) / 15).astype(int)
    assert rain[inside] == pytest.approx(storms.intensity[1][block], rel=1e-9)
    assert np.all(rain[minutes > storms.duration_minutes + 1] == 0.0)
    with pytest.raises(ValueError, match="storm index"):
        storms.write_inp(THETA, tmp_path / "x.inp", 3)
    with pytest.raises(ValueError, match="no rain gage"):
        storms.write_inp(THETA, tmp_path / "x.inp", 0, gage="9")


def _rain_of_every_subcatchment(inp):
    """Rain intensity of every subcatchment (columns) after every step (rows), and the step times (days)."""
    code = shared_enum.SubcatchResult.RAIN.value
    with _LOCK:
        _swmm.swmm_open(inp, inp + ".rpt", inp + ".out")
        try:
            _swmm.swmm_start(0)
            n = _swmm.project_get_count(shared_enum.ObjectType.SUBCATCH.value)
            rain, times = [], []
            while True:
                t = _swmm.swmm_step()
                if t <= 0.0 or t * 1440.0 > 200.0:
                    break
                rain.append([_swmm.subcatch_get_result(i, code) for i in range(n)])
                times.append(t)
            _swmm.swmm_end()
        finally:
            _swmm.swmm_close()
    return np.array(rain), np.array(times) * 1440.0


def test_events_of_your_own_become_an_ensemble(tmp_path):
    (tmp_path / "june.csv").write_text("time,intensity\n0:00,0.5\n0:10,2.0\n0:20,1.0\n")
    (tmp_path / "july.csv").write_text("2024-07-05 10:00,0.0\n2024-07-05 10:05,3.0\n2024-07-05 10:10,1.5\n"
                                       "2024-07-05 10:15,0.25\n2024-07-05 10:20,0.25\n2024-07-05 10:25,0.25\n"
                                       "2024-07-05 10:30,0.25\n")
    (tmp_path / "late.csv").write_text("30,1.0\n45,4.0\n")  # minutes; starts half an hour in
    storms = StormEnsemble.from_events([tmp_path / "june.csv", tmp_path / "july.csv", tmp_path / "late.csv"])
    assert storms.names == ("june", "july", "late") and storms.step_minutes == 5
    # each depth is the sum of intensity x its own step, whatever the common step
    assert storms.depths == pytest.approx([(0.5 + 2.0 + 1.0) * 10 / 60, (3.0 + 1.5 + 4 * 0.25) * 5 / 60,
                                           (1.0 + 4.0) * 15 / 60], rel=1e-12)
    assert storms.intensity[0, :6].tolist() == [0.5, 0.5, 2.0, 2.0, 1.0, 1.0] and storms.n_steps == 12
    assert storms.intensity[2, :6].tolist() == [0.0] * 6 and storms.intensity[2, 6:].tolist() == [1.0] * 3 + [4.0] * 3
    features = storms.features()
    assert features["peak"].tolist() == [2.0, 3.0, 4.0] and features["wet_minutes"].tolist() == [30.0, 30.0, 30.0]
    for text, match in [("0,1.0\n5,1.0\n15,1.0\n", "one whole number"), ("0,1.0\n5,-1.0\n", "row 2"),
                        ("0,1.0\nsoon,2.0\n", "row 2"), ("7,1.0\n12,1.0\n", "multiple of the step")]:
        (tmp_path / "bad.csv").write_text(text)
        with pytest.raises(ValueError, match=match):
            StormEnsemble.from_events([tmp_path / "bad.csv"])


def test_write_inp_rains_on_the_networks_own_gages(tmp_path):
    storms = StormEnsemble.from_events([_event(tmp_path)])
    alpha, gamma = resolve_inp("pystorms:alpha"), resolve_inp("pystorms:gamma")
    assert rain_gages(alpha) == {"RainGage": "2-yr"} and len(rain_gages(gamma)) == 10
    for network in (alpha, gamma):  # alpha's gage is not "1"; gamma has ten, all rewritten by default
        inp = str(storms.write_inp(network, tmp_path / "x.inp", 0, drain_hours=1.0))
        rain, minutes = _rain_of_every_subcatchment(inp)
        inside = minutes < storms.duration_minutes - 1e-6
        block = np.floor((minutes[inside] - 1e-9) / storms.step_minutes).astype(int)
        expected = np.repeat(storms.intensity[0][block][:, None], rain.shape[1], axis=1)
        assert rain[inside] == pytest.approx(expected, rel=1e-9)  # every subcatchment, under every gage
    with pytest.raises(ValueError, match="no rain gage '1'.*RainGage"):
        storms.write_inp(alpha, tmp_path / "x.inp", 0, gage="1")
    with pytest.raises(ValueError, match="R9033.*read the same TIMESERIES"):
        storms.write_inp(gamma, tmp_path / "x.inp", 0, gage="R9032")
    named = storms.write_inp(gamma, tmp_path / "y.inp", 0, gage=list(rain_gages(gamma)), drain_hours=1.0)
    assert named.read_text() == (tmp_path / "x.inp").read_text()  # every gage named = the default


def _event(tmp_path):
    path = tmp_path / "event.csv"
    path.write_text("time,intensity\n0:00,1.5\n0:10,3.0\n0:20,0.5\n")
    return path
