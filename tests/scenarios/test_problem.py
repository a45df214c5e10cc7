import shutil
from pathlib import Path

import numpy as np
import pytest

from stormbo import objectives
from stormbo.engine.inp import resolve_inp
from stormbo.envs import SWMMEnv
from stormbo.objectives import FinalDepth, Flooding, FlowExceedance, LoadingExceedance, Term
from stormbo.scenarios import ProblemError, Theta, load_problem, make_env
from stormbo.scenarios.problem import problem_terms

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

#: theta's objective (pystorms' theta), written as a problem file on a copy of its network.
THETA_TOML = """\
inp = "networks/theta.inp"
controls = ["1", "2"]

[[objective]]
term = "FlowExceedance"
link = "8"
threshold = 0.5
weight = 10

[[objective]]
term = "Flooding"
node = "P1"
weight = 0.0
penalty = 1e6

[[objective]]
term = "Flooding"
node = "P2"
weight = 0.0
penalty = 1e6
"""


@pytest.fixture
def problem(tmp_path):
    (tmp_path / "networks").mkdir()
    shutil.copy(resolve_inp("pystorms:theta"), tmp_path / "networks" / "theta.inp")

    def write(text=THETA_TOML, name="problem.toml"):
        path = tmp_path / name
        path.write_text(text)
        return path

    return write


def test_a_problem_file_is_the_env_built_in_python(problem, tmp_path):
    path = problem()
    env = load_problem(path, max_workers=0)
    assert env.inp == str(tmp_path / "networks" / "theta.inp")  # relative to the file, made absolute
    assert env.controls == ("1", "2") and env.fixed == {} and env.name == "problem"
    X = np.vstack([np.random.default_rng(21).random((2, 2)), [0.0, 0.0]])
    with Theta(max_workers=0) as theta:
        assert repr(env.objective) == repr(theta.objective)
        assert np.array_equal(env.values(X), theta.values(X))  # bit for bit
    assert env.values(X)[-1] >= 1e6  # the closed valves flood: the penalty terms are there
    same = make_env(str(path), max_workers=0)  # the CLI's door
    assert isinstance(same, SWMMEnv) and repr(same.objective) == repr(env.objective)


def test_optional_keys_and_pystorms_networks(problem):
    text = THETA_TOML.replace('inp = "networks/theta.inp"', 'inp = "pystorms:theta"\nname = "mine"')
    text = text.replace('controls = ["1", "2"]', 'controls = ["1"]\nfixed = { 2 = 1 }')
    env = load_problem(problem(text), max_workers=0)
    assert env.inp == "pystorms:theta" and env.name == "mine"
    assert env.controls == ("1",) and env.fixed == {"2": 1.0}
    python = SWMMEnv("pystorms:theta", ["1"], env.objective, fixed={"2": 1.0}, max_workers=0)
    assert np.array_equal(env.values([[0.3], [0.8]]), python.values([[0.3], [0.8]]))
    assert load_problem(problem(text), name="other", max_workers=0).name == "other"


def test_the_example_is_alpha_with_its_cso_weirs_and_the_plant():
    env = load_problem(EXAMPLES / "alpha.toml", max_workers=0)
    python = SWMMEnv("pystorms:alpha", [f"Or{i}" for i in range(1, 6)],
                     sum(FlowExceedance(f"W{i}", 0.0) for i in range(1, 6)) + FlowExceedance("I5", 6.0, weight=10.0))
    assert env.inp == "pystorms:alpha" and env.controls == python.controls
    assert repr(env.objective) == repr(python.objective)
    # each weir and the orifice it competes with leave the same regulator
    for i in range(1, 6):
        assert env.network.link_nodes[f"W{i}"][0] == env.network.link_nodes[f"Or{i}"][0] == f"R{i}"
    assert env.network.link_nodes["I5"][1] == "JIout"  # the interceptor's end: the plant


def test_terms_of_a_problem_file_are_the_public_terms_with_scalar_arguments():
    terms = problem_terms()
    assert {"FlowExceedance": FlowExceedance, "Flooding": Flooding, "FinalDepth": FinalDepth,
            "LoadingExceedance": LoadingExceedance}.items() <= terms.items()
    assert "Exp" not in terms and "PerInflow" not in terms  # they wrap terms: Python only
    for name, cls in terms.items():
        assert getattr(objectives, name) is cls and issubclass(cls, Term) and not name.startswith("_")


def _edit(old, new):
    assert old in THETA_TOML
    return THETA_TOML.replace(old, new, 1)


FLOW = 'term = "FlowExceedance"\nlink = "8"\nthreshold = 0.5\nweight = 10'


@pytest.mark.parametrize("text, table, key, message", [
    (_edit('term = "Flooding"', 'term = "Flood"'), "objective[2]", "term", "unknown term 'Flood'; one of "
     ".*Flooding, FlowChange, FlowExceedance"),
    (_edit('term = "Flooding"', 'term = "Exp"'), "objective[2]", "term", "unknown term 'Exp'.*build those in Python"),
    (_edit('term = "Flooding"\n', ''), "objective[2]", "term", "missing: the term's name"),
    (_edit('controls = ["1", "2"]\n', ''), None, "controls", "missing: a list of link ids"),
    (_edit('inp = "networks/theta.inp"\n', ''), None, "inp", "missing"),
    (_edit("[[objective]]", "control = 1\n[[objective]]"), None, "control", "unknown key; a problem file has inp"),
    (_edit("threshold = 0.5\n", ""), "objective[1]", "threshold", "missing: FlowExceedance needs a number"),
    (_edit("threshold = 0.5", "treshold = 0.5"), "objective[1]", "treshold",
     "unknown argument of FlowExceedance; it takes link, threshold, weight"),
    (_edit("threshold = 0.5", 'threshold = "0.5"'), "objective[1]", "threshold", "expected a number, got '0.5'"),
    (_edit("weight = 10", "weight = true"), "objective[1]", "weight", "expected a number, got True"),
    (_edit("weight = 10", "weight = nan"), "objective[1]", "weight", "expected a number, got nan"),
    (_edit('link = "8"', "link = 8"), "objective[1]", "link", "expected a string, got 8"),
    (_edit('controls = ["1", "2"]', 'controls = "1"'), None, "controls", "expected a non-empty list"),
    (_edit('controls = ["1", "2"]', 'controls = ["1", "1"]'), None, "controls", "repeated links"),
    (_edit('controls = ["1", "2"]', 'controls = ["1", "X9"]'), None, "controls", "unknown link 'X9': not in theta.inp"),
    (_edit('controls = ["1", "2"]', 'controls = ["8"]'), None, "controls", "link '8' is a conduit"),
    (_edit('inp = "networks/theta.inp"', 'inp = "networks/nope.inp"'), None, "inp", "SWMM input file not found"),
    (_edit('inp = "networks/theta.inp"', "inp = 3"), None, "inp", "expected a path"),
    (_edit('link = "8"', 'link = "C0"'), "objective[1]", "link", "unknown link 'C0': not in theta.inp"),
    (_edit('node = "P2"', 'node = "P9"'), "objective[3]", "node", "unknown node 'P9'"),
    (_edit('node = "P2"', 'node = "P3"'), "objective[3]", "node",
     r"unknown node 'P3': not in theta.inp; did you mean 'PJ3' or 'P2' or 'P1'\?"),  # theta.inp's closest ids
    (_edit("weight = 10", "weight = -10"), "objective[1]", "weight",
     "weight must be >= 0, got -10.0: the objective is minimised, so a negative one would reward"),
    (_edit("threshold = 0.5", "threshold = -0.5"), "objective[1]", "threshold", "threshold must be >= 0"),
    (_edit(FLOW, 'term = "LoadingExceedance"\nnode = "P1"\nlink = "8"\npollutant = "TSS"\nthreshold = 1.0'),
     "objective[1]", "pollutant", "unknown pollutant 'TSS'"),
    (_edit("[[objective]]", "fixed = { Z = 1.0 }\n[[objective]]"), "fixed", "Z", "unknown link 'Z'"),
    (_edit('controls = ["1", "2"]', 'controls = ["1"]\nfixed = { 2 = "open" }'), "fixed", "2",
     "expected a finite setting >= 0"),
    (_edit('controls = ["1", "2"]', 'controls = ["1", "2"]\nfixed = { 2 = 1.0 }'), "fixed", "2", "also in controls"),
    (_edit('controls = ["1", "2"]', 'controls = ["1", "2"]\nname = 7'), None, "name", "expected a string"),
    (THETA_TOML.split("[[objective]]")[0] + "objective = []\n", None, "objective", "one or more"),
    (_edit("threshold = 0.5", "threshold = "), None, None, "not valid TOML"),
])
def test_a_bad_file_is_one_error_naming_the_file_the_table_and_the_key(problem, text, table, key, message):
    path = problem(text, name="bad.toml")
    with pytest.raises(ProblemError, match=message) as info:
        load_problem(path)
    error = info.value
    assert isinstance(error, ValueError)
    assert str(error).startswith(f"{path}: ")
    assert (error.table, error.key) == (table, key)
    if table is not None:
        assert f"{table}, " in str(error) or f"{table}:" in str(error)
    if key is not None:
        assert f"key {key!r}" in str(error)


def test_a_missing_problem_file_is_named(tmp_path):
    with pytest.raises(ProblemError, match="nope.toml: no such problem file"):
        load_problem(tmp_path / "nope.toml")
    with pytest.raises(ProblemError, match="nope.toml: no such problem file"):
        make_env(str(tmp_path / "nope.toml"))


def test_a_policy_table_sets_the_controls_by_a_policy(problem):
    from stormbo.control import DepthRule, Schedule

    env = load_problem(problem(THETA_TOML + '\n[policy]\nname = "schedule"\nwindows = 3\n'), max_workers=0)
    assert isinstance(env.policy, Schedule) and env.policy.windows == 3 and env.dim == 6
    rule = load_problem(problem(THETA_TOML + '\n[policy]\nname = "depth-rule"\n'), max_workers=0).policy
    assert isinstance(rule, DepthRule) and rule.sensors == ("P1", "P2")  # the nodes upstream of links 1, 2
    x = np.array([0.3, 0.7, 0.3, 0.7, 0.3, 0.7])  # the same settings in every window: held settings
    with env, Theta(max_workers=0) as theta:
        assert env(x[None]).item() == pytest.approx(theta(np.array([[0.3, 0.7]])).item(), rel=1e-9)


@pytest.mark.parametrize("table, key, message", [
    ('windows = 3', "name", "missing: the policy's name, one of static, schedule"),
    ('name = "nope"', "name", "unknown policy 'nope'"),
    ('name = "schedule"\nwindow = 3', "window", "unknown option 'window'; it takes windows"),
    ('name = "constant-flow"', None, "link '1' is an orifice; this controller sets weirs"),
])
def test_a_bad_policy_table_names_the_key(problem, table, key, message):
    with pytest.raises(ProblemError, match=message) as info:
        load_problem(problem(THETA_TOML + f"\n[policy]\n{table}\n"))
    assert (info.value.table, info.value.key) == ("policy", key)
