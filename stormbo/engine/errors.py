r"""The errors of a SWMM run: :class:`SimulationError` (SWMM failed, or the process running it
died), :class:`PolicyError` (a policy failed during a run) and :class:`SimulationTimeout` (a run
took longer than its time limit)."""

from __future__ import annotations

from typing import Sequence

__all__ = ["SimulationError", "PolicyError", "SimulationTimeout"]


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


class SimulationTimeout(SimulationError):
    r"""A simulation ran longer than its time limit (``timeout=`` of
    :func:`stormbo.engine.pool.run_tasks`): on an env's own workers, the worker process running
    it was killed (and is replaced); on any other executor, the run was abandoned.

    The message names the decision, the limit and how to change it.

    Attributes:
        seconds: The time limit, in seconds of wall clock.
        settings: The link settings of the run that was stopped, when known.
        row: The run's position in its batch, when known.
    """

    def __init__(self, seconds: float, settings: dict[str, float] | None = None, row: int | None = None,
                 message: str | None = None):
        if message is None:
            message = (f"simulating {settings} ran longer than the timeout of {seconds:g} s and was stopped; "
                       "allow more time with the timeout= option (on the command line --timeout), "
                       "or timeout=None for no limit")
        super().__init__(message, settings=settings)
        self.seconds = seconds
        self.row = row

    def __reduce__(self):  # keep the attributes across process boundaries
        return (type(self), (self.seconds, self.settings, self.row, self.args[0]))
