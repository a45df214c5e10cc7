r"""The closed-loop control contract: :class:`Policy`, and :class:`Static` (settings held).

A policy maps a decision ``params`` (``n_params`` numbers in [0, 1], what the optimizer
searches) to link settings over the run, from what it observes of the network::

    settings = policy.act(params, t, state)

called by :class:`~stormbo.envs.SWMMEnv` once after ``swmm_start`` (``t = 0``, the initial
state) and then at every control step. This module imports numpy only: policies travel to
the worker processes that run SWMM, so they must be picklable and torch-free.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from stormbo.engine.closed_loop import RunInfo

__all__ = ["Policy", "Static", "Observation"]

#: ``(kind, id, quantity)``, e.g. ``("node", "R1", "depth")``; ``(kind, id, "pollutant", name)``
#: for a concentration. Kinds and quantities: ``stormbo.engine.readings.QUANTITIES``.
Observation = tuple


class Policy:
    r"""A rule that sets the controlled links from what it observes, tuned by ``params``.

    Subclass it and define :meth:`act`; set ``controls``, ``observe`` and ``n_params`` in
    ``__init__`` (plain attributes, so the policy pickles). Example, a valve that opens
    fully once its basin is deeper than a tuned threshold::

        >>> class Threshold(Policy):
        ...     def __init__(self):
        ...         self.controls = ("OR1",)
        ...         self.observe = (("node", "SU1", "depth"),)
        ...         self.n_params = 1
        ...     def act(self, params, t, state):
        ...         return np.array([1.0 if state[0] > 4.0 * params[0] else 0.2])
        >>> env = SWMMEnv("my.inp", objective, policy=Threshold(), control_step=300.0)

    Timing (:class:`~stormbo.envs.SWMMEnv` runs it): ``act`` is called once after
    ``swmm_start``, before the first routing step, with ``t = 0`` and the initial state;
    then after each routing step at which the clock first reaches or passes the next
    multiple of the control step, on the state read after that step. Its settings take
    effect from the next routing step and are held until the next call.

    Attributes:
        controls: Ids of the links it sets (orifices, weirs, pumps, outlets), in the order
            of the settings ``act`` returns.
        observe: The ``(kind, id, quantity)`` tuples it reads, in the order of ``state``
            (kinds ``"link"``, ``"node"``, ``"system"``; quantities those of
            ``stormbo.engine.readings.QUANTITIES``, e.g. ``("link", "O1", "flow")``).
        n_params: Width of the decision; each parameter lies in [0, 1].
        control_step: Seconds between two calls of ``act``, or None to use the env's
            (``SWMMEnv(control_step=...)``, 900 s by default).
    """

    controls: tuple[str, ...] = ()
    observe: tuple[Observation, ...] = ()
    n_params: int = 0
    control_step: float | None = None

    def setup(self, run: RunInfo) -> None:
        r"""Called once per run, after ``swmm_start`` and before the first :meth:`act`, on
        the run's own copy of the policy (every run starts from a fresh copy of the policy
        as constructed, so state kept in attributes between calls of ``act`` starts anew).

        Args:
            run: What the engine tells at the start: ``run.duration`` (simulated seconds),
                ``run.start`` (a datetime) and ``run.full_depth(node)`` (SWMM's full depth
                of a node, the model's units). See ``stormbo.engine.closed_loop.RunInfo``.
        """

    def act(self, params: np.ndarray, t: float, state: np.ndarray) -> np.ndarray:
        r"""The settings to hold until the next control step.

        Args:
            params: The decision, ``n_params`` float64 values in [0, 1].
            t: Simulated seconds since the start, SWMM's clock in whole seconds (what
                ``Reading("system", "", "clock")`` reads): 0 at the first call.
            state: The observed values, ``len(observe)`` float64, in ``observe``'s order,
                read after the last routing step (the initial state at ``t = 0``). The
                array is reused between calls: copy it to keep it.

        Returns:
            ``len(controls)`` settings in [0, 1] (any sequence of numbers).
        """
        raise NotImplementedError(f"{type(self).__name__} must define act(params, t, state)")

    @property
    def param_names(self) -> tuple[str, ...]:
        """One name per parameter, for histories and tables (default ``param_0 ..``)."""
        return tuple(f"param_{j}" for j in range(self.n_params))

    @property
    def name(self) -> str:
        """How errors and tables name the policy (default: its class name; settable)."""
        return self.__dict__.get("_name", type(self).__name__)

    @name.setter
    def name(self, value: str) -> None:
        self.__dict__["_name"] = str(value)

    def __repr__(self) -> str:
        return f"{self.name}(controls={list(self.controls)}, n_params={self.n_params})"


class Static(Policy):
    r"""The paper's strategy: one setting per link, held from the first routing step.

    ``params`` are the settings themselves (``n_params = len(controls)``), applied after
    ``swmm_start`` and never changed; it observes nothing. ``SWMMEnv(inp, controls,
    objective)`` means ``SWMMEnv(inp, objective, policy=Static(controls))``, and both run
    exactly as the env did before policies existed (settings set once, no control steps:
    the env does not call ``act``, so a rule that changes settings subclasses
    :class:`Policy`, not ``Static``).

    Args:
        controls: Ids of the controlled links (one id as a string means that link).
    """

    def __init__(self, controls: Sequence[str] | str):
        if isinstance(controls, str):  # one link id, not its characters
            controls = [controls]
        self.controls = tuple(str(c) for c in controls)
        self.observe = ()
        self.n_params = len(self.controls)

    def act(self, params: np.ndarray, t: float, state: np.ndarray) -> np.ndarray:
        return np.asarray(params, dtype=np.float64)
