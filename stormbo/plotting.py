"""Figures for reports: a decision's response against the uncontrolled network (Fig. 3)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np

from stormbo.envs.summary import _BANDS, _FLOODS, _FLOWS, _leaves
from stormbo.objectives import FinalDepth, FlowChange, FlowVolume, LoadingExceedance

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from stormbo.envs.swmm import SWMMEnv


def plot_response(env: SWMMEnv, controlled: pd.DataFrame, uncontrolled: pd.DataFrame,
                  max_columns: int = 6) -> Figure:
    r"""Every series the objective charges, controlled vs uncontrolled: the paper's Fig. 3
    (gamma) and Fig. 5 (epsilon), with units on every axis and a legend on every row.

    Rows (each only when it has panels): the basins' depths (the env's recorded depths, with a
    :class:`FinalDepth` term's allowed end depth dashed, a depth band's limits dashed); the
    flows and loads of the flow, volume and loading terms, their thresholds dashed; the
    flooding rate at each node a flooding term names; and, under a policy (``target``
    columns in ``controlled``), the settings it set over time.

    Args:
        env: The ``SWMMEnv`` both frames come from.
        controlled: ``env.simulate(x)``.
        uncontrolled: ``env.simulate()``.
        max_columns: Panels per row at most (long rows are cut to the first ones).

    Returns:
        The matplotlib Figure.
    """
    leaves = list(_leaves(env.objective))
    depth_columns = list(dict.fromkeys([c for c in controlled.columns if c.startswith("depth ")]
                                       + [f"depth {t.node}" for t in leaves if isinstance(t, _BANDS)
                                          and f"depth {t.node}" in controlled]))[:max_columns]
    flows = list({_key(t): t for t in leaves if isinstance(t, (*_FLOWS, FlowVolume, FlowChange, LoadingExceedance))}.values())[:max_columns]
    floods = list(dict.fromkeys(t.node for t in leaves if isinstance(t, _FLOODS)))[:max_columns]
    targets = [c for c in controlled.columns if c.startswith("target ")][:max_columns]
    rows = [r for r in (("depth", depth_columns), ("flow", flows), ("flood", floods), ("target", targets)) if r[1]]
    ncols = max([len(r[1]) for r in rows] + [1])
    fig, axes = plt.subplots(max(len(rows), 1), ncols, figsize=(3.2 * ncols, 2.8 * max(len(rows), 1)),
                             squeeze=False, sharex=True)
    hours = {k: (f.index - f.index[0]).total_seconds() / 3600 for k, f in (("c", controlled), ("u", uncontrolled))}
    units, length = env.network.flow_units.lower(), env.network.length_units

    def both(ax, column_or_series):
        for k, frame, color, label in (("u", uncontrolled, "0.55", "uncontrolled"), ("c", controlled, "C0", "controlled")):
            y = frame[column_or_series] if isinstance(column_or_series, str) else column_or_series[k]
            ax.plot(hours[k], y, color=color, label=label)

    for row, (kind, items) in zip(axes, rows):
        for ax, item in zip(row, items):
            if kind == "depth":
                node = item.split(" ", 1)[1]
                both(ax, item)
                ax.set_title(f"basin {node}")
                ax.set_ylabel(f"depth ({length})")
                for term in leaves:
                    if isinstance(term, FinalDepth) and term.node == node:
                        ax.axhline(term.above, color="C3", ls=":", lw=1, label="allowed at the end")
                    if isinstance(term, _BANDS) and term.node == node:
                        for limit in (term.low, term.high):
                            if np.isfinite(limit):
                                ax.axhline(limit, color="C3", ls="--", lw=1, label="band")
            elif kind == "flow" and isinstance(item, LoadingExceedance):
                both(ax, {k: item.loading({r: f[r.label].to_numpy() for r in item.readings}, env.network.flow_units)
                          for k, f in (("c", controlled), ("u", uncontrolled))})
                ax.set_title(f"{item.pollutant} load at {item.node}")
                ax.set_ylabel("load (kg/s)")
                ax.axhline(item.threshold, color="C3", ls="--", lw=1, label="threshold")
            elif kind == "flow":
                both(ax, f"flow {item.link}")
                ax.set_title(f"flow in {item.link}")
                ax.set_ylabel(f"flow ({units})")
                if hasattr(item, "threshold"):
                    ax.axhline(item.threshold, color="C3", ls="--", lw=1, label="threshold")
            elif kind == "flood":
                both(ax, f"flooding {item}")
                ax.set_title(f"flooding at {item}")
                ax.set_ylabel(f"flooding rate ({units})")
            else:
                ax.step(hours["c"], controlled[item], where="post", color="C2", label="setting asked")
                ax.set_ylim(-0.05, 1.05)
                ax.set_title(f"setting {item.split(' ', 1)[1]}")
                ax.set_ylabel("setting")
        for ax in row:
            if ax.has_data():
                ax.set_xlabel("hours since the start")
        row[0].legend(loc="upper right", fontsize=8)
    for row in axes:
        for ax in row:
            if not ax.has_data():
                ax.set_visible(False)
    x = controlled.attrs.get("settings", {})
    held = ", ".join(f"{c}={x[c]:.2f}" for c in env.controls if c in x)
    fig.suptitle(f"{env.name}: " + (held if held or getattr(env, "held", True) else env.policy.name))
    fig.tight_layout()
    return fig


def _key(term) -> tuple:
    """Terms drawn on the same panel: the same series and threshold."""
    return (isinstance(term, LoadingExceedance), getattr(term, "link", None), getattr(term, "node", None),
            getattr(term, "threshold", None))


def plot_convergence(histories: dict[str, list[pd.DataFrame]], title: str = "", ax: Axes | None = None,
                     uncontrolled: float | None = None, best_known: float | None = None, unit: str = "") -> Figure:
    r"""Best-so-far against evaluations: the median over seeds and its interquartile band.

    Args:
        histories: ``{optimizer name: [history DataFrame, ...]}`` (one per seed), each
            with ``evaluation`` and ``best_so_far`` columns.
        title: Axes title.
        ax: Axes to draw on (default: a new figure).
        uncontrolled: The uncontrolled network's performance, drawn dotted (the baseline).
        best_known: The best value known (e.g. of longer runs), drawn dashed.
        unit: The performance's unit, for the y label (``env.performance_unit``).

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
    if uncontrolled is not None:
        ax.axhline(uncontrolled, color="0.4", ls=":", lw=1, label=f"uncontrolled ({uncontrolled:.4g})")
    if best_known is not None:
        ax.axhline(best_known, color="C3", ls="--", lw=1, label=f"best known ({best_known:.4g})")
    ax.set_yscale("log")
    ax.set_xlabel("evaluations (simulations)")
    ax.set_ylabel(f"best performance so far{f' ({unit})' if unit else ''}; lower is better")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
