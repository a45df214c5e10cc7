import json
import math
import shutil

import numpy as np
import pytest
import torch
from botorch.sampling import SobolQMCNormalSampler

from stormbo.acquisition.risk import quiet_jitter
from stormbo.optim import make_optimizer
from stormbo.optim.risk_bo import RiskAwareBO, RiskResult, storm_features
from stormbo.scenarios import Theta, UncertainTheta
from stormbo.storms import StormEnsemble
from tests.acquisition.test_risk import numpy_cvar
from tests.optim.conftest import same_history

BUDGET = 8


@pytest.fixture(scope="module")
def env():
    with UncertainTheta(n_storms=5, seed=1, max_workers=1) as e:
        yield e


@pytest.fixture(scope="module")
def run(env, tmp_path_factory):
    out = tmp_path_factory.mktemp("risk") / "run"
    optimizer = RiskAwareBO(env, BUDGET, 0, risk="cvar", alpha=0.8, n_init=5, raw_samples=64, num_restarts=2,
                            mc_samples=64, out=out, progress=False)
    return optimizer, optimizer.run(), out


def test_budget_counts_simulations_and_the_history_names_each_storm(env, run):
    optimizer, result, _ = run
    assert isinstance(result, RiskResult) and optimizer.last_evaluations.n_simulated == BUDGET
    history = result.history
    assert len(history) == BUDGET and list(history.columns[:5]) == ["evaluation", "y", "best_so_far", "1", "storm"]
    assert history["storm"].dtype == np.int64 and history["storm"].between(0, 4).all()
    # each row is the simulation of its (decision, storm) pair: simulated again, independently
    again = env.storm_values(history[["1"]].to_numpy(), history["storm"].to_numpy())
    assert np.array_equal(again, history["y"].to_numpy())
    assert result.recommended_x.shape == (1,) and result.recommended_x[0] in set(history["1"])
    assert 1.0 - 0.05 <= result.risk <= math.e**2 + 0.05
    assert result.info["features"] == ["depth"]  # SCS Type II storms: the peak is proportional to the depth


def test_predicted_risk_is_the_risk_measure_of_the_models_samples(run):
    optimizer, _, _ = run
    X, y = optimizer.last_evaluations.X, optimizer.last_evaluations.y
    model = optimizer.fit(X, y, seed=5)
    decisions = np.array([[0.1], [0.5]])
    ours = optimizer.predicted_risk(model, decisions, seed=11)
    with quiet_jitter():  # as the library samples: near-identical storms may need jitter on some CPUs
        posterior = model.posterior(torch.as_tensor(decisions).unsqueeze(-2))
        samples = SobolQMCNormalSampler(torch.Size([optimizer.mc_samples]), seed=11)(posterior).detach().numpy()
    # mc x 2 x n_storms x 1 of -log1p(y): back to y, CVaR_0.8 over the 5 storms in numpy
    y_samples = np.expm1(-samples[..., 0])
    assert y_samples.shape == (optimizer.mc_samples, 2, 5)
    oracle = [np.mean([numpy_cvar(s, 0.8) for s in y_samples[:, i]]) for i in range(2)]
    assert ours == pytest.approx(oracle, rel=1e-9)


def test_resume_replays_every_decision_and_storm_bit_for_bit(env, run, tmp_path):
    _, result, out = run
    killed = tmp_path / "killed"
    killed.mkdir()
    shutil.copy(out / "run.json", killed / "run.json")
    lines = (out / "evaluations.csv").read_text().splitlines(keepends=True)
    (killed / "evaluations.csv").write_text("".join(lines[:7]) + lines[7][:9])  # 6 done, the 7th cut by the kill
    optimizer = RiskAwareBO(env, BUDGET, 0, risk="cvar", alpha=0.8, n_init=5, raw_samples=64, num_restarts=2,
                            mc_samples=64, out=killed, resume=True, progress=False)
    resumed = optimizer.run()
    assert optimizer.last_evaluations.n_simulated == BUDGET - 6
    assert same_history(resumed.history, result.history)
    assert np.array_equal(resumed.recommended_x, result.recommended_x) and resumed.risk == result.risk
    saved = json.loads((killed / "result.json").read_text())
    assert saved["risk"] == result.risk and saved["optimizer"] == "risk-bo"


def test_q_decisions_an_iteration_each_under_its_storm(env, tmp_path):
    options = dict(risk="cvar", alpha=0.8, n_init=5, raw_samples=64, num_restarts=2, mc_samples=64, progress=False)
    options["n_verify"] = 0  # the search only (the verification phase: the next test)
    optimizer = RiskAwareBO(env, 11, 0, q=3, out=tmp_path / "q3", **options)
    result = optimizer.run()
    history = result.history
    assert len(history) == 11 and result.info["iterations"] == 2  # the 5-point design, then 3 + 3
    design = RiskAwareBO(env, 5, 0, **options).run().history  # the design does not depend on q
    assert np.array_equal(history[["1", "storm"]].to_numpy()[:5], design[["1", "storm"]].to_numpy())
    for batch in (history.iloc[5:8], history.iloc[8:11]):
        assert not batch.duplicated(["1", "storm"]).any()  # a pair twice in a batch would teach nothing
        assert batch["storm"].between(0, 4).all()
    again = env.storm_values(history[["1"]].to_numpy(), history["storm"].to_numpy())
    assert np.array_equal(again, history["y"].to_numpy())
    assert json.loads((tmp_path / "q3" / "run.json").read_text())["q"] == 3
    resumed = RiskAwareBO(env, 11, 0, q=3, out=tmp_path / "q3", resume=True, **options)
    assert same_history(resumed.run().history, history) and resumed.last_evaluations.n_simulated == 0
    with pytest.raises(ValueError, match="q must be a positive integer"):
        RiskAwareBO(env, 11, 0, q=0)


def test_the_last_simulations_verify_the_incumbent_under_new_storms(env, tmp_path):
    options = dict(risk="cvar", alpha=0.6, n_init=5, raw_samples=64, num_restarts=2, mc_samples=64, progress=False)
    optimizer = RiskAwareBO(env, 9, 0, n_verify=3, out=tmp_path / "v", **options)
    result = optimizer.run()
    X, y = optimizer.last_evaluations.X, optimizer.last_evaluations.y
    pairs = [tuple(row) for row in X]
    assert len(set(pairs)) == len(pairs)  # no (decision, storm) pair simulated twice
    # the first verification: the incumbent of the model of the first 6 simulations, an evaluated decision
    model = optimizer.fit(X[:6], y[:6], optimizer._seed(1))  # iteration 0 searched
    decisions = np.unique(X[:6, :1], axis=0)
    incumbent = decisions[np.argmin(optimizer.predicted_risk(model, decisions, optimizer._seed(1)))]
    assert X[6, 0] == incumbent[0]
    for i in range(6, 9):  # each verification row: an earlier decision under a storm new to it
        assert X[i, 0] in X[:6, 0]
    history = result.history
    times = (history["1"] == result.recommended_x[0]).sum()
    assert times >= 2 and result.info["recommendation"]["storms_simulated"] == times
    assert "verified" in result.info["recommendation"]["rule"]
    assert json.loads((tmp_path / "v" / "run.json").read_text())["n_verify"] == 3
    # the default: a tenth of the budget; a run extended to a larger budget verifies at each end
    short = RiskAwareBO(env, 10, 0, out=tmp_path / "e", **options)
    first = short.run().history
    assert short.n_verify(10) == 1 and first["1"].iloc[-1] in set(first["1"].iloc[:-1])
    longer = RiskAwareBO(env, 12, 0, out=tmp_path / "e", resume=True, **options)
    extended = longer.run().history
    assert longer.last_evaluations.n_simulated == 2 and same_history(extended.iloc[:10], first)
    assert extended["1"].iloc[-1] in set(extended["1"].iloc[:-1])
    with pytest.raises(ValueError, match="n_verify must be an integer in"):
        RiskAwareBO(env, 12, 0, n_init=5, n_verify=8)


def test_registry_and_clear_errors_before_any_simulation(env):
    assert type(make_optimizer("risk-bo", env, 10, 0, risk="var", alpha=0.7)) is RiskAwareBO
    with Theta(max_workers=0) as theta:
        with pytest.raises(ValueError, match="storm ensemble"):
            RiskAwareBO(theta, 10)
    for bad, match in [(dict(risk="cvar9"), "risk must be one of cvar, var, mean, worst"),
                       (dict(alpha=1.0), "alpha"), (dict(alpha=0.0), "alpha"), (dict(alpha="0.9"), "alpha"),
                       (dict(storm_rule="max"), "storm_rule"), (dict(transform="rank"), "transform"),
                       (dict(n_init=1), "n_init"), (dict(features=["volume"]), "unknown storm features")]:
        with pytest.raises(ValueError, match=match):
            RiskAwareBO(env, 10, **bad)
    one = StormEnsemble.scs_type_ii(1, mean_depth=25.4)
    with UncertainTheta(storms=one, max_workers=0) as single, pytest.raises(ValueError, match="at least 2 storms"):
        RiskAwareBO(single, 10)


def test_storm_features_drop_constant_and_collinear_ones():
    storms = StormEnsemble.scs_type_ii(6, mean_depth=25.4, depth_cv=0.3, seed=2)
    F, names = storm_features(storms)
    assert names == ["depth"] and F.min() == 0.0 and F.max() == 1.0
    assert np.argsort(F[:, 0]).tolist() == np.argsort(storms.depths).tolist()
    both = np.vstack([storms.intensity[:3], np.roll(storms.intensity[3:], 24, axis=1)])  # 3 storms 2 h later
    F, names = storm_features(StormEnsemble(both, storms.step_minutes))
    assert names[:2] == ["depth", "centroid_minute"] and F.shape == (6, len(names))
