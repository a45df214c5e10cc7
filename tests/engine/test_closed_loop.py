import re

import numpy as np
import pytest
from swmm.toolkit import solver

from stormbo.control import Policy
from stormbo.engine.closed_loop import RunInfo
from stormbo.engine.errors import PolicyError
from stormbo.engine.inp import resolve_inp
from stormbo.envs import SWMMEnv
from tests.engine.test_policy import OBJECTIVE, READS, Feedback, feedback_rule, two_basins_objective
from tests.oracles.hand_loop import TWO_BASINS, hand_loop, settings_per_step, storage_max_depth


@pytest.fixture(scope="module")
def feedback():
    with SWMMEnv(TWO_BASINS, OBJECTIVE, policy=Feedback(), control_step=600.0, max_workers=0) as env:
        yield env


def test_timing_and_settings_over_time(feedback):
    x = np.array([0.2, 0.5, 0.3])
    frame = feedback.simulate(x)
    series, acts = hand_loop(TWO_BASINS, ["OR1", "W1"], feedback_rule(x), 600.0, READS, observe=Feedback().observe)
    expected = np.array(settings_per_step(acts, len(frame)))
    assert np.array_equal(frame[["target OR1", "target W1"]].to_numpy(), expected)
    # the clock pins t: SWMM's variable steps make it pass 600 s multiples at other whole seconds
    times = [t for _, t, _ in acts]
    assert times[0] == 0.0 and all(t == int(t) for t in times) and any(t % 600 for t in times)
    assert all(b // 600 > a // 600 for a, b in zip(times, times[1:]))  # once per multiple reached
    assert frame.attrs["performance"] == feedback.values(x)[0]
    assert np.array_equal(frame["flow C1"].to_numpy(), series[("link", "C1", "flow")][:len(frame)])


def test_reapply_with_a_policy():
    """beta's pystorms loop (every setting again before every step) under a policy: a hand loop."""

    class Reapplying(SWMMEnv):
        def _run(self, tasks, executor, callback=None):
            import dataclasses

            return super()._run([dataclasses.replace(t, reapply=True) for t in tasks], executor, callback)

    env = Reapplying(TWO_BASINS, OBJECTIVE, policy=Feedback(), control_step=900.0, max_workers=0)
    x = np.array([0.1, 0.4, 0.2])
    series, _ = hand_loop(TWO_BASINS, ["OR1", "W1"], feedback_rule(x), 900.0, READS, observe=Feedback().observe,
                          reapply=True)
    assert env.values(x)[0] == pytest.approx(two_basins_objective(series), rel=1e-13, abs=0)


class Bad(Policy):
    def __init__(self, value, at=0.0, n=2):
        self.controls, self.observe, self.n_params = ("OR1", "W1"), (), 0
        self.value, self.at, self.n = value, at, n

    def act(self, params, t, state):
        if t < self.at:
            return [0.5, 0.5]
        if self.value == "raise":
            raise KeyError("oops")
        return [0.5, self.value][: self.n]


@pytest.mark.parametrize("bad, words", [
    (Bad(1.5, at=3600.0), ["policy Bad", "link 'W1'", "1.5", "[0, 1]"]),
    (Bad(float("nan")), ["policy Bad", "link 'W1'", "nan"]),
    (Bad(-0.1, at=1000.0), ["policy Bad", "link 'W1'", "-0.1"]),
    (Bad(0.5, n=1), ["policy Bad", "1 settings", "OR1"]),
    (Bad("raise", at=900.0), ["policy Bad", "KeyError", "oops"]),
])
def test_bad_settings_name_the_policy_link_and_time(bad, words):
    env = SWMMEnv(TWO_BASINS, OBJECTIVE, policy=bad, max_workers=0)  # control_step 900 s by default
    with pytest.raises(PolicyError) as info:
        env.values(np.zeros((1, 0)))
    message = str(info.value)
    assert all(w in message for w in words), message
    t = float(re.search(r"at t = (\d+) s", message).group(1))
    # the first control step at or after `at`: a multiple of 900 s passed by SWMM's variable step
    assert t == 0.0 if bad.at == 0.0 else (bad.at <= t < bad.at + 900.0 and t // 900 > (t - 60) // 900)


def test_a_stateful_policy_starts_afresh_every_run():
    class Counter(Policy):
        def __init__(self):
            self.controls, self.observe, self.n_params, self.calls = ("OR1",), (), 1, 0

        def act(self, params, t, state):
            self.calls += 1
            return [min(1.0, params[0] * self.calls / 10.0)]

    env = SWMMEnv(TWO_BASINS, OBJECTIVE, policy=Counter(), max_workers=0)
    first = env.values([[0.1]])[0]
    assert env.values([[0.1]])[0] == first and env.policy.calls == 0


def test_run_info_reads_the_engine(tmp_path):
    theta = resolve_inp("pystorms:theta")
    solver.swmm_open(theta, str(tmp_path / "r.rpt"), str(tmp_path / "r.out"))
    try:
        solver.swmm_start(0)
        info = RunInfo()
        assert info.duration == (3 * 24 + 6) * 3600.0  # 02/25/2018 00:00 to 02/28/2018 06:00 in the file
        assert str(info.start) == "2018-02-25 00:00:00"
        # the engine's number: the file's 2 ft to the last bit or two (1.9999999999999998 in SWMM 5.2)
        assert info.full_depth("P1") == pytest.approx(storage_max_depth(theta, "P1"), rel=1e-15, abs=0)
        solver.swmm_end()
    finally:
        solver.swmm_close()
