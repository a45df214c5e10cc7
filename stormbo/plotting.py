"""Figures for reports: a decision's response against the uncontrolled network (Fig. 3)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import matplotlib.pyplot as plt

from stormbo.envs.objectives import FlowExceedance, LoadingExceedance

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


if TYPE_CHECKING:  # pragma: no cover
    from stormbo.uq import UQResult


def plot_uq(result: UQResult) -> Figure:
    r"""The paper's Fig. 6: one row per model, columns uniform and BO sampling; each panel
    the empirical band (mean +- 1.96 std over the storms) against the model's 95%
    predictive band and mean, with the samples.

    Args:
        result: A :class:`~stormbo.uq.UQResult` (of :func:`~stormbo.uq.run_uq` or
            :func:`~stormbo.uq.read_uq`).

    Returns:
        The matplotlib Figure.
    """
    from stormbo.uq.metrics import Z95

    models = list(dict.fromkeys(m for m, _ in result.predictions))
    samplings = ("uniform", "bo")
    fig, axes = plt.subplots(len(models), 2, figsize=(11, 3.5 * len(models)), sharex=True, sharey=True,
                             squeeze=False)
    emp = result.empirical
    metrics = result.metrics.set_index(["model", "sampling"])
    titles, colors = {"gp": "GP", "mlhgp": "MLH-GP"}, {"gp": "0.45", "mlhgp": "C0"}
    for r, name in enumerate(models):
        title, color = titles.get(name, name), colors.get(name, "C2")
        for c, sampling in enumerate(samplings):
            ax = axes[r][c]
            pred = result.predictions[(name, sampling)]
            ax.fill_between(emp["valve"], emp["mean"] - Z95 * emp["std"], emp["mean"] + Z95 * emp["std"],
                            color="C1", alpha=0.35, lw=0, label="empirical (mean ± 1.96 std)")
            ax.fill_between(pred["valve"], pred["mean"] - Z95 * pred["std"], pred["mean"] + Z95 * pred["std"],
                            color=color, alpha=0.3, lw=0, label=f"{title} 95% predictive")
            ax.plot(pred["valve"], pred["mean"], color=color, lw=1.2, label=f"{title} mean")
            s = result.samples[sampling]
            ax.plot(s["valve"], s["y"], ".", color="C3", ms=3, alpha=0.6, label=f"{len(s)} samples")
            m = metrics.loc[(name, sampling)]
            ax.set_title(f"{title}, {sampling} sampling: std error {m['std_error']:.2f}, "
                         f"coverage {m['coverage95']:.2f}", fontsize=9)
            if r == len(models) - 1:
                ax.set_xlabel("valve opening of P1")
            if c == 0:
                ax.set_ylabel("performance exp(F/I + E/I)")
            ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig
