"""The trust region's state against hand-traced TuRBO-1 sequences, and BO's proposals inside it."""

import numpy as np
import pytest

from stormbo.acquisition.trust_region import L_INIT, L_MAX, tau_failure, trust_region, trust_region_state


def test_successes_double_the_side_up_to_its_cap():
    # three improvements in a row: 0.8 -> 1.6; three more: still 1.6 (L_max)
    state = trust_region_state([5.0, 4.0, 3.0, 2.0, 1.0], n_init=2, d=2)
    assert state.length == pytest.approx(1.6) and state.successes == 0
    state = trust_region_state([5.0, 4.0, 3.0, 2.0, 1.0, 0.5, 0.25, 0.1], n_init=2, d=2)
    assert state.length == L_MAX


def test_failures_halve_the_side_after_max_4_d():
    assert tau_failure(2) == 4 and tau_failure(11) == 11
    y = [1.0, 2.0] + [3.0] * 4  # four failures at d = 2
    assert trust_region_state(y, n_init=2, d=2).length == pytest.approx(0.4)
    assert trust_region_state(y[:-1], n_init=2, d=2).length == pytest.approx(L_INIT)  # three: not yet
    y = [1.0, 2.0] + [3.0] * 11  # d = 11 needs 11
    assert trust_region_state(y, n_init=2, d=11).length == pytest.approx(0.4)
    assert trust_region_state(y[:-1], n_init=2, d=11).length == pytest.approx(L_INIT)


def test_a_tiny_improvement_is_a_failure_and_a_success_resets_the_failures():
    # 1 - 1e-4 improves 1.0 by less than 1e-3 of it: a failure
    y = [1.0, 2.0, 1.0 - 1e-4, 3.0, 3.0, 3.0]
    assert trust_region_state(y, n_init=2, d=2).length == pytest.approx(0.4)
    y = [1.0, 2.0, 3.0, 3.0, 3.0, 0.5, 3.0, 3.0, 3.0]  # 3 failures, a success, 3 failures: never 4 in a row
    state = trust_region_state(y, n_init=2, d=2)
    assert state.length == pytest.approx(L_INIT) and state.failures == 3


def test_below_its_floor_the_region_starts_again():
    # 0.8 halved 7 times is 0.00625 < 0.5 ** 7: after 28 failures (d = 2), a restart at 0.8
    y = [1.0, 2.0] + [3.0] * 28
    state = trust_region_state(y, n_init=2, d=2)
    assert state.restarts == 1 and state.length == pytest.approx(L_INIT)
    state = trust_region_state(y[:-4], n_init=2, d=2)
    assert state.restarts == 0 and state.length == pytest.approx(0.8 / 2**6)


def test_the_region_is_centred_on_the_best_and_clipped_to_the_box():
    U = np.array([[0.5, 0.5], [0.9, 0.2], [0.1, 0.1]])
    lower, upper = trust_region(U, np.array([3.0, 1.0, 2.0]), n_init=3)  # no step yet: side 0.8
    np.testing.assert_allclose(lower, [0.5, 0.0])
    np.testing.assert_allclose(upper, [1.0, 0.6])


def test_bo_proposes_inside_its_trust_region():
    from stormbo.optim.bo import BayesianOptimization

    def f(X):
        X = np.atleast_2d(X)
        return ((X - 0.3) ** 2).sum(1, keepdims=True)

    f.bounds = np.array([[-1.0, -1.0, -1.0], [3.0, 3.0, 3.0]])
    rng = np.random.default_rng(0)
    X = rng.uniform(-1.0, 3.0, (12, 3))
    y = f(X).ravel()
    bo = BayesianOptimization(f, budget=20, seed=0, n_init=5, trust_region=True, composite=False)
    # the side after 7 evaluations past the design, by hand: the oracle of the state above
    state = trust_region_state(y, n_init=5, d=3)
    half = 4.0 * state.length / 2.0
    centre = X[np.argmin(y)]
    x = bo.propose(X, y, q=1, iteration=0)[0]
    assert np.all(x >= np.maximum(centre - half, -1.0) - 1e-9) and np.all(x <= np.minimum(centre + half, 3.0) + 1e-9)
    assert bo.config()["trust_region"] is True
    assert "trust_region" not in BayesianOptimization(f, budget=20, seed=0, composite=False).config()
