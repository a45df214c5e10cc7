import warnings

import pytest
import torch
from botorch.acquisition import AcquisitionFunction

from stormbo.acquisition import ACQUISITIONS, default_acquisition, make_acquisition, optimize_acquisition
from stormbo.acquisition.risk import quiet_jitter
from stormbo.models import HomoscedasticGP, MostLikelyHeteroscedasticGP


@pytest.fixture(scope="module")
def data():
    g = torch.Generator().manual_seed(0)
    train_X = torch.rand(12, 3, generator=g, dtype=torch.double)
    train_Y = -((train_X - 0.3) ** 2).sum(-1, keepdim=True) + 0.01 * torch.randn(12, 1, generator=g, dtype=torch.double)
    bounds = torch.stack([torch.zeros(3), torch.ones(3)]).double()
    model = HomoscedasticGP(train_X, train_Y, bounds=bounds).fit()
    return model, train_X, train_Y, bounds


@pytest.mark.parametrize("name", sorted(ACQUISITIONS))
def test_every_acquisition_is_maximized_reproducibly(data, name):
    model, train_X, train_Y, bounds = data
    q = 1 if name in ("logei", "ei") else 2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the legacy forms warn about their numerics
        acq = make_acquisition(name, model, train_X, train_Y, q=q, mc_samples=64, seed=1)
        a, value = optimize_acquisition(acq, bounds, q=q, num_restarts=2, raw_samples=32, seed=3)
        b, _ = optimize_acquisition(acq, bounds, q=q, num_restarts=2, raw_samples=32, seed=3)
    assert a.shape == (q, 3) and a.dtype == torch.double
    assert torch.equal(a, b)
    # the maximizer beats nine in ten uniform random batches; the noisy forms' joint posterior over a
    # random batch and the baseline may need jitter on some CPUs (optimize_acqf records that itself)
    with torch.no_grad(), quiet_jitter():
        others = acq(torch.rand(200, q, 3, generator=torch.Generator().manual_seed(0), dtype=torch.double))
    assert value >= others.quantile(0.9)


def test_log_forms_are_the_defaults_and_do_not_warn(data):
    model, train_X, train_Y, bounds = data
    assert default_acquisition(1) == "logei" and default_acquisition(4) == "qlogei"
    assert default_acquisition(1, noisy=True) == "qlognei"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        acq = make_acquisition("logei", model, train_X, train_Y)
        optimize_acquisition(acq, bounds, num_restarts=2, raw_samples=32)
    assert not [w for w in caught if "numerics" in str(w.message).lower() or "LogEI" in str(w.message)]


def test_noisy_batch_acquisition_on_the_heteroscedastic_model(data):
    _, train_X, train_Y, bounds = data
    model = MostLikelyHeteroscedasticGP(train_X, train_Y, bounds=bounds, max_iter=2).fit()
    acq = make_acquisition("qlognei", model, train_X, train_Y, q=3, mc_samples=64)
    candidates, _ = optimize_acquisition(acq, bounds, q=3, num_restarts=2, raw_samples=32)
    assert candidates.shape == (3, 3)


def test_bad_names_and_batch_sizes(data):
    model, train_X, train_Y, _ = data
    with pytest.raises(ValueError, match="acquisition must be one of .*, got 'ucb'"):
        make_acquisition("ucb", model, train_X, train_Y)
    with pytest.raises(ValueError, match="logei is analytic .* use qlogei"):
        make_acquisition("LogEI", model, train_X, train_Y, q=2)


class Misleading(AcquisitionFunction):
    """An acquisition whose gradient points away from where its value rises: L-BFGS-B's line
    search ends ABNORMAL, as it does on the flat LogEI of the 200-evaluation UQ run."""

    def forward(self, X):
        s = X.sum(dim=(-1, -2))
        return s.detach() - (s - s.detach())


def test_restart_warnings_are_logged_not_emitted(data, caplog):
    import logging

    import stormbo.acquisition.factory as factory

    model, _, _, bounds = data
    with warnings.catch_warnings(record=True) as caught, caplog.at_level(logging.DEBUG, logger=factory.__name__):
        warnings.simplefilter("always")
        candidates, _ = optimize_acquisition(Misleading(model), bounds, num_restarts=2, raw_samples=32)
    assert not caught
    logged = [r.getMessage() for r in caplog.records]
    assert any("Optimization failed in `gen_candidates_scipy`" in m for m in logged)
    assert any("Optimization failed on the second try" in m for m in logged)
    assert candidates.shape == (1, 3)


def test_seeded_blocks_leave_the_global_generator_alone(data):
    from stormbo.acquisition import thompson_sampling

    model, train_X, train_Y, bounds = data
    state = torch.random.get_rng_state()
    optimize_acquisition(make_acquisition("logei", model, train_X, train_Y), bounds, num_restarts=2, raw_samples=32)
    thompson_sampling(model, bounds, q=2, n_candidates=100, seed=4)
    assert torch.equal(torch.random.get_rng_state(), state)


def test_thompson_sampling_is_seeded_and_finds_the_maximum():
    from stormbo.acquisition import thompson_sampling

    g = torch.Generator().manual_seed(3)
    train_X = torch.rand(40, 1, generator=g, dtype=torch.double)
    train_Y = -((train_X - 0.7) ** 2) + 0.01 * torch.randn(40, 1, generator=g, dtype=torch.double)
    bounds = torch.tensor([[0.0], [1.0]], dtype=torch.double)
    model = HomoscedasticGP(train_X, train_Y, bounds=bounds).fit()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        a = thompson_sampling(model, bounds, q=4, seed=1)
    assert not caught
    assert a.shape == (4, 1) and torch.equal(a, thompson_sampling(model, bounds, q=4, seed=1))
    assert not torch.equal(a, thompson_sampling(model, bounds, q=4, seed=2))
    assert len(set(a.reshape(-1).tolist())) == 4  # without replacement
    draws = torch.cat([thompson_sampling(model, bounds, q=1, seed=s) for s in range(20)])
    assert (draws - 0.7).abs().median() < 0.1  # in proportion to the chance of being the maximum
    with pytest.raises(ValueError, match=r"q must be an integer in \[1, n_candidates=1000\], got 0"):
        thompson_sampling(model, bounds, q=0)
    with pytest.raises(ValueError, match=r"q must be an integer in \[1, n_candidates=3\], got 4"):
        thompson_sampling(model, bounds, q=4, n_candidates=3)


def test_the_noisy_forms_prune_their_baseline_from_the_seed_whatever_ran_before():
    # a flat, noisy model: which baseline points are ever the best of a posterior sample (those
    # BoTorch's prune_inferior_points keeps) is a matter of the draws
    g = torch.Generator().manual_seed(5)
    train_X = torch.rand(40, 2, generator=g, dtype=torch.double)
    train_Y = 0.3 * torch.randn(40, 1, generator=g, dtype=torch.double)
    model = HomoscedasticGP(train_X, train_Y, bounds=torch.tensor([[0.0, 0.0], [1.0, 1.0]]).double()).fit()
    from botorch.acquisition.utils import prune_inferior_points

    kept, unseeded = [], []
    with quiet_jitter():  # the joint posterior of 40 close points samples with jitter
        for state in (1, 2, 3):
            torch.manual_seed(state)  # what ran before in the process
            kept.append(make_acquisition("qlognei", model, train_X, train_Y, mc_samples=64, seed=7).X_baseline)
            # the oracle that the test can fail: BoTorch's pruning itself, unseeded, follows that state
            torch.manual_seed(state)
            unseeded.append(prune_inferior_points(model, train_X, num_samples=64))
    assert all(torch.equal(k, kept[0]) for k in kept)
    assert not all(u.shape == unseeded[0].shape and torch.equal(u, unseeded[0]) for u in unseeded)


class _Counted(AcquisitionFunction):
    """A concave bowl peaked at 0.7 in every coordinate, counting its evaluations."""

    def __init__(self):
        torch.nn.Module.__init__(self)
        self.calls = 0

    def forward(self, X):
        self.calls += 1
        return -((X - 0.7) ** 2).sum(dim=(-1, -2))


def test_maxiter_caps_the_restarts_iterations():
    bounds = torch.stack([torch.zeros(3), torch.ones(3)]).double()
    free, capped = _Counted(), _Counted()
    x_free, v_free = optimize_acquisition(free, bounds, num_restarts=2, raw_samples=16, seed=0)
    before = capped.calls
    x_capped, v_capped = optimize_acquisition(capped, bounds, num_restarts=2, raw_samples=16, seed=0, maxiter=1)
    # the same raw samples (one batched call here) start both; L-BFGS-B then evaluates
    # once per iteration and line-search step: one iteration takes fewer calls than convergence
    assert capped.calls - before < free.calls
    assert torch.allclose(x_free, torch.full_like(x_free, 0.7), atol=1e-4)  # converged to the peak
    assert v_capped <= v_free + 1e-12
