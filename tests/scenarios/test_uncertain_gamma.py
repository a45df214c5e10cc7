from pathlib import Path

import numpy as np
import pytest

from stormbo.engine.inp import resolve_inp, sections, tokens
from stormbo.optim.risk_bo import storm_features
from stormbo.scenarios import SCENARIOS, Gamma, make_env
from stormbo.scenarios.uncertain_gamma import (
    GAMMA_DEPTH_CV,
    GAMMA_DEPTH_IN,
    GAMMA_DURATION_EXPONENT,
    GAMMA_DURATION_RANGE,
    GAMMA_MAX_GRADIENT,
    UncertainGamma,
    gamma_storms,
    nominal_storm,
)
from stormbo.storms import StormEnsemble
from stormbo.storms.gages import rain_gages
from stormbo.storms.hyetographs import design_storm_draws
from tests.oracles import imports_torch

GAMMA = resolve_inp("pystorms:gamma")


def own_storm():
    """Gamma's own rain (its series of 5-min volumes, in) as intensities (in/h)."""
    lines = Path(GAMMA).read_text().splitlines()
    return np.array([float(tokens(lines[i])[-1]) for i in sections(lines)["TIMESERIES"] if tokens(lines[i])]) * 12.0


def test_the_default_ensemble_falls_on_all_ten_gages_and_keeps_gammas_end():
    env = UncertainGamma(max_workers=0)
    assert env.n_storms == 20 and env.dim == 4 and env.controls == ("O1", "O2", "O3", "O4")
    assert env.storms == gamma_storms(20, 0) and env.storms.duration_minutes == 720
    assert nominal_storm().depths == pytest.approx([GAMMA_DEPTH_IN], rel=1e-12)
    assert nominal_storm().duration_minutes == 360 and nominal_storm().gage_factors == {}
    gages = rain_gages(GAMMA)
    assert len(gages) == 10
    written = Path(env.storm_inp(6)).read_text()
    lines = written.splitlines()
    rows = [tokens(lines[i]) for i in sections(lines)["RAINGAGES"] if tokens(lines[i])]
    assert {r[0] for r in rows} == set(gages) and all(r[1] == "INTENSITY" and r[2] == "0:05" for r in rows)
    reads = {r[0]: r[5] for r in rows}
    series = {}
    for i in sections(lines)["TIMESERIES"]:
        if tokens(lines[i]):
            series.setdefault(tokens(lines[i])[0], []).append(float(tokens(lines[i])[-1]))
    for g in gages:  # the three gages in use read their share, the seven others the storm itself
        factor = env.storms.gage_factors[g][6] if g in ("R9163", "R9164", "R9294") else 1.0
        assert series[reads[g]] == (env.storms.intensity[6] * factor).tolist() + [0.0]
    end = [ln.split()[1] for ln in lines if ln.startswith(("END_DATE", "END_TIME"))]
    assert end == ["07/12/2014", "00:00:00"]  # gamma's own: the final depths are read there
    env.close()
    assert SCENARIOS["uncertain-gamma"] is UncertainGamma


def test_the_ensemble_is_seeded_and_varies_in_depth_timing_shape_and_space():
    a = gamma_storms(20, 0)
    assert a == gamma_storms(20, 0) and a != gamma_storms(20, 1)
    draws = design_storm_draws(20, GAMMA_DEPTH_IN, depth_cv=GAMMA_DEPTH_CV, seed=0, design_hours=6.0,
                               duration_range=GAMMA_DURATION_RANGE, duration_exponent=GAMMA_DURATION_EXPONENT,
                               max_gradient=GAMMA_MAX_GRADIENT)
    # each storm's depth is the drawn one, its rain lasts its drawn duration
    assert a.depths == pytest.approx(draws["depth"], rel=1e-12)
    f = a.features()
    assert f["wet_minutes"] == pytest.approx(draws["duration_hours"] * 60, abs=1e-9)
    assert set(draws["type"].tolist()) == {0, 1, 2, 3}  # all four SCS types among the 20
    assert 3.0 <= draws["duration_hours"].min() and draws["duration_hours"].max() <= 12.0
    # the peak between a fifth and three fifths of the 12-h window, the centroid moving with the type
    assert np.ptp(f["peak_minute"]) > 120 and np.ptp(f["centroid_minute"]) > 120
    for g in ("R9163", "R9164", "R9294"):
        assert np.all(np.abs(a.gage_factors[g] - 1) <= GAMMA_MAX_GRADIENT) and np.ptp(a.gage_factors[g]) > 0.1
    # the risk-aware model's inputs: scaled to [0, 1], timing and space among them (not depth alone)
    F, names = storm_features(a)
    assert F.shape == (20, len(names)) and F.min() == 0.0 and F.max() == 1.0
    assert {"depth", "peak_minute", "wet_minutes"} <= set(names) and any(n.startswith("rain_") for n in names)


def test_gammas_own_storm_gives_gammas_values_and_a_dry_storm_none():
    storms = StormEnsemble(np.vstack([own_storm(), np.zeros_like(own_storm())]), 5, ("own", "dry"))
    X = np.array([[0.3, 0.6, 0.9, 0.2], [1.0, 1.0, 1.0, 1.0]])
    with UncertainGamma(storms=storms, max_workers=2) as env, Gamma(max_workers=2) as gamma:
        Z = env.evaluate_storms(X)
        expected = gamma(X).numpy().ravel()
    # gamma's gages read 5-min VOLUMES with an interval of 0.083333 h, ours the same depths as
    # INTENSITY over exactly 5 min: 4e-6 more rain per step, 1e-4 of the objective at most
    assert Z[:, 0] == pytest.approx(expected, rel=2e-4)
    assert np.all(Z[:, 1] == 0.0)  # no rain on any of the 10 gages: nothing flows, floods or stays


def test_bad_gages_and_the_simulation_side_stays_torch_free():
    with pytest.raises(ValueError, match="no rain gage 'R1'.*R9032"):
        nominal_storm().write_inp(GAMMA, "/dev/null", 0, gage="R1")
    with pytest.raises(ValueError, match="read the same TIMESERIES"):
        nominal_storm().write_inp(GAMMA, "/dev/null", 0, gage=["R9032"])
    assert make_env("uncertain-gamma", max_workers=0).name == "uncertain-gamma"
    code = ("from stormbo.scenarios.uncertain_gamma import UncertainGamma, nominal_storm\n"
            "env = UncertainGamma(storms=nominal_storm(), max_workers=0)\n"
            "assert env.storm_values([[0.5, 0.5, 0.5, 0.5]], 0).shape == (1,)\n"
            "env.close()")
    assert not imports_torch(code)


#: A robust decision (stormbo/experiments/uncertain_gamma.py robust: BO on the ensemble's CVaR_0.9, the best
#: of 100 decisions x 20 storms) and the decision BO found for the design storm alone (nominal,
#: seed 1, 30 simulations), rounded to 4 decimals: inputs of the test, not outputs of the code.
X_ROBUST = [0.1506, 0.5787, 0.0, 0.7765]
X_NOMINAL = [0.3169, 0.4825, 1.0, 0.2885]


def _cvar90(z):
    """Empirical CVaR_0.9 of 20 outcomes: the mean of the worst 2."""
    return float(np.sort(z)[-2:].mean())


def test_the_design_storms_decision_floods_under_the_longest_deepest_storms():
    X = np.array([X_ROBUST, X_NOMINAL])
    with UncertainGamma(storms=gamma_storms(20, 0)[[6, 7]], max_workers=2) as env:  # two of the ensemble's 20
        Z = env.evaluate_storms(X)
    with UncertainGamma(storms=nominal_storm(), max_workers=2) as design:
        y = design.storm_values(X, 0)
    assert y[1] < 1e3 < 1e4 < y[0]  # under the design storm the nominal decision is far better,
    assert Z[1].min() > 1e7 and Z[0].max() < 1e5  # under storms 06 and 07 far worse: it floods, the robust one never


def test_the_design_storms_decision_is_not_the_robust_one(uncertain_gamma):
    X = np.array([X_ROBUST, X_NOMINAL])
    Z = uncertain_gamma.evaluate_storms(X)
    with UncertainGamma(storms=nominal_storm(), max_workers=2) as design:
        y = design.storm_values(X, 0)
    # under the design storm the nominal decision is far better ...
    assert y[1] < 1e3 < 1e4 < y[0]
    # ... over the ensemble far worse: the flooding term (1e4 per cfs and step) dominates it under the
    # longest, deepest storms (06: 5.96 in in 12 h, 07: 5.44 in in 11.8 h), the robust one's never
    assert _cvar90(Z[0]) < 1e-2 * _cvar90(Z[1])
    assert Z[1, 6] > 1e7 and Z[1, 7] > 1e7 and np.sum(Z[1] > 1e7) == 2
    assert Z[0].max() < 1e5
