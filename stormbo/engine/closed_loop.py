r"""A policy acting during one SWMM run (the closed-loop part of the simulation side).

:func:`stormbo.engine.run.run` uses :class:`Control` when its task (a
:class:`~stormbo.engine.run.Task`) carries a policy
(:mod:`stormbo.control`); :class:`RunInfo` is what the policy's ``setup`` may ask the
engine. Imports numpy and ``swmm.toolkit`` only, like the rest of the simulation side.
"""

from __future__ import annotations

import copy
import datetime
from typing import Any

import numpy as np
from swmm.toolkit import shared_enum

from stormbo.engine.errors import PolicyError
from stormbo.engine.readings import LINK, NODE, getter, index, swmm
from stormbo.objectives import CLOCK, Reading

__all__ = ["Control", "RunInfo"]


class RunInfo:
    r"""What a policy may ask the engine once a run has started (:meth:`Policy.setup`).

    Attributes:
        start: The simulation's start (``datetime.datetime``).
        duration: Simulated seconds from the start to the end (``END_DATE``/``END_TIME``).
    """

    def __init__(self):
        get = swmm.simulation_get_datetime
        self.start = datetime.datetime(*get(shared_enum.TimeProperty.START_DATE.value))
        end = datetime.datetime(*get(shared_enum.TimeProperty.END_DATE.value))
        self.duration = (end - self.start).total_seconds()

    def full_depth(self, node: str) -> float:
        """SWMM's full depth of ``node`` in the model's units (a storage's or junction's
        maximum depth; for a junction declared 0, the engine's depth to its highest
        connected crown), as pyswmm's ``Node.full_depth``."""
        return swmm.node_get_parameter(index(NODE, node), shared_enum.NodeProperty.FULL_DEPTH.value)


class Control:
    r"""A policy acting on a run: once before the first routing step (``t = 0``, the
    initial state), then before the first step that follows a step at whose end SWMM's
    clock (whole seconds, as :data:`~stormbo.objectives.CLOCK`) first reaches or
    passes the next multiple of ``control_step``, on the state read after that step.

    The cheap float time ``swmm_step`` returns gates the exact clock: the clock is the
    elapsed time rounded to the second (measured within [-0.5, 0.501] s on gamma, theta
    and epsilon), so it cannot reach a multiple before the float time is a second short.
    """

    def __init__(self, task: Any, with_time: bool):
        self.policy = policy = copy.deepcopy(task.policy)  # a fresh policy every run (stateful rules too)
        policy.setup(RunInfo())
        self.name = getattr(policy, "name", type(policy).__name__)
        self.params = np.array(task.params, dtype=np.float64)
        self.links = tuple(policy.controls)
        self.indices = [index(LINK, link) for link in self.links]
        self.getters = [getter(Reading(*o)) for o in policy.observe]
        self.state = np.zeros(len(self.getters))
        self.clock = getter(CLOCK)
        self.dt = float(task.control_step)
        held = {link: v for link, v in task.settings.items() if link not in self.links}
        self.held = [(index(LINK, link), float(v)) for link, v in held.items()] if task.reapply else None
        self.events = [] if with_time else None  # (steps before, settings) for simulate's columns
        self.current: list[float] = []

    def act(self, t: float, steps: int) -> None:
        state = self.state
        for i, get in enumerate(self.getters):
            state[i] = get()
        try:
            out = self.policy.act(self.params, t, state)
            # plain floats, checked in Python: a few settings cost less than numpy's calls
            values = (out.reshape(-1) if isinstance(out, np.ndarray) else np.asarray(out, dtype=np.float64)).tolist()
            values = [float(v) for v in values]
        except Exception as exc:
            raise PolicyError(f"policy {self.name} failed at t = {t:g} s: {type(exc).__name__}: {exc}") from exc
        if len(values) != len(self.links):
            raise PolicyError(f"policy {self.name} returned {len(values)} settings at t = {t:g} s, "
                              f"one per control expected ({len(self.links)}: {list(self.links)})")
        set_target = swmm.link_set_target_setting
        for link, v in zip(self.links, values):
            if not 0.0 <= v <= 1.0:  # NaN too
                raise PolicyError(f"policy {self.name} set link {link!r} to {v!r} at t = {t:g} s: "
                                  "settings must lie in [0, 1]")
        for i, v in zip(self.indices, values):
            set_target(i, v)
        self.current = values
        if self.events is not None:
            self.events.append((steps, values))

    def wrap(self, step):
        """``swmm_step`` with the policy acting (and ``reapply``'s settings) before it."""
        self.act(0.0, 0)
        dt, clock, act = self.dt, self.clock, self.act
        next_time = dt
        gate = (next_time - 1.0) / 86_400.0  # in days, the unit swmm_step returns
        last, steps = 0.0, 0
        held, set_target = self.held, swmm.link_set_target_setting
        indices = self.indices

        def controlled_step():
            nonlocal next_time, gate, last, steps
            if last >= gate:
                now = clock()
                if now >= next_time:
                    act(now, steps)
                    next_time = (now // dt + 1.0) * dt
                    gate = (next_time - 1.0) / 86_400.0
            if held is not None:  # pystorms' loop: every setting again before every step
                for i, v in held:
                    set_target(i, v)
                for i, v in zip(indices, self.current):
                    set_target(i, v)
            last = step()
            steps += 1
            return last

        return controlled_step

    def targets(self, steps: int) -> dict[str, np.ndarray]:
        """The settings in effect during each step, ``{"target LINK": n_steps array}``."""
        starts = [s for s, _ in self.events] + [steps]
        values = np.array([v for _, v in self.events]).reshape(len(self.events), len(self.links))
        counts = np.diff(starts)
        return {f"target {link}": np.repeat(values[:, j], counts) for j, link in enumerate(self.links)}
