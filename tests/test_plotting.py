"""Figures for reports: ``plot_response`` draws the frames it is given, as ``stormbo simulate --plot`` calls it."""

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from stormbo.control import with_policy
from stormbo.objectives import FlowExceedance
from stormbo.plotting import plot_response
from stormbo.scenarios import Theta, make_env

matplotlib.use("Agg")  # no display; what the suite's other figures draw on too


def _hours(frame):
    """Hours since the frame's first record, from its timestamps."""
    return np.asarray((frame.index - frame.index[0]) / pd.Timedelta(hours=1), dtype=float)


def _check_line(line, frame, column):
    assert np.allclose(line.get_xdata(), _hours(frame), rtol=0, atol=1e-9)
    assert np.array_equal(line.get_ydata(), frame[column].to_numpy())


def _response(env, x):
    """As ``stormbo simulate --plot``: the decision's frame, the uncontrolled one, their figure."""
    with env:
        controlled, uncontrolled = env.simulate(x), env.simulate(None)
        return controlled, uncontrolled, plot_response(env, controlled, uncontrolled)


def test_plot_response_draws_theta_decisions_depths_and_outflow_against_the_uncontrolled_run():
    """Theta held at (0.3, 0.7): top row the basins' depth columns, second row link 8's flow with
    pystorms' threshold of 0.5 m3/s, third the flooding at the two basins its objective charges,
    each panel the uncontrolled then the controlled frame; the panel left over is hidden, every
    row has a legend and x labels, and the title holds the decision."""
    x = np.array([0.3, 0.7])
    env = Theta(max_workers=0)  # as `stormbo simulate theta --actions 0.3,0.7 --plot`
    controlled, uncontrolled, fig = _response(env, x)
    try:
        depths = [c for c in controlled.columns if c.startswith("depth ")]
        assert depths == ["depth P1", "depth P2"]
        assert not any(c.startswith("target ") for c in controlled.columns)
        axes = np.array(fig.axes).reshape(3, 2)
        for ax, column in zip(axes[0], depths):
            assert ax.get_title() == f"basin {column.split()[1]}" and ax.get_ylabel() == "depth (m)"
            (u, c) = ax.get_lines()
            assert (u.get_label(), c.get_label()) == ("uncontrolled", "controlled")
            _check_line(u, uncontrolled, column)
            _check_line(c, controlled, column)
        flow, spare = axes[1]
        assert flow.get_title() == "flow in 8" and flow.get_ylabel() == "flow (cms)"  # theta.inp: FLOW_UNITS CMS
        u, c, threshold = flow.get_lines()
        _check_line(u, uncontrolled, "flow 8")
        _check_line(c, controlled, "flow 8")
        assert list(threshold.get_ydata()) == [0.5, 0.5]  # pystorms' theta: self.threshold = 0.5
        assert [t.threshold for t in env.objective.terms if isinstance(t, FlowExceedance)] == [0.5]
        assert [t.get_text() for t in flow.get_legend().get_texts()] == ["uncontrolled", "controlled", "threshold"]
        assert not spare.get_visible() and not spare.has_data()
        assert all(ax.get_visible() for ax in [*axes[0], flow, *axes[2]])
        for ax, node in zip(axes[2], ["P1", "P2"]):
            assert ax.get_title() == f"flooding at {node}" and ax.get_ylabel() == "flooding rate (cms)"
            _check_line(ax.get_lines()[1], controlled, f"flooding {node}")
        assert all(ax.get_xlabel() == "hours since the start" for ax in fig.axes if ax.get_visible())
        assert all(row[0].get_legend() is not None for row in axes)
        assert not np.array_equal(controlled["flow 8"].to_numpy(), uncontrolled["flow 8"].to_numpy()[:len(controlled)])
        assert fig.get_suptitle() == "theta: 1=0.30, 2=0.70"
    finally:
        plt.close(fig)


def test_plot_response_under_a_policy_adds_the_settings_it_set():
    """Theta under the depth rule (``stormbo simulate theta --policy depth-rule --params ...``): a third
    row steps through each ``target`` column, 0 to 1, and the title names the policy."""
    x = np.array([1.0, 0.0, 0.05, 1.0, 0.2, 0.1])  # per link (a, b, h): open below h of full depth, else b
    controlled, uncontrolled, fig = _response(with_policy(make_env("theta", max_workers=0), "depth-rule"), x)
    try:
        targets = [c for c in controlled.columns if c.startswith("target ")]
        assert targets == ["target 1", "target 2"]
        assert [sorted(controlled[c].unique()) for c in targets] == [[0.0, 1.0], [0.2, 1.0]]  # the rule's a and b
        axes = np.array(fig.axes).reshape(4, 2)  # depths, flow, flooding, settings
        for ax, column in zip(axes[3], targets):
            assert ax.get_title() == f"setting {column.split()[1]}" and ax.get_ylim() == (-0.05, 1.05)
            (line,) = ax.get_lines()
            assert line.get_drawstyle() == "steps-post"
            _check_line(line, controlled, column)
        for ax, column in zip(axes[0], ["depth P1", "depth P2"]):
            _check_line(ax.get_lines()[1], controlled, column)
        assert fig.get_suptitle() == "theta: DepthRule"
    finally:
        plt.close(fig)


def test_plot_convergence_draws_the_uncontrolled_value_and_the_best_known():
    from stormbo.plotting import plot_convergence

    runs = [pd.DataFrame({"evaluation": [1, 2, 3], "best_so_far": [9.0, 5.0, 4.0 + k]}) for k in range(3)]
    fig = plot_convergence({"bo": runs}, uncontrolled=20.0, best_known=3.5, unit="ft3")
    try:
        (ax,) = fig.axes
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert labels == ["bo (median, IQR; 3 seeds)", "uncontrolled (20)", "best known (3.5)"]
        median, uncontrolled, best = ax.get_lines()
        assert list(median.get_ydata()) == [9.0, 5.0, 5.0]  # the median of 4, 5, 6 at the last evaluation
        assert list(uncontrolled.get_ydata()) == [20.0, 20.0] and list(best.get_ydata()) == [3.5, 3.5]
        assert ax.get_ylabel() == "best performance so far (ft3); lower is better"
    finally:
        plt.close(fig)
