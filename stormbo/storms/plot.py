r"""The storm ensemble's figure: every hyetograph (or mass curve) against hours (matplotlib)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_ensemble"]


def plot_ensemble(ensemble, ax: Axes | None = None, cumulative: bool = False) -> Figure:
    r"""Every hyetograph (or mass curve) of a :class:`~stormbo.storms.StormEnsemble` against
    hours, the heaviest storm darkest.

    Args:
        ensemble: The storms.
        ax: Axes to draw on (default: a new figure).
        cumulative: Plot cumulative depth instead of intensity.

    Returns:
        The matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 3.6))
    else:
        fig = ax.figure
    hours = np.arange(ensemble.n_steps + 1) * ensemble.step_minutes / 60.0
    depths = ensemble.depths
    span = max(float(depths.max() - depths.min()), 1e-12)
    for i in np.argsort(depths):
        shade = plt.cm.Blues(0.35 + 0.6 * (depths[i] - depths.min()) / span)
        if cumulative:
            y = np.concatenate([[0.0], np.cumsum(ensemble.intensity[i]) * ensemble.step_minutes / 60.0])
            ax.plot(hours, y, color=shade, lw=1)
        else:
            ax.stairs(ensemble.intensity[i], hours, color=shade, lw=1)
    ax.set_xlabel("hours")
    ax.set_ylabel("cumulative depth" if cumulative else "intensity (per hour)")
    ax.set_title(f"{ensemble.n_storms} storms, depths {depths.min():.3g}-{depths.max():.3g}")
    fig.tight_layout()
    return fig
