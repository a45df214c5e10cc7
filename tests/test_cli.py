import dataclasses
import inspect
import json
import re
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from torch.quasirandom import SobolEngine

from stormbo.cli import main
from stormbo.cli.runs import _recommendation
from stormbo.control import with_policy
from stormbo.optim import RandomSearch
from stormbo.scenarios import SCENARIOS, Theta
from tests.oracles import imports_torch, oracle

THETA_TOML = (Path(__file__).resolve().parents[1] / "examples" / "theta.toml").read_text()


def stormbo(*args, **kwargs):
    """``python -W default -m stormbo ARGS`` (every warning shown, as on a fresh clone with
    torch >= 2.14, whose FutureWarning shows by default)."""
    return subprocess.run([sys.executable, "-W", "default", "-m", "stormbo", *args], capture_output=True, text=True,
                          timeout=600, **kwargs)


@pytest.fixture(scope="module")
def uncontrolled_theta():
    """pystorms' own theta with both valves open (the network's own settings)."""
    return oracle("theta", [1.0, 1.0])


def test_scenarios_lists_controls_objectives_and_whole_descriptions():
    out = stormbo("scenarios")
    assert out.returncode == 0 and out.stderr == ""  # no third-party warning
    text = out.stdout
    for name in SCENARIOS:
        assert f"\n{name}: " in "\n" + text
    assert "controls (4): O1, O2, O3, O4" in text
    assert "controls (11): ISD001" in text
    assert "FlowExceedance(link='O1', threshold=4.0, weight=1.0)" in text
    descriptions = re.findall(r"^([\w-]+): (.*?)\n  controls", text, flags=re.S | re.M)
    assert [name for name, _ in descriptions] == list(SCENARIOS)
    for name, description in descriptions:
        assert all(len(line) <= 100 for line in description.splitlines())
        words = " ".join(description.split())
        assert words.endswith("."), (name, words)  # whole sentences
        assert words in " ".join(inspect.getdoc(SCENARIOS[name]).split())
    epsilon = dict(descriptions)["epsilon"]
    assert "the TSS load to the treatment plant kept below 1.075 kg/s." in " ".join(epsilon.split())


@pytest.mark.parametrize("problem", ["theta", "theta.toml"])
def test_simulate_compares_with_uncontrolled_and_plots(problem, tmp_path, uncontrolled_theta):
    (tmp_path / "theta.toml").write_text(THETA_TOML)
    png = tmp_path / "theta.png"
    out = stormbo("simulate", problem, "--actions", "0.4,0.6", "--plot", str(png), cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stderr == ""  # no third-party warning
    rows = {}
    for line in out.stdout.splitlines()[2:]:
        match = re.fullmatch(r"  (.+?)\s+(\S+)\s+(\S+)\s*([+-][0-9.]+%)?", line)
        if match and not line.startswith("  plot:"):
            rows[match[1]] = (float(match[2]), float(match[3]), match[4])
    controlled, uncontrolled, change = rows["performance (penalty; lower is better)"]
    assert controlled == pytest.approx(oracle("theta", [0.4, 0.6]), rel=1e-5)  # printed to 6 digits
    assert uncontrolled == pytest.approx(uncontrolled_theta, rel=1e-5)
    assert change == f"{100 * (controlled - uncontrolled) / uncontrolled:+.2f}%"
    assert {"peak flow 8 (cms)", "volume above 0.5 cms at 8 (m3)", "flooding at P1 (m3)",
            "volume above the thresholds (m3)"} <= set(rows)
    assert rows["volume above the thresholds (m3)"][:2] == rows["volume above 0.5 cms at 8 (m3)"][:2]  # one link
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 10_000


def test_simulate_rejects_bad_actions(capsys):
    assert main(["simulate", "theta", "--actions", "0.5,2"]) == 2
    assert "outside the bounds [0, 1] of control '2'" in capsys.readouterr().err
    assert main(["simulate", "theta", "--actions", "0.5"]) == 2
    assert "X has 1 columns but theta has 2 controls" in capsys.readouterr().err
    assert main(["simulate", "theta", "--actions", "0.5,a"]) == 2
    assert "--actions must be comma-separated numbers" in capsys.readouterr().err
    assert main(["simulate", "nope", "--actions", "0.5"]) == 2
    assert "unknown scenario 'nope'" in capsys.readouterr().err


def test_optimize_writes_its_files_resumes_and_extends(tmp_path, capsys, uncontrolled_theta):
    out = tmp_path / "run"
    args = ["optimize", "theta", "--optimizer", "ga", "--seed", "1", "--out", str(out)]
    assert main(args + ["--budget", "4"]) == 0
    text = capsys.readouterr().out
    history = pd.read_csv(out / "history.csv")
    assert len(history) == 4
    assert f"performance:    {history['y'].min():.6g} penalty (uncontrolled {uncontrolled_theta:.6g}," in text
    assert "4 simulations (4 run now, 0 read back" in text
    for name in ("history.csv", "result.json", "convergence.png", "evaluations.csv"):
        assert (out / name).stat().st_size > 0
    assert main(args + ["--budget", "4"]) == 1
    assert "already holds a run: resume it (resume=True; on the command line --resume)" in capsys.readouterr().err
    assert main(args + ["--budget", "6", "--resume"]) == 0  # a finished run continues to a larger budget
    assert "6 simulations (2 run now, 4 read back" in capsys.readouterr().out
    longer = pd.read_csv(out / "history.csv")
    assert len(longer) == 6
    assert longer.iloc[:4].drop(columns="seconds").equals(history.drop(columns="seconds"))
    assert len(pd.read_csv(out / "evaluations.csv")) == 6  # 6 simulations in all, none repeated


def test_composite_bo_from_the_command_line(tmp_path, capsys):
    assert main(["optimize", "theta", "--optimizer", "random", "--composite", "--out", str(tmp_path / "r")]) == 2
    assert "--[no-]composite applies to --optimizer bo only" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()  # refused before any simulation
    out = tmp_path / "composite"
    assert main(["optimize", "theta", "--budget", "7", "--out", str(out)]) == 0  # the default on a network
    assert json.loads((out / "run.json").read_text())["composite"] is True
    scalar = tmp_path / "scalar"
    assert main(["optimize", "theta", "--no-composite", "--budget", "6", "--out", str(scalar)]) == 0
    assert "composite" not in json.loads((scalar / "run.json").read_text())
    log = pd.read_csv(out / "evaluations.csv")
    terms = log.filter(like="term ")
    assert terms.shape == (7, 3)  # theta's FlowExceedance and two Flooding terms, each simulation's
    assert np.allclose(terms.sum(axis=1), log["y"], rtol=1e-12, atol=0)  # they add up to the performance


def test_n_init_is_for_bo_only(tmp_path, capsys):
    assert main(["optimize", "theta", "--optimizer", "ga", "--n-init", "3", "--out", str(tmp_path / "ga")]) == 2
    assert "--n-init applies to --optimizer bo / risk-bo / smac only, not ga" in capsys.readouterr().err
    assert not (tmp_path / "ga").exists()  # refused before any simulation
    assert main(["optimize", "theta", "--optimizer", "nope", "--out", str(tmp_path / "nope")]) == 2
    assert "optimizer must be one of bo, ga" in capsys.readouterr().err
    assert not (tmp_path / "nope").exists()
    out = tmp_path / "bo"
    assert main(["optimize", "theta", "--n-init", "2", "--budget", "4", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    history = pd.read_csv(out / "history.csv")
    assert f"performance:    {history['y'].min():.6g}" in text
    assert "one more simulation" not in text  # a deterministic objective: the best evaluated
    sobol = SobolEngine(2, scramble=True, seed=0).draw(3, dtype=torch.double).numpy()  # theta's bounds: [0, 1]
    X = history[["1", "2"]].to_numpy()  # theta's valves, by link id
    assert np.array_equal(X[:2], sobol[:2])  # the initial design: 2 Sobol points,
    assert not np.allclose(X[2], sobol[2])  # then BO's own (the default design, 3 points, would go on)


def test_the_recommendation_is_looked_up_before_it_is_simulated():
    with Theta(max_workers=0) as env:
        result = RandomSearch(env, budget=3, seed=0).run()
        worst = int(np.argmax(result.history["y"]))
        evaluated = dataclasses.replace(result, recommended_x=result.history[["1", "2"]].to_numpy()[worst])
        text = _recommendation(env, evaluated)
        assert text.endswith(f"-> {result.history['y'][worst]:.6g} (evaluation {worst + 1}, no further simulation)")
        new = dataclasses.replace(result, recommended_x=np.array([0.25, 0.75]))
        text = _recommendation(env, new)
        assert text.endswith(f"-> {oracle('theta', [0.25, 0.75]):.6g} (one more simulation, not in the budget)")
        assert _recommendation(env, result) is None  # the best evaluated: nothing more to say


def test_compare_end_to_end_with_progress_in_a_pipe(tmp_path):
    """`stormbo compare` in a pipe: plain progress lines while it runs (runs done and the
    best so far per optimizer), no third-party warning (from the workers either), the table."""
    out = tmp_path / "cmp"
    lines = []  # (stderr line, whether the command was still running when it arrived)
    with subprocess.Popen([sys.executable, "-W", "default", "-m", "stormbo", "compare", "theta", "--optimizers",
                           "random,ga", "--seeds", "2", "--budget", "4", "--workers", "1", "--out", str(out)],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as proc:

        def read():
            for line in proc.stderr:
                lines.append((line.rstrip("\n"), proc.poll() is None))

        reader = threading.Thread(target=read)
        reader.start()
        stdout = proc.stdout.read()
        assert proc.wait(timeout=600) == 0
        reader.join()
    pattern = r"theta runs: (\d)/4 \(\d+%\)((?:, (?:random|ga) [0-9.]+)+), \d+ s"
    assert lines and all(re.fullmatch(pattern, line) for line, _ in lines), lines
    assert lines[0][1]  # the first progress line came while the runs were going on
    assert re.fullmatch(pattern, lines[-1][0])[1] == "4"
    evaluations = pd.read_csv(out / "evaluations.csv.gz")
    assert len(evaluations) == 2 * 2 * 4
    best = evaluations.groupby(["optimizer", "seed"])["y"].min()
    shown = dict(part.split(" ") for part in re.fullmatch(pattern, lines[-1][0])[2][2:].split(", "))
    assert {o: float(v) for o, v in shown.items()} == {
        o: pytest.approx(best[o].min(), rel=1e-5) for o in ("random", "ga")}
    for optimizer in ("random", "ga"):
        row = next(line for line in stdout.splitlines() if line.startswith(f"| {optimizer} |"))
        assert row.split("|")[2:4] == [" 2 ", f" {best[optimizer].mean():.6g} "]
    assert "4 runs simulated, 0 read back from" in stdout


def test_optimize_a_problem_file(tmp_path, capsys):
    (tmp_path / "theta.toml").write_text(THETA_TOML)
    out = tmp_path / "run"
    assert main(["optimize", str(tmp_path / "theta.toml"), "--optimizer", "random", "--budget", "3", "--seed", "2",
                 "--out", str(out)]) == 0
    assert capsys.readouterr().out.startswith("theta-file, random, seed 2, 3 simulations")
    with Theta(max_workers=0) as env:  # the file describes theta: the same run on the scenario
        fresh = RandomSearch(env, budget=3, seed=2).run().history
    assert pd.read_csv(out / "history.csv").drop(columns="seconds").equals(fresh.drop(columns="seconds"))


def test_scenarios_lists_the_policies(capsys):
    from stormbo.control import POLICIES

    assert main(["scenarios"]) == 0
    text = capsys.readouterr().out
    listed = text.split("\npolicies (")[1]
    for name in POLICIES:
        assert f"\n  {name}: " in listed


def test_simulate_and_optimize_under_a_policy(tmp_path, uncontrolled_theta):
    png = tmp_path / "schedule.png"
    out = stormbo("simulate", "theta", "--policy", "schedule", "--params", "1,1,1,1", "--plot", str(png))
    assert out.returncode == 0 and out.stderr == "", out.stderr
    assert out.stdout.startswith("theta under Schedule: 1 window 1=1, 2 window 1=1, 1 window 2=1, 2 window 2=1 vs "
                                 "uncontrolled")
    row = next(line for line in out.stdout.splitlines() if line.startswith("  performance")).split()
    # both valves open in both windows: pystorms' theta with its valves open
    assert float(row[-3]) == pytest.approx(uncontrolled_theta, rel=1e-5)
    assert png.read_bytes()[:4] == b"\x89PNG"
    run = tmp_path / "run"
    out = stormbo("optimize", "theta", "--policy", "depth-rule", "--optimizer", "random", "--budget", "2",
                  "--out", str(run))
    assert out.returncode == 0 and "Warning" not in out.stderr, out.stderr  # stderr: progress lines only
    assert out.stdout.startswith("theta under DepthRule, random, seed 0, 2 simulations")
    history = pd.read_csv(run / "history.csv")
    assert list(history.columns[3:9]) == [f"{v} {p}" for v in "12" for p in ("below", "above", "depth")]  # 3 a valve


def test_bad_policy_input_is_refused_before_any_simulation(tmp_path, capsys):
    assert main(["simulate", "theta", "--policy", "nope", "--params", "0.5"]) == 2
    assert "unknown policy 'nope'; one of static, schedule" in capsys.readouterr().err
    assert main(["simulate", "theta", "--policy", "schedule", "--actions", "0.5,0.5"]) == 2
    assert "--actions does not apply to theta under Schedule: give --params (the 4 parameters of Schedule)" in \
        capsys.readouterr().err
    assert main(["simulate", "theta", "--actions", "0.5,0.5", "--params", "0.5"]) == 2
    assert "--params does not apply to theta: give --actions" in capsys.readouterr().err
    assert main(["simulate", "theta", "--policy", "constant-flow", "--params", "0.5,0.5"]) == 2
    assert "link '1' is an orifice; this controller sets weirs" in capsys.readouterr().err
    assert main(["optimize", "theta", "--policy", "nope", "--out", str(tmp_path / "nope")]) == 2
    assert "unknown policy 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "nope").exists()


def test_simulate_epsilon_under_equal_filling_plots_the_settings(tmp_path, epsilon):
    png = tmp_path / "p.png"
    params = ",".join(["0.5"] * 11 + ["0.8", "0.2"])
    out = stormbo("simulate", "epsilon", "--policy", "equal-filling", "--params", params, "--plot", str(png))
    assert out.returncode == 0 and out.stderr == "", out.stderr
    assert out.stdout.startswith("epsilon under EqualFilling: ISD001 head=0.5")
    row = next(line for line in out.stdout.splitlines() if line.startswith("  performance")).split()
    with with_policy(epsilon, "equal-filling") as env:  # printed to 6 digits
        assert float(row[-3]) == pytest.approx(env([[0.5] * 11 + [0.8, 0.2]]).item(), rel=1e-5)
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 30_000


def test_optimize_risk_bo_on_a_storm_ensemble(tmp_path, capsys):
    run = tmp_path / "risk"
    out = stormbo("optimize", "uncertain-theta", "--optimizer", "risk-bo", "--risk", "cvar", "--alpha", "0.9",
                  "--n-verify", "2", "--budget", "7", "--workers", "1", "--out", str(run))
    assert out.returncode == 0 and "Warning" not in out.stderr, out.stderr  # stderr: progress lines only
    assert out.stdout.startswith("uncertain-theta, risk-bo, seed 0, 7 simulations")
    result = json.loads((run / "result.json").read_text())
    settings = json.loads((run / "run.json").read_text())
    assert (settings["risk"], settings["alpha"], settings["n_verify"]) == ("cvar", 0.9, 2)
    assert ("lowest predicted cvar among the verified decisions (simulated under at least two storms)): "
            f"predicted cvar {result['risk']:.6g}") in out.stdout
    history = pd.read_csv(run / "history.csv")
    assert len(history) == 7 and history["storm"].between(0, 19).all()
    last = history["1"]  # the valve, by its link id
    assert set(last.iloc[5:]) <= set(last.iloc[:5])  # the last 2 simulate an evaluated decision again
    x = result["recommended_x"][0]
    assert x in set(history["1"])  # an evaluated decision
    assert main(["optimize", "uncertain-theta", "--optimizer", "bo", "--alpha", "0.9", "--out", str(tmp_path / "b")]) == 2
    assert "--alpha applies to --optimizer risk-bo only, not bo" in capsys.readouterr().err
    assert main(["optimize", "theta", "--optimizer", "risk-bo", "--out", str(tmp_path / "t")]) == 2
    assert "risk-bo needs an env with a storm ensemble" in capsys.readouterr().err
    assert not (tmp_path / "b").exists() and not (tmp_path / "t").exists()


class Echo(RandomSearch):
    """An optimizer of every option type, registered for the test: it keeps what it was given."""

    name = "echo"
    given = {}

    def __init__(self, objective, budget=30, seed=0, level: int = 1, ratio: float | None = None, label: str = "a",
                 flag: bool = True, table: dict | None = None, **kwargs):
        """Random search.

        Args:
            level: How deep. Not read.
            ratio: A share (0.5: half).
            label: A name, 100% free.
            flag: Whether to.
            table: Not an option (a dict).
        """
        super().__init__(objective, budget, seed, **kwargs)
        Echo.given = {"level": level, "ratio": ratio, "label": label, "flag": flag}


def test_the_options_of_an_optimizer_are_its_signatures(tmp_path, capsys, monkeypatch):
    from stormbo.optim.registry import OPTIMIZERS, LazyFactory

    monkeypatch.setitem(OPTIMIZERS, "echo", LazyFactory("tests.test_cli", "Echo"))
    with pytest.raises(SystemExit) as done:
        main(["optimize", "theta", "--optimizer", "echo", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert done.value.code == 0
    for line in ["--level INT How deep (default 1).", "--ratio FLOAT A share (0.5: half).",
                 "--label STR A name, 100% free (default a).", "--flag, --no-flag Whether to (default True)."]:
        assert line in text
    assert "--table" not in text
    out = tmp_path / "echo"
    assert main(["optimize", "theta", "--optimizer", "echo", "--budget", "2", "--level", "3", "--ratio", "0.25",
                 "--label", "b", "--no-flag", "--out", str(out)]) == 0
    assert Echo.given == {"level": 3, "ratio": 0.25, "label": "b", "flag": False}
    assert main(["optimize", "theta", "--optimizer", "echo", "--budget", "2", "--out", str(tmp_path / "d")]) == 0
    assert Echo.given == {"level": 1, "ratio": None, "label": "a", "flag": True}  # none given: the signature's
    capsys.readouterr()
    assert main(["optimize", "theta", "--optimizer", "echo", "--table", "1", "--out", str(tmp_path / "t")]) == 2
    assert "unrecognized arguments: --table 1" in capsys.readouterr().err


def test_compare_gives_each_option_to_the_optimizers_that_take_it():
    from stormbo.cli.parser import _parse

    args = _parse(["compare", "theta", "--optimizers", "bo,smac,random", "--n-init", "3", "--no-composite",
                   "--out", "x"])
    assert args.options == {"bo": {"n_init": 3, "composite": False}, "smac": {"n_init": 3}, "random": {}}
    with pytest.raises(ValueError, match="--alpha applies to --optimizer risk-bo only, not ga, random"):
        _parse(["compare", "theta", "--optimizers", "ga,random", "--alpha", "0.5", "--out", "x"])


def test_a_bad_budget_or_seed_is_refused_before_torch_is_imported():
    for bad, message in [(["--budget", "0"], "--budget must be a positive integer, got 0"),
                         (["--seed", "-1"], "--seed must be a non-negative integer, got -1"),
                         (["--optimizer", "nope"], "optimizer must be one of bo, ga")]:
        code = (f"from stormbo.cli import main\nimport contextlib, io\nerr = io.StringIO()\n"
                f"with contextlib.redirect_stderr(err):\n    assert main({['optimize', 'theta', '--out', 'x'] + bad!r}) == 2\n"
                f"assert {message!r} in err.getvalue(), err.getvalue()")
        assert not imports_torch(code)
    assert not imports_torch("from stormbo.cli import main\nassert main(['compare', 'theta', '--seeds', '0', '--out', 'x']) == 2")


CREEK_WEIRS = """inp = "{inp}"
controls = ["O1", "O2", "W1"]
[[objective]]
term = "VolumeExceedance"
link = "W2"
threshold = 0.0
"""


def test_check_export_and_the_flag_of_flooding_outside_the_objective(tmp_path):
    from tests.envs.test_decision import _objective_alone

    root = Path(__file__).parents[1]
    problem = tmp_path / "weirs.toml"  # counts only W2's overflow: the trunk's flooding is outside it
    problem.write_text(CREEK_WEIRS.format(inp=(root / "examples" / "creek.inp").as_posix()))
    out = stormbo("check", str(problem))
    assert out.returncode == 0 and out.stderr == "", out.stderr
    assert "check: W1 changes nothing" in out.stdout and "check: O1" not in out.stdout
    out = stormbo("simulate", str(problem), "--actions", "1,1,1")
    assert out.returncode == 0 and out.stderr == "", out.stderr
    assert "the performance in ft3" in out.stdout
    assert re.search(r"flagged: flooding outside the objective \(controlled\): J5 [0-9.e+]+ ft3", out.stdout)
    si = stormbo("simulate", str(problem), "--actions", "1,1,1", "--units", "SI").stdout
    ft3 = float(re.search(r"flooding, all nodes \(ft3\)\s+(\S+)", out.stdout)[1])
    assert float(re.search(r"flooding, all nodes \(m3\)\s+(\S+)", si)[1]) == pytest.approx(ft3 * 0.02832, rel=1e-5)
    run = tmp_path / "run"
    out = stormbo("optimize", str(root / "examples" / "creek.toml"), "--optimizer", "random", "--budget", "3",
                  "--out", str(run))
    assert out.returncode == 0, out.stderr
    result = json.loads((run / "result.json").read_text())
    assert set(result["best"]) == {"O1", "O2"} and list(pd.read_csv(run / "history.csv").columns[3:5]) == ["O1", "O2"]
    assert result["units"] == {"y": "ft3", "flooding_outside": "ft3"} and result["flooding_outside"]["unit"] == "ft3"
    assert f"performance:    {result['best_y']:.6g} ft3" in out.stdout
    exported = tmp_path / "decided.inp"
    out = stormbo("export", str(root / "examples" / "creek.toml"), "--from", str(run), "--out", str(exported))
    assert out.returncode == 0 and out.stderr == "", out.stderr
    assert _objective_alone(str(exported)) == pytest.approx(result["best_y"], rel=1e-9)  # SWMM alone
    out = stormbo("export", str(root / "examples" / "creek.toml"), "--actions", "0.5", "--out", str(exported))
    assert out.returncode == 2 and "X has 1 columns but creek has 2 controls" in out.stderr


def test_compare_takes_held_out_seeds_by_range():
    from stormbo.cli.parser import _parse, seeds

    args = _parse(["compare", "theta", "--optimizers", "random", "--seeds", "1000-1002,1010", "--out", "x"])
    assert seeds(args.seeds) == [1000, 1001, 1002, 1010]
    assert seeds("3") == [0, 1, 2]  # a count: seeds 0 .. N-1, as before
    for bad in ("0", "5-3", "1,1", "a"):
        with pytest.raises(ValueError, match="--seeds"):
            seeds(bad)


def test_optimize_on_an_embedded_dask_cluster(tmp_path, capsys):
    base = ["optimize", "theta", "--budget", "7", "--q", "2", "--num-restarts", "2", "--raw-samples", "32"]
    assert main(base + ["--scheduler", "local", "--workers", "2", "--out", str(tmp_path / "dask")]) == 0
    assert main(base + ["--workers", "2", "--out", str(tmp_path / "own")]) == 0
    on_dask, own = (pd.read_csv(tmp_path / name / "history.csv").drop(columns="seconds") for name in ("dask", "own"))
    assert len(on_dask) == 7 and on_dask.equals(own)
    assert "warning" not in capsys.readouterr().err.lower()
