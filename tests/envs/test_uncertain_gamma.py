from pathlib import Path

import numpy as np
import pytest

from stormbo.envs import SCENARIOS, Gamma, StormEnsemble, make_env
from stormbo.envs.inp import sections, tokens
from stormbo.envs.simulation import resolve_inp
from stormbo.envs.storms import rain_gages
from stormbo.envs.uncertain_gamma import GAMMA_DEPTH_IN, UncertainGamma, gamma_storms, nominal_storm
from tests.envs.conftest import imports_torch

GAMMA = resolve_inp("pystorms:gamma")


def own_storm():
    """Gamma's own rain (its series of 5-min volumes, in) as intensities (in/h)."""
    lines = Path(GAMMA).read_text().splitlines()
    return np.array([float(tokens(lines[i])[-1]) for i in sections(lines)["TIMESERIES"] if tokens(lines[i])]) * 12.0


def test_the_default_ensemble_falls_on_all_ten_gages_and_keeps_gammas_end():
    env = UncertainGamma(max_workers=0)
    assert env.n_storms == 20 and env.dim == 4 and env.controls == ("O1", "O2", "O3", "O4")
    assert env.storms == gamma_storms(20, 0) and env.storms.duration_minutes == 360
    assert env.storms.depths.mean() == pytest.approx(GAMMA_DEPTH_IN, rel=0.15)
    assert nominal_storm().depths == pytest.approx([GAMMA_DEPTH_IN], rel=1e-12)
    gages = rain_gages(GAMMA)
    assert len(gages) == 10
    written = Path(env.storm_inp(6)).read_text()
    lines = written.splitlines()
    rows = [tokens(lines[i]) for i in sections(lines)["RAINGAGES"] if tokens(lines[i])]
    assert {r[0] for r in rows} == set(gages) and all(r[1] == "INTENSITY" and r[2] == "0:05" for r in rows)
    series = [float(tokens(lines[i])[-1]) for i in sections(lines)["TIMESERIES"] if tokens(lines[i])]
    assert series == env.storms.intensity[6].tolist() + [0.0]
    end = [ln.split()[1] for ln in lines if ln.startswith(("END_DATE", "END_TIME"))]
    assert end == ["07/12/2014", "00:00:00"]  # gamma's own: the final depths are read there
    env.close()
    assert SCENARIOS["uncertain-gamma"] is UncertainGamma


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
    code = ("from stormbo.envs.uncertain_gamma import UncertainGamma, nominal_storm\n"
            "env = UncertainGamma(storms=nominal_storm(), max_workers=0)\n"
            "assert env.storm_values([[0.5, 0.5, 0.5, 0.5]], 0).shape == (1,)\n"
            "env.close()")
    assert not imports_torch(code)
