r"""The uq experiment's figures: the paper's Fig. 6 (:func:`plot_uq`) and the storms, as files
(:func:`write_figures`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib.pyplot as plt

from stormbo.experiments.uq.metrics import Z95

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from stormbo.experiments.uq.io import UQResult

__all__ = ["plot_uq", "write_figures"]


def plot_uq(result: UQResult) -> Figure:
    r"""The paper's Fig. 6: one row per model, columns uniform and BO sampling; each panel
    the empirical band (mean +- 1.96 std over the storms) against the model's 95%
    predictive band and mean, with the samples.

    Args:
        result: A :class:`~stormbo.experiments.uq.UQResult` (of :func:`~stormbo.experiments.uq.run_uq` or
            :func:`~stormbo.experiments.uq.read_uq`).

    Returns:
        The matplotlib Figure.
    """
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


def write_figures(out: str | Path, result: UQResult, env: Any) -> None:
    r"""Write ``fig6.png`` (:func:`plot_uq`) and ``storms.png`` (``env.storms.plot()``) into ``out``.

    Args:
        out: An existing directory.
        result: A :class:`~stormbo.experiments.uq.io.UQResult`.
        env: Its :class:`~stormbo.scenarios.UncertainTheta`.
    """
    for name, fig in (("fig6.png", plot_uq(result)), ("storms.png", env.storms.plot())):
        fig.savefig(Path(out) / name, dpi=120, bbox_inches="tight")
        plt.close(fig)
