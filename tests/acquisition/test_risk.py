import numpy as np
import pytest
import torch
from botorch.acquisition.risk_measures import CVaR

from stormbo.acquisition.risk import RiskMeasure, empirical_risk, risk_weights


def numpy_cvar(L, alpha):
    """Rockafellar-Uryasev: min_t t + E[(L - t)+] / (1 - alpha), the min attained at a sample."""
    return min(t + np.mean(np.maximum(L - t, 0.0)) / (1 - alpha) for t in L)


@pytest.mark.parametrize("n", [20, 7])
@pytest.mark.parametrize("alpha", [0.9, 0.75, 0.5, 0.95])
def test_risk_measures_equal_an_independent_numpy_computation(n, alpha):
    rng = np.random.default_rng(n)
    L = rng.lognormal(size=(5, n))
    L[0, :3] = L[0, 3]  # ties
    T = torch.as_tensor(L)
    for risk, oracle in [("cvar", lambda row: numpy_cvar(row, alpha)),
                         ("var", lambda row: np.quantile(row, alpha, method="inverted_cdf")),
                         ("mean", np.mean), ("worst", np.max)]:
        w = risk_weights(T, risk, alpha)
        assert torch.allclose(w.sum(-1), torch.ones(5, dtype=torch.double))
        ours = (w * T).sum(-1).numpy()
        assert ours == pytest.approx([oracle(row) for row in L], rel=1e-12), risk


def test_risk_measure_objective_maps_samples_back_and_negates():
    rng = np.random.default_rng(0)
    y = 1.0 + rng.random((3, 2, 10))  # mc x q x n_w performances
    samples = torch.as_tensor(-np.log1p(y)).reshape(3, 20, 1)  # what the model is fitted to: -Bilog(y)
    values = RiskMeasure("cvar", 0.8, n_w=10, transform="log")(samples).numpy()
    assert values.shape == (3, 2)
    assert -values == pytest.approx(np.array([[numpy_cvar(row, 0.8) for row in block] for block in y]), rel=1e-12)


def test_botorchs_cvar_averages_one_storm_more_than_the_tail():
    """The reason for our own measures: BoTorch's CVaR at 0.9 over 20 storms is the mean of the
    three worst, where the tail of mass 0.1 is two storms."""
    L = torch.as_tensor(np.random.default_rng(3).random(20))
    botorch = -CVaR(0.9, 20)(-L.reshape(1, 20, 1)).item()  # BoTorch maximizes: the lower tail of -L
    worst = torch.sort(L, descending=True).values
    assert botorch == pytest.approx(worst[:3].mean().item(), rel=1e-12)
    assert (risk_weights(L, "cvar", 0.9) * L).sum().item() == pytest.approx(worst[:2].mean().item(), rel=1e-12)


def test_empirical_risk_of_rows_against_numpy():
    outcomes = np.random.default_rng(3).lognormal(size=(4, 20))
    for alpha in (0.9, 0.75):
        assert empirical_risk(outcomes, "cvar", alpha) == pytest.approx([numpy_cvar(r, alpha) for r in outcomes],
                                                                        rel=1e-12)
    assert empirical_risk(outcomes, "var", 0.9) == pytest.approx(np.quantile(outcomes, 0.9, axis=1,
                                                                             method="inverted_cdf"), rel=1e-15)
    assert empirical_risk(outcomes, "worst") == pytest.approx(outcomes.max(axis=1), rel=1e-15)
    assert empirical_risk(outcomes[0], "mean") == pytest.approx([outcomes[0].mean()], rel=1e-14)
