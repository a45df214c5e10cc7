r"""The errors of a SWMM run: :class:`SimulationError` (SWMM failed, or the process running it
died) and :class:`PolicyError` (a policy failed during a run)."""

from __future__ import annotations

from typing import Sequence

__all__ = ["SimulationError", "PolicyError"]


class SimulationError(RuntimeError):
    r"""SWMM failed, or the process running it died.

    Attributes:
        code: SWMM's error code (e.g. 200), or None when no code applies.
        messages: SWMM's error lines from the report file, e.g.
            ``["ERROR 211: invalid number abc at line 4 of [JUNC] section:"]``.
        settings: The link settings of the failed run, when known.
    """

    def __init__(self, message: str, code: int | None = None, messages: Sequence[str] = (),
                 settings: dict[str, float] | None = None):
        super().__init__(message)
        self.code = code
        self.messages = list(messages)
        self.settings = settings

    def __reduce__(self):  # keep the attributes across process boundaries
        return (type(self), (self.args[0], self.code, self.messages, self.settings))


class PolicyError(SimulationError):
    r"""A policy failed during a run: it raised, or returned a setting that is NaN, outside
    [0, 1] or of the wrong length. The message names the policy, the link and the time."""
