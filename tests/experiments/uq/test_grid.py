import json
import re

import numpy as np
import pytest
from scipy.stats import f_oneway

from stormbo.experiments.uq import (
    empirical_outcomes,
    empirical_summary,
    noise_dependence,
    read_table,
    valve_grid,
    write_table,
)
from stormbo.scenarios import UncertainTheta


def test_valve_grid_is_the_decimal_grid():
    for n in (2, 11, 101):
        v = valve_grid(n)
        assert v.tolist() == [float(f"{k / (n - 1):.12f}") for k in range(n)]  # 0.07 is the float 0.07
    for bad in (1, 0, 2.0, True, "11"):
        with pytest.raises(ValueError, match="n_valves"):
            valve_grid(bad)


def test_empirical_summary_is_the_population_mean_and_std():
    rng = np.random.default_rng(3)
    valves, outcomes = valve_grid(7), rng.gamma(2.0, size=(7, 9))
    summary = empirical_summary(valves, outcomes)
    assert list(summary.columns) == ["valve", "mean", "std"] and summary["valve"].tolist() == valves.tolist()
    for i, row in enumerate(outcomes):
        mean = sum(row) / len(row)
        std = (sum((x - mean) ** 2 for x in row) / len(row)) ** 0.5  # ddof = 0: the whole ensemble
        assert summary["mean"][i] == pytest.approx(mean, rel=1e-13)
        assert summary["std"][i] == pytest.approx(std, rel=1e-12)


def test_noise_dependence_against_a_loop_and_brown_forsythe_as_anova():
    valves = valve_grid(11)
    rng = np.random.default_rng(1)
    hetero = 1.0 + (0.01 + valves[:, None]) * rng.standard_normal((11, 30))
    hetero[4] = 1.0  # a constant row: left out of the test of equal spread
    noise = noise_dependence(valves, hetero)
    std = [float(np.sqrt(np.mean((row - row.mean()) ** 2))) for row in hetero]
    assert noise["std_min"] == pytest.approx(min(std), abs=1e-15) and noise["valve_of_std_min"] == 0.4
    assert noise["std_max"] == pytest.approx(max(std)) and noise["valve_of_std_max"] == valves[int(np.argmax(std))]
    assert noise["std_median"] == pytest.approx(sorted(std)[5])
    # Brown-Forsythe = one-way ANOVA of the absolute deviations from each group's median
    varying = [row for k, row in enumerate(hetero) if k != 4]
    anova = f_oneway(*[np.abs(row - np.median(row)) for row in varying]).pvalue
    assert noise["levene_p"] == pytest.approx(anova, rel=1e-9) and noise["levene_p"] < 1e-6
    homo = 1.0 + 0.3 * rng.standard_normal((11, 30))
    assert noise_dependence(valves, homo)["levene_p"] > 1e-3
    assert np.isnan(noise_dependence(valves, np.ones((11, 4)))["levene_p"])


@pytest.fixture(scope="module")
def env():
    with UncertainTheta(n_storms=3) as env:
        yield env


def test_outcomes_are_each_opening_under_each_storm(env, capsys):
    valves = valve_grid(3)
    outcomes = empirical_outcomes(env, valves, progress=True)
    assert outcomes.shape == (3, 3)
    with UncertainTheta(n_storms=3, max_workers=0) as inline:  # one simulation at a time, in this process
        for i, v in enumerate(valves):
            for k in range(3):
                assert outcomes[i, k] == inline.storm_values([[v]], [k])[0]
    # the 9 simulations were reported (a plain line: pytest's stderr is not a terminal)
    assert re.search(r"uq grid simulations: 9/9 \(100%\)", capsys.readouterr().err)


def test_the_cache_is_read_back_not_recomputed(env, tmp_path):
    valves, cache, messages = valve_grid(3), tmp_path / "grid.csv", []
    first = empirical_outcomes(env, valves, cache, messages.append)
    assert "9 simulations" in messages[-1]
    header, table = read_table(cache)
    assert header == ["valve", *env.storms.names] and table[:, 0].tolist() == valves.tolist()
    assert np.array_equal(table[:, 1:], first)
    # a value planted in the table comes back: the table is read, nothing is simulated
    table[1, 2] = 123.0
    write_table(cache, header, table)
    again = empirical_outcomes(env, valves, cache, messages.append)
    assert "read from" in messages[-1] and again[1, 1] == 123.0
    assert np.array_equal(np.delete(again.ravel(), 4), np.delete(first.ravel(), 4))


def test_another_ensemble_or_grid_invalidates_the_cache(env, tmp_path):
    valves, cache = valve_grid(3), tmp_path / "grid.csv"
    empirical_outcomes(env, valves, cache)
    header, table = read_table(cache)
    table[:, 1:] = 123.0  # planted: must not survive a change of scenario
    write_table(cache, header, table)
    messages = []
    with UncertainTheta(n_storms=3, drain_hours=6.0) as shorter:
        outcomes = empirical_outcomes(shorter, valves, cache, messages.append)
        assert "simulations" in messages[-1] and not np.any(outcomes == 123.0)
        assert json.loads(cache.with_suffix(".json").read_text())["drain_hours"] == 6.0
        assert np.array_equal(read_table(cache)[1][:, 1:], outcomes)
        with UncertainTheta(n_storms=3, drain_hours=6.0, max_workers=0) as inline:
            assert outcomes[2, 0] == inline.storm_values([[1.0]], [0])[0]
        # a finer grid over the same ensemble is recomputed too
        finer = empirical_outcomes(shorter, valve_grid(5), cache, messages.append)
    assert "15 simulations" in messages[-1] and finer.shape == (5, 3)
    assert np.array_equal(finer[[0, 2, 4]], outcomes)


def test_bad_openings_are_refused_before_any_simulation(env, tmp_path):
    with pytest.raises(ValueError):
        empirical_outcomes(env, np.array([0.0, 1.5]), tmp_path / "grid.csv")
    assert not (tmp_path / "grid.csv").exists()
