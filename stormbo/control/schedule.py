r"""``Schedule``: piecewise-constant settings over equal time windows (open loop)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

from stormbo.engine.policy import Policy
from stormbo.validation import integer

if TYPE_CHECKING:  # pragma: no cover
    from stormbo.engine.closed_loop import RunInfo

__all__ = ["Schedule"]


class Schedule(Policy):
    r"""One setting per link and window: the simulation's duration ``D`` (start to end of
    the ``.inp``) cut into ``windows`` equal windows, window ``w`` covering
    ``[w D / k, (w + 1) D / k)`` seconds.

    It observes nothing. At each control step at time ``t`` it sets link ``i`` to
    ``params[w * len(controls) + i]`` with ``w = min(floor(t k / D), k - 1)`` (window-major),
    so a new window's settings take effect from the first control step at or after its start:
    exactly at its start when ``D / k`` is a multiple of the control step (gamma's 6.5 days
    and theta's 78 h are, in 15 min, for ``k`` up to 4; not every ``k`` is).

    Args:
        controls: Ids of the controlled links (one id as a string means that link).
        windows: Number of windows ``k`` (``n_params = k * len(controls)``); 1 is ``Static``.

    Example:
        >>> env = SWMMEnv("pystorms:gamma", objective, policy=Schedule(["O1", "O2"], windows=3))
        >>> env.dim   # 6: O1, O2 in the first third, then in the second, then in the last
    """

    def __init__(self, controls: Sequence[str] | str, windows: int = 2):
        if isinstance(controls, str):
            controls = [controls]
        self.controls = tuple(str(c) for c in controls)
        integer(windows, "Schedule: windows")
        self.windows = int(windows)
        self.observe = ()
        self.n_params = self.windows * len(self.controls)
        self.duration: float | None = None  # set per run by setup

    def setup(self, run: RunInfo) -> None:
        self.duration = run.duration

    @property
    def param_names(self) -> tuple[str, ...]:
        """``"O1 window 1"``, ``"O2 window 1"``, ... (window-major, as ``params``)."""
        return tuple(f"{c} window {w + 1}" for w in range(self.windows) for c in self.controls)

    def window(self, t: float) -> int:
        """The window of time ``t`` (seconds since the start)."""
        return min(int(t * self.windows // self.duration), self.windows - 1)

    def act(self, params: np.ndarray, t: float, state: np.ndarray) -> np.ndarray:
        n = len(self.controls)
        w = self.window(t)
        return params[w * n:(w + 1) * n]

    def __repr__(self) -> str:
        return f"Schedule({list(self.controls)}, windows={self.windows})"
