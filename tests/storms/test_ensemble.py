import numpy as np
import pytest
from swmm.toolkit import shared_enum

from stormbo.engine.inp import resolve_inp
from stormbo.engine.readings import swmm as _swmm
from stormbo.engine.run import _LOCK
from stormbo.storms.ensemble import StormEnsemble
from stormbo.storms.gages import gage_coordinates, gages_in_use, rain_gages
from stormbo.storms.hyetographs import design_storm_draws, lognormal_depths
from tests.storms.test_hyetographs import _steepest_hours

THETA = resolve_inp("pystorms:theta")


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


# --- storms that differ in more than depth ---------------------------------------------------

COORDS = {"A": (0.0, 0.0), "B": (3.0, 0.0), "C": (0.0, 3.0)}


def test_perturbed_design_storms_are_seeded_and_have_the_drawn_depth_duration_type_and_gradient():
    kwargs = dict(depth_cv=0.25, design_hours=6.0, duration_range=(3.0, 12.0), duration_exponent=0.25,
                  max_gradient=0.3)
    a = StormEnsemble.perturbed_design(40, 3.75, gages=COORDS, seed=3, **kwargs)
    assert a == StormEnsemble.perturbed_design(40, 3.75, gages=COORDS, seed=3, **kwargs)
    assert a != StormEnsemble.perturbed_design(40, 3.75, gages=COORDS, seed=4, **kwargs)
    draws = design_storm_draws(40, 3.75, seed=3, **kwargs)
    # the draws, recomputed from one generator in the documented order
    rng = np.random.default_rng(3)
    s2 = np.log1p(0.25 ** 2)
    design = rng.lognormal(np.log(3.75) - s2 / 2, np.sqrt(s2), 40)
    hours = np.round(rng.uniform(3.0, 12.0, 40) * 12) / 12
    kinds = rng.integers(0, 4, 40)
    gradient, direction = rng.uniform(0, 0.3, 40), rng.uniform(0, 2 * np.pi, 40)
    assert np.array_equal(draws["design_depth"], design) and np.array_equal(draws["type"], kinds)
    assert draws["duration_hours"] == pytest.approx(hours, abs=1e-12)
    assert np.array_equal(draws["gradient"], gradient) and np.array_equal(draws["direction"], direction)
    assert set(kinds.tolist()) == {0, 1, 2, 3} and hours.min() >= 3.0 and hours.max() <= 12.0
    assert a.n_steps == 144 and a.step_minutes == 5
    # each storm: its depth is the design depth scaled to its duration, rain on exactly its duration,
    # the peak in the steepest segment of its type's curve stretched to its duration
    assert a.depths == pytest.approx(design * (hours / 6.0) ** 0.25, rel=1e-12)
    f = a.features()
    assert f["wet_minutes"] == pytest.approx(hours * 60, abs=1e-9)
    for k in range(40):  # nested: the window starts at t_p (1 - D / 24)
        lo, hi = _steepest_hours(["I", "IA", "II", "III"][kinds[k]])
        start = (lo + hi) / 2 * (1 - hours[k] / 24)
        assert (lo - start) * 60 <= f["peak_minute"][k] <= (hi - start) * 60
    # the gradient: factor - 1 = g * (u . r) / R, from the centroid (1, 1); R = |(-1, 2)| = sqrt(5)
    for gage, (x, y) in COORDS.items():
        expected = 1 + gradient * (np.cos(direction) * (x - 1) + np.sin(direction) * (y - 1)) / np.sqrt(5)
        assert a.gage_factors[gage] == pytest.approx(expected, rel=1e-12)
        assert f[f"rain_{gage}"] == pytest.approx(expected, rel=1e-12)
        assert np.all(np.abs(expected - 1) <= 0.3)
    assert sum(a.gage_factors.values()) == pytest.approx(np.ones(40) * 3, rel=1e-12)
    assert np.array_equal(a.gage_intensity(5, "B"), a.intensity[5] * a.gage_factors["B"][5])
    assert StormEnsemble.perturbed_design(5, 3.75, seed=0).gage_factors == {}
    for bad in [dict(duration_range=(0.0, 2.0)), dict(max_gradient=1.0), dict(types=("II", "V")),
                dict(duration_exponent=-1.0)]:
        with pytest.raises(ValueError):
            design_storm_draws(3, 3.75, **bad)


def test_gage_factors_round_trip_subset_and_are_validated(tmp_path):
    a = StormEnsemble.perturbed_design(6, 3.75, gages=COORDS, seed=1)
    path = a.to_csv(tmp_path / "s.csv")
    b = StormEnsemble.from_csv(path)
    assert b == a and list(b.gage_factors) == ["A", "B", "C"]
    assert path.read_text().splitlines()[-1].startswith("gage:C,")
    assert a != StormEnsemble(a.intensity, 5, a.names)  # the same hyetographs, uniform in space
    sub = a[[1, 4]]
    assert np.array_equal(sub.gage_factors["A"], a.gage_factors["A"][[1, 4]])
    with pytest.raises(ValueError, match="gage_factors"):
        StormEnsemble(a.intensity, 5, gage_factors={"A": np.ones(5)})
    with pytest.raises(ValueError, match="gage_factors"):
        StormEnsemble(a.intensity, 5, gage_factors={"A": -np.ones(6)})
    with pytest.raises(ValueError, match="not in"):
        a.write_inp(resolve_inp("pystorms:gamma"), tmp_path / "x.inp", 0)


def _series(text):
    """``{series name: [values]}`` of a written network's [TIMESERIES], and ``{gage: series}``."""
    from stormbo.engine.inp import sections, tokens

    lines = text.splitlines()
    found = sections(lines)
    series = {}
    for i in found["TIMESERIES"]:
        words = tokens(lines[i])
        if words:
            series.setdefault(words[0], []).append(float(words[-1]))
    return series, {tokens(lines[i])[0]: tokens(lines[i])[5] for i in found["RAINGAGES"] if tokens(lines[i])}


def test_a_storm_varying_in_space_rains_each_gages_share_on_its_subcatchments(tmp_path):
    from stormbo.engine.inp import sections, tokens

    gamma = resolve_inp("pystorms:gamma")
    used = gages_in_use(gamma)
    coords = gage_coordinates(gamma)
    storms = StormEnsemble.perturbed_design(3, 3.75, gages={g: coords[g] for g in used}, seed=2, max_gradient=0.3,
                                            duration_range=(1.0, 2.0))
    k = 1
    text = storms.write_inp(gamma, tmp_path / "x.inp", k, drain_hours=1.0).read_text()
    series, reads = _series(text)
    for g in rain_gages(gamma):
        values = series[reads[g]]
        factor = storms.gage_factors[g][k] if g in used else 1.0
        assert reads[g] == (f"STORM_{g}" if g in used else "DESIGN_10YR12HR_ALT")
        # the written depth (intensity x 5 min, summed) is the drawn depth times the gage's factor
        assert sum(values) * 5 / 60 == pytest.approx(storms.depths[k] * factor, rel=1e-12)
    # and SWMM rains it: each subcatchment gets the intensity of its own gage
    lines = text.splitlines()
    gage_of = [tokens(lines[i])[1] for i in sections(lines)["SUBCATCHMENTS"] if tokens(lines[i])]
    rain, minutes = _rain_of_every_subcatchment(str(tmp_path / "x.inp"))
    inside = minutes < storms.duration_minutes - 1e-6
    block = np.floor((minutes[inside] - 1e-9) / 5).astype(int)
    expected = np.column_stack([storms.gage_intensity(k, g)[block] for g in gage_of])
    assert rain[inside] == pytest.approx(expected, rel=1e-9)
    assert len(set(np.round(storms.gage_factors[g][k], 12) for g in used)) == 3  # three different rains


def test_uncertain_thetas_storms_are_their_definition_and_its_networks_rain_them(tmp_path):
    from pathlib import Path

    from stormbo.engine.inp import sections, tokens
    from stormbo.scenarios.uncertain_theta import UncertainTheta, default_storms

    storms = default_storms()
    # an independent route: the lognormal draws and the Type II table interpolated by hand
    rng = np.random.default_rng(0)
    s2 = np.log1p(0.25 ** 2)
    depths = rng.lognormal(np.log(25.4) - s2 / 2, np.sqrt(s2), 20)
    hours = [0, 2, 4, 6, 7, 8, 8.5, 9, 9.5, 9.75, 10, 10.5, 11, 11.5, 11.75, 12, 12.5, 13, 13.5, 14, 16, 20, 24]
    fraction = [0, .022, .048, .080, .098, .120, .133, .147, .163, .172, .181, .204, .235, .283, .357, .663, .735,
                .772, .799, .820, .880, .952, 1.0]
    expected = np.diff(np.interp(np.arange(289) / 12.0, hours, fraction))[None, :] * depths[:, None] * 12.0
    assert storms.intensity == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert storms.gage_factors == {}
    base = Path(THETA).read_text().splitlines()
    found = sections(base)
    rain_lines = set(found["TIMESERIES"]) | set(found["RAINGAGES"])
    with UncertainTheta(max_workers=0) as env:
        assert env.storms == storms
        for k in (0, 7, 19):
            text = Path(env.storm_inp(k)).read_text()
            series, reads = _series(text)
            # the one gage reads the storm, 5-minute intensities exactly as drawn, then a last 0
            assert list(reads) == ["1"] and series[reads["1"]] == storms.intensity[k].tolist() + [0.0]
            lines = text.splitlines()
            times = [tokens(lines[i])[1] for i in sections(lines)["TIMESERIES"]
                     if tokens(lines[i]) and tokens(lines[i])[0] == reads["1"]]
            assert times == [f"{m // 60}:{m % 60:02d}" for m in range(0, 1445, 5)]
            options = {tokens(lines[i])[0]: tokens(lines[i])[1] for i in sections(lines)["OPTIONS"] if tokens(lines[i])}
            # theta starts 02/25/2018 00:00: 24 h of storm and 12 h of draining
            assert (options["END_DATE"], options["END_TIME"]) == ("02/26/2018", "12:00:00")
            # everything but the rain and the end of the run is the network's own, line by line
            kept = [line for i, line in enumerate(base) if i not in rain_lines and not line.startswith("END_")]
            written = sections(lines)
            ours = set(written["TIMESERIES"]) | set(written["RAINGAGES"])
            assert [line for i, line in enumerate(lines) if i not in ours and not line.startswith("END_")] == kept
