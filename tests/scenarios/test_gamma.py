import numpy as np
import pytest

from stormbo.scenarios import Gamma, GammaPystorms
from tests.oracles import cut, objective_targets, oracle, pystorms_config, pystorms_targets


@pytest.fixture(scope="module")
def gamma():
    with Gamma() as env:
        yield env


def test_gamma_is_the_papers_scenario(gamma):
    valves = pystorms_config("gamma")["action_space"]  # O1..O11, upstream of basins 1..11
    assert list(gamma.controls) == valves[:4]  # the paper controls the 4 most downstream ones
    assert gamma.fixed == {v: 1.0 for v in valves[4:]}  # and leaves the others open
    basins = {gamma.network.link_nodes[v][0] for v in gamma.controls}
    assert objective_targets(gamma) == {t for t in pystorms_targets("gamma") if t[0] in basins | set(gamma.controls)}
    assert [r.id for r in gamma.record if r.quantity == "depth"] == ["1", "2", "3", "4"]


def test_gamma_pystorms_controls_and_reads_what_pystorms_gamma_does():
    env = GammaPystorms()
    assert list(env.controls) == pystorms_config("gamma")["action_space"]
    assert objective_targets(env) == pystorms_targets("gamma")


def test_gamma_equals_the_papers_code_over_its_first_12_hours(gamma, tmp_path):
    X = np.vstack([np.random.default_rng(11).random((1, 4)), [0.34, 1.0, 0.21, 0.2]])
    short = cut(gamma, 12, tmp_path)  # the storm's 6 hours and 6 of draining
    ours = short.values(X).tolist()
    assert min(ours) > 1e3  # the basins are still full at the cut: their final depths count
    for x, value in zip(X, ours):
        assert value == pytest.approx(oracle("gamma4", x, short.run_inp), rel=1e-9, abs=0.0)


def test_gamma_pystorms_equals_pystorms_gamma_over_its_first_12_hours(tmp_path):
    x = np.random.default_rng(12).random(11)
    short = cut(GammaPystorms(), 12, tmp_path)
    assert short.values(x)[0] == pytest.approx(oracle("gamma", x, short.run_inp), rel=1e-9, abs=0.0)


def test_gamma_equals_the_papers_code_on_pystorms_loop(gamma, pystorms_oracle):
    X = np.vstack([np.random.default_rng(11).random((2, 4)), [0.34, 1.0, 0.21, 0.2], np.ones(4)])
    ours = gamma(X).squeeze(-1).tolist()
    for x, value in zip(X, ours):
        reference = pystorms_oracle("gamma4", x)
        assert value == pytest.approx(reference, rel=1e-9, abs=0.0)
    assert ours[-1] > 10 * ours[-2]  # the paper's decision beats the uncontrolled network


def test_gamma_pystorms_equals_pystorms_gamma(pystorms_oracle):
    x = np.random.default_rng(12).random(11)
    with GammaPystorms() as env:
        assert env(x).item() == pytest.approx(pystorms_oracle("gamma", x), rel=1e-9, abs=0.0)
