r"""The simulation side: one SWMM run at a time per process, torch-free.

- :mod:`~stormbo.engine.run`: :class:`Task` (plain data, picklable) -> :func:`run` -> :class:`Result`;
- :mod:`~stormbo.engine.readings`: what a run reads after every routing step;
- :mod:`~stormbo.engine.closed_loop`: a :class:`Policy` acting during a run;
- :mod:`~stormbo.engine.policy`: the policy contract (:class:`Policy`, :class:`Static`);
- :mod:`~stormbo.engine.inp`: reading and editing ``.inp`` text;
- :mod:`~stormbo.engine.pool`: the worker processes;
- :mod:`~stormbo.engine.errors`: :class:`SimulationError`, :class:`PolicyError`, :class:`SimulationTimeout`;
- :mod:`~stormbo.engine.export`: a decision written into an ``.inp`` that SWMM alone runs.

Workers import this package only (numpy and ``swmm.toolkit``), so they start small and fast.
"""

from stormbo.engine.errors import PolicyError, SimulationError, SimulationTimeout
from stormbo.engine.inp import read_network, resolve_inp
from stormbo.engine.policy import Observation, Policy, Static
from stormbo.engine.run import Result, Task, check_inp, run

__all__ = ["Observation", "Policy", "PolicyError", "Result", "SimulationError", "SimulationTimeout", "Static", "Task",
           "check_inp",
           "read_network", "resolve_inp", "run"]
