"""Figures for reports: a decision's response against the uncontrolled network (Fig. 3)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import matplotlib.pyplot as plt

from stormbo.objectives import FlowExceedance, LoadingExceedance

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from stormbo.envs.swmm import SWMMEnv


def plot_response(env: SWMMEnv, controlled: pd.DataFrame, uncontrolled: pd.DataFrame,
                  max_columns: int = 6) -> Figure:
    r"""Basin depths (top row) and the objective's flows or loads (second row), controlled
    vs uncontrolled, thresholds dashed: the paper's Fig. 3 (gamma) and Fig. 5 (epsilon).
    Under a policy (``target`` columns in ``controlled``), a third row: the settings it set
    over time.

    Args:
        env: The ``SWMMEnv`` both frames come from.
        controlled: ``env.simulate(x)``.
        uncontrolled: ``env.simulate()``.
        max_columns: Panels per row at most (long rows are cut to the first ones).

    Returns:
        The matplotlib Figure.
    """
    depths = [c for c in controlled.columns if c.startswith("depth ")][:max_columns]
    flows = [t for t in env.objective.terms if isinstance(t, (FlowExceedance, LoadingExceedance))][:max_columns]
    targets = [c for c in controlled.columns if c.startswith("target ")][:max_columns]
    ncols = max(len(depths), len(flows), len(targets), 1)
    nrows = 3 if targets else 2
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.2 * ncols, 2.8 * nrows), squeeze=False, sharex=True)
    hours = {k: (f.index - f.index[0]).total_seconds() / 3600 for k, f in (("c", controlled), ("u", uncontrolled))}
    units = env.network.flow_units.lower()
    for ax, col in zip(axes[0], depths):
        ax.plot(hours["u"], uncontrolled[col], color="0.55", label="uncontrolled")
        ax.plot(hours["c"], controlled[col], color="C0", label="controlled")
        ax.set_title(f"basin {col.split(' ', 1)[1]}")
        ax.set_ylabel(f"depth ({env.network.length_units})")
    for ax, term in zip(axes[1], flows):
        if isinstance(term, FlowExceedance):
            series = {k: f[f"flow {term.link}"] for k, f in (("c", controlled), ("u", uncontrolled))}
            ax.set_title(f"outflow {term.link}")
            ax.set_ylabel(f"flow ({units})")
        else:
            series = {k: term.loading({r: f[r.label].to_numpy() for r in term.readings})
                      for k, f in (("c", controlled), ("u", uncontrolled))}
            ax.set_title(f"{term.pollutant} load at {term.node}")
            ax.set_ylabel("load (kg/s)")
        ax.plot(hours["u"], series["u"], color="0.55", label="uncontrolled")
        ax.plot(hours["c"], series["c"], color="C0", label="controlled")
        ax.axhline(term.threshold, color="C3", ls="--", lw=1, label="threshold")
        ax.set_xlabel("hours")
    for ax, col in zip(axes[2] if targets else [], targets):
        ax.step(hours["c"], controlled[col], where="post", color="C2")
        ax.set_ylim(-0.05, 1.05)
        ax.set_title(f"setting {col.split(' ', 1)[1]}")
        ax.set_ylabel("setting")
        ax.set_xlabel("hours")
    for row in axes:
        for ax in row:
            if not ax.has_data():
                ax.set_visible(False)
    axes[1][0].legend(loc="upper right", fontsize=8)
    x = controlled.attrs.get("settings", {})
    held = ", ".join(f"{c}={x[c]:.2f}" for c in env.controls if c in x)
    fig.suptitle(f"{env.name}: " + (held if held or getattr(env, "held", True) else env.policy.name))
    fig.tight_layout()
    return fig


def plot_convergence(histories: dict[str, list[pd.DataFrame]], title: str = "", ax: Axes | None = None) -> Figure:
    r"""Best-so-far against evaluations: the median over seeds and its interquartile band.

    Args:
        histories: ``{optimizer name: [history DataFrame, ...]}`` (one per seed), each
            with ``evaluation`` and ``best_so_far`` columns.
        title: Axes title.
        ax: Axes to draw on (default: a new figure).

    Returns:
        The matplotlib Figure.
    """
    import numpy as np

    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
    else:
        fig = ax.figure
    for k, (name, runs) in enumerate(histories.items()):
        curves = np.vstack([h.sort_values("evaluation")["best_so_far"].to_numpy() for h in runs])
        x = np.arange(1, curves.shape[1] + 1)
        q25, q50, q75 = np.percentile(curves, [25, 50, 75], axis=0)
        label = name if len(runs) == 1 else f"{name} (median, IQR; {len(runs)} seeds)"
        ax.plot(x, q50, color=f"C{k}", label=label, drawstyle="steps-post")
        if len(runs) > 1:
            ax.fill_between(x, q25, q75, color=f"C{k}", alpha=0.2, step="post")
    ax.set_yscale("log")
    ax.set_xlabel("evaluations (simulations)")
    ax.set_ylabel("best performance so far (lower is better)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
