"""The rain and dates of a problem file: every key of ``[storm]``, ``start`` and ``end``, and every
option of the env a problem file can set, each against the same problem built in Python."""

import datetime as dt
from pathlib import Path

import numpy as np
import pytest

from stormbo.envs import StormEnsembleEnv, SWMMEnv
from stormbo.objectives import SystemFlooding, VolumeExceedance
from stormbo.scenarios.problem import ENV_KEYS, KEYS, ProblemError, load_problem
from stormbo.scenarios.problem_rain import DESIGN_KEYS, STORM_KEYS
from stormbo.storms.ensemble import StormEnsemble
from stormbo.storms.hyetographs import scs_hyetograph

CREEK = (Path(__file__).parents[2] / "examples" / "creek.inp").as_posix()
HEAD = f'inp = "{CREEK}"\ncontrols = ["O1", "O2"]\n'
OBJECTIVE = '\n[[objective]]\nterm = "VolumeExceedance"\nlink = "W2"\nthreshold = 0.0\n' \
            '\n[[objective]]\nterm = "SystemFlooding"\n'
X = [0.4, 0.6]


def _load(tmp_path, text, **options):
    path = tmp_path / "problem.toml"
    path.write_text(HEAD + text + OBJECTIVE)
    return load_problem(path, max_workers=0, **options)


def _python(inp, **kwargs):
    return SWMMEnv(inp, ["O1", "O2"], VolumeExceedance("W2", 0.0) + SystemFlooding(), max_workers=0, **kwargs)


def test_a_design_storm_on_a_gage_is_the_storm_written_in_python(tmp_path):
    text = '\n[storm]\ndesign = { depth = 3.0, kind = "II", duration_hours = 2, step_minutes = 5 }\ngage = "RG1"\n' \
           'drain_hours = 6\n'
    with _load(tmp_path, text) as env:
        value, frame = env(X).item(), env.simulate(X)
        assert env.inp == CREEK and env.run_inp != CREEK  # the runs read a copy with the storm
    storm = StormEnsemble(scs_hyetograph(3.0, "II", 2.0, 5), 5)
    by_hand = storm.write_inp(CREEK, tmp_path / "by_hand.inp", 0, "RG1", 6.0)
    with _python(str(by_hand)) as env:
        assert env(X).item() == value  # the oracle: the same storm written by the library's own writer
    assert frame.index[-1] - frame.index[0] < dt.timedelta(hours=8.01)  # 2 h of rain, 6 h to drain
    with _load(tmp_path, "") as plain:
        assert plain(X).item() != value  # the file's own 2.5 in storm is another run


def test_an_event_csv_and_an_ensemble(tmp_path):
    (tmp_path / "event.csv").write_text("time,intensity\n0:10,1.0\n0:15,4.0\n0:20,2.0\n0:25,0.5\n")
    with _load(tmp_path, '\n[storm]\nevent = "event.csv"\n') as env:
        value = env(X).item()
    event = StormEnsemble(np.array([0.0, 0.0, 1.0, 4.0, 2.0, 0.5]), 5)  # minutes 0-10 dry
    with _python(str(event.write_inp(CREEK, tmp_path / "e.inp", 0, None, 12.0))) as env:
        assert env(X).item() == value
    ensemble = StormEnsemble(np.array([[1.0, 3.0, 1.0], [2.0, 5.0, 2.0]]), 10)
    ensemble.to_csv(tmp_path / "storms.csv")
    with _load(tmp_path, '\n[storm]\nensemble = "storms.csv"\nseed = 3\ndrain_hours = 4\n') as env:
        assert isinstance(env, StormEnsembleEnv) and env.n_storms == 2 and env.seed == 3
        assert env.drain_hours == 4.0
        under = env.evaluate_storms(np.array([X]))
    for k in range(2):
        with _python(str(ensemble.write_inp(CREEK, tmp_path / f"s{k}.inp", k, None, 4.0))) as env:
            assert env(X).item() == under[0, k]


def test_start_and_end_set_the_simulation_dates(tmp_path):
    text = 'start = "06/15/2024 00:30"\nend = "2024-06-15 09:00"\n'
    with _load(tmp_path, text) as env:
        frame = env.simulate(X)
    assert frame.index[0] < dt.datetime(2024, 6, 15, 0, 31) and frame.index[-1] <= dt.datetime(2024, 6, 15, 9)
    assert frame.index[-1] > dt.datetime(2024, 6, 15, 8, 59)
    with pytest.raises(ProblemError, match="key 'end': the end .* is not after the start"):
        _load(tmp_path, 'start = "06/15/2024 09:00"\nend = "06/15/2024 08:00"\n')
    with pytest.raises(ProblemError, match="key 'start': expected a date-time 'MM/DD/YYYY HH:MM"):
        _load(tmp_path, 'start = "tomorrow"\n')


@pytest.mark.parametrize("key, value, attribute, expected", [
    ("threads", "2", "run_inp", None), ("timeout", "30", "timeout", 30.0), ("units", '"SI"', "units", "SI"),
    ("continuity_threshold", "2.5", "continuity_threshold", 2.5), ("overridden", '"hold"', "overridden", "hold"),
])
def test_every_option_of_the_env_is_a_key(tmp_path, key, value, attribute, expected):
    options = {"max_workers": 1} if key == "timeout" else {}
    path = tmp_path / "problem.toml"
    path.write_text(HEAD + f"{key} = {value}\n" + OBJECTIVE)
    with load_problem(path, **options) as env:
        if key == "threads":
            assert "THREADS              2" in Path(env.run_inp).read_text()
        else:
            assert getattr(env, attribute) == expected


def test_control_step_goes_to_the_policy(tmp_path):
    text = 'control_step = 600\n\n[policy]\nname = "schedule"\nwindows = 2\n'
    with _load(tmp_path, text) as env:
        assert env.control_step == 600.0 and env.dim == 4 and not env.held


@pytest.mark.parametrize("text, table, key, message", [
    ("units = 3\n", None, "units", "expected a string"),
    ('units = "metric"\n', None, "units", "units must be one of US, SI"),
    ("timeout = -1\n", None, "timeout", "timeout must be a positive finite number"),
    ('\n[storm]\nrain = 1\n', "storm", "rain", "unknown key; a .storm. table has design, event"),
    ('\n[storm]\ngage = "RG1"\n', "storm", None, "give one of design, event, ensemble"),
    ('\n[storm]\ndesign = { depth = 2, kind = "V" }\n', "storm", "design", "unknown SCS type 'V'"),
    ('\n[storm]\ndesign = { depth = 2, peak = 1 }\n', "storm", "design", "unknown keys .'peak'."),
    ('\n[storm]\nevent = "none.csv"\n', "storm", "event", "no such file"),
    ('\n[storm]\ndesign = { depth = 2 }\ngage = "RG9"\n', "storm", "gage", "RG9"),
    ('\n[storm]\ndesign = { depth = 2 }\ndrain_hours = 0\n', "storm", "drain_hours", "hours > 0"),
])
def test_bad_keys_are_one_error_naming_the_table_and_the_key(tmp_path, text, table, key, message):
    with pytest.raises(ProblemError, match=message) as info:
        _load(tmp_path, text)
    assert (info.value.table, info.value.key) == (table, key)


def test_the_docs_table_of_keys_is_the_parsers():
    from stormbo.scenarios.problem import keys_markdown

    table = keys_markdown()
    for key in [*KEYS, *ENV_KEYS, *STORM_KEYS, *DESIGN_KEYS]:
        assert f"`{key}`" in table
    docs = (Path(__file__).parents[2] / "docs" / "problem-files.md").read_text()
    assert table in docs  # regenerate with: python -m stormbo.scenarios.problem > the table in docs/problem-files.md
