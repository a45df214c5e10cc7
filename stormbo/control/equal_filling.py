r"""The pystorms authors' equal-filling controller: constant-flow openings drawn towards their
mean, and the most downstream weirs following a pollutant concentration.

The pystorms authors' epsilon controller (kLabUM/pystorms, branch ``dev``,
``baseline_controllers/epsilon/evaluate_baseline_controllers.py``): every 5 minutes,
compute the constant-flow openings ``u`` (:class:`~stormbo.control.ConstantFlow`, before
its floor), then::

    d = mean(u) - u                          # towards equal openings, hence equal filling
    d_i = k * (C - reference)                # for the feedback weirs (theirs: ISD001, ISD004,
                                             # ISD009, on the TSS at 001, reference 150 mg/L)
    u = clip(u + g * d, min_setting, 1)

so the dams fill alike, and the outlet dams release more while the water reaching the
plant is clean (``k < 0``). Without ``feedback`` every weir takes part in the averaging.

Parameters (the authors' order): the ``len(controls)`` heads as in ConstantFlow, then
``k`` (with feedback), then ``g``, mapped linearly from [0, 1]::

    k = feedback_gain[0] + (feedback_gain[1] - feedback_gain[0]) * p     (default [-0.1, 0])
    g = gain[0] + (gain[1] - gain[0]) * p                                (default [0, 3])

The authors searched k in [-0.1, -1e-4] and g in [0, 3]; their published values
(``v1/optimal_efd.txt`` k = -0.0108, g = 1.20; ``v1/optimal_efd_params.txt`` k = -0.0239,
g = 0.0301) lie inside.
"""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from stormbo.control.constant_flow import EPSILON_DAMS, ConstantFlow

__all__ = ["EqualFilling"]

#: epsilon's feedback: the outlet dams follow the TSS concentration at 001 (mg/L).
EPSILON_FEEDBACK = {"controls": ("ISD001", "ISD004", "ISD009"), "observe": ("node", "001", "pollutant", "TSS"),
                    "reference": 150.0}


class EqualFilling(ConstantFlow):
    r"""Constant-flow openings drawn towards their mean by a tuned gain; optionally some weirs
    follow a concentration instead (the pystorms authors' equal filling, see the module).

    ``n_params = len(controls) + 1`` (heads, g), ``+ 2`` with feedback (heads, k, g).

    Args:
        inp: The network's ``.inp`` (or ``"pystorms:NAME"``).
        controls: The weirs it sets, each downstream of a junction or storage unit.
        feedback: ``None``, or ``{"controls": weirs, "observe": (kind, id, "pollutant",
            name) or another observation, "reference": value}``: those weirs' ``d`` is
            ``k * (observed - reference)``.
        heads: ``(low, high)`` of the target heads.
        gain: ``(low, high)`` of ``g``.
        feedback_gain: ``(low, high)`` of ``k``.
        min_setting: The smallest opening it sets.
        control_step: Seconds between two actions.
    """

    def __init__(self, inp: str | os.PathLike, controls: Sequence[str] | str, feedback: dict | None = None,
                 heads: tuple[float, float] = (0.5, 5.0), gain: tuple[float, float] = (0.0, 3.0),
                 feedback_gain: tuple[float, float] = (-0.1, 0.0), min_setting: float = 0.09,
                 control_step: float = 300.0):
        super().__init__(inp, controls, heads=heads, min_setting=min_setting, control_step=control_step)
        self.gain_range = _range("gain", gain)
        self.feedback_range = _range("feedback_gain", feedback_gain)
        self.feedback_index: tuple[int, ...] = ()
        self.reference = None
        if feedback is not None:
            unknown = set(feedback) - {"controls", "observe", "reference"}
            if unknown or not {"controls", "observe", "reference"} <= set(feedback):
                raise ValueError("feedback needs exactly the keys controls, observe, reference; "
                                 f"got {sorted(feedback)}")
            fb = feedback["controls"]
            fb = [fb] if isinstance(fb, str) else list(fb)
            missing = [c for c in fb if c not in self.controls]
            if missing or not fb:
                raise ValueError(f"feedback controls {missing or fb} are not among the controls {list(self.controls)}")
            self.feedback_index = tuple(self.controls.index(c) for c in fb)
            self.reference = float(feedback["reference"])
            self.observe = self.observe + (tuple(feedback["observe"]),)
        self.n_params = len(self.controls) + (2 if self.feedback_index else 1)

    @property
    def param_names(self) -> tuple[str, ...]:
        """``"ISD001 head"``, ... one per dam, then ``"k"`` (with feedback) and ``"g"``."""
        return tuple(f"{c} head" for c in self.controls) + (("k",) if self.feedback_index else ()) + ("g",)

    @classmethod
    def epsilon(cls, **kwargs) -> "EqualFilling":
        """The controller on pystorms' epsilon: dams ISD001..ISD011, ISD001, ISD004 and ISD009
        following the TSS at 001 around 150 mg/L (13 parameters)."""
        return cls("pystorms:epsilon", EPSILON_DAMS, feedback=EPSILON_FEEDBACK, **kwargs)

    def gains(self, params: np.ndarray) -> tuple[float | None, float]:
        """``(k, g)`` of a decision (``k`` None without feedback)."""
        params = np.asarray(params, dtype=np.float64)
        g = _map(self.gain_range, params[-1])
        k = _map(self.feedback_range, params[-2]) if self.feedback_index else None
        return k, g

    def params_of(self, heads: Sequence[float], g: float, k: float | None = None) -> np.ndarray:
        r"""The params in [0, 1] that mean these heads and gains (the inverse map).

        Raises:
            ValueError: A value outside its range, or ``k`` given (or missing) against
                the feedback.
        """
        if (k is None) == bool(self.feedback_index):
            raise ValueError("k is the feedback gain: give it exactly when the controller has feedback")
        tail = ([_unmap("feedback_gain", self.feedback_range, k)] if self.feedback_index else [])
        return np.concatenate([self.params_of_heads(heads), tail, [_unmap("gain", self.gain_range, g)]])

    def act(self, params: np.ndarray, t: float, state: np.ndarray) -> np.ndarray:
        n = len(self.controls)
        k, g = self.gains(params)
        u = self.openings(self.heads(params), state[:n])
        diff = np.mean(u) - u
        for i in self.feedback_index:
            diff[i] = k * (state[n] - self.reference)
        u = u + g * diff
        return np.minimum(np.maximum(u, self.min_setting), 1.0)

    def __repr__(self) -> str:
        text = super().__repr__()[:-1]
        if self.feedback_index:
            fb = [self.controls[i] for i in self.feedback_index]
            text += f", feedback={fb} on {self.observe[-1]} around {self.reference:g}"
        return text + ")"


def _range(name: str, bounds: tuple[float, float]) -> tuple[float, float]:
    low, high = (float(b) for b in bounds)
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise ValueError(f"{name} must be (low, high) with low < high, got {bounds!r}")
    return low, high


def _map(bounds: tuple[float, float], p: float) -> float:
    return float(bounds[0] + (bounds[1] - bounds[0]) * p)


def _unmap(name: str, bounds: tuple[float, float], value: float) -> float:
    if not bounds[0] <= value <= bounds[1]:
        raise ValueError(f"{name} {value:g} outside [{bounds[0]:g}, {bounds[1]:g}]")
    return (value - bounds[0]) / (bounds[1] - bounds[0])
