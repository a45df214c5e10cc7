r"""``SWMMEnv``: a SWMM network as a black-box function ``f(X) -> performance``.

A decision is one setting in [0, 1] per controlled link (orifice, weir, pump or outlet),
applied once after ``swmm_start``, before the first routing step, and held for the whole
run: the paper's control strategy, set before the storm (set again before every step where
SWMM would switch the link itself: see ``overridden``). Lower performance is better.
With a ``policy`` (:mod:`stormbo.control`) the decision is instead the parameters of a
rule that sets the links during the run from what it observes (closed-loop control).

Simulations run in worker processes (one simulation at a time per process: SWMM has
global state), by default on a pool the env owns; any ``concurrent.futures.Executor``
(e.g. ``dask.distributed.Client.get_executor()``) can be passed instead.
"""

from __future__ import annotations

import dataclasses
import os
from concurrent.futures import Executor
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from stormbo.engine.inp import private_copy, read_network, resolve_inp, self_contained, set_option
from stormbo.engine.policy import Policy, Static
from stormbo.engine.pool import Workers, as_executor, check_timeout, run_tasks
from stormbo.engine.run import Result, Task, check_inp
from stormbo.envs.checks import (
    by_name,
    check_decisions,
    check_fixed,
    check_overridden,
    check_policy,
    check_reading,
    check_settable,
)
from stormbo.envs.decision import OneDecision
from stormbo.envs.summary import flooding_outside
from stormbo.objectives import Objective, Reading
from stormbo.objectives.units import SYSTEMS
from stormbo.validation import integer

if TYPE_CHECKING:  # pragma: no cover
    import torch

#: ``callback(row, value, seconds)``, called as each simulation of a batch finishes.
Callback = Callable[[int, float, float], None]


class SWMMEnv(OneDecision):
    r"""Any SWMM ``.inp`` with controlled links and an objective, as ``f(X)``.

    Example:
        >>> from stormbo.envs import SWMMEnv
        >>> from stormbo.objectives import FlowExceedance, Flooding
        >>> env = SWMMEnv("my.inp", controls=["OR1", "OR2"],
        ...               objective=FlowExceedance("C5", 2.0) + Flooding("J3", 1e3))
        >>> Y = env(torch.rand(8, 2, dtype=torch.double))  # 8 x 1, lower is better

    Args:
        inp: Path of the ``.inp`` file (read, never written), or ``"pystorms:NAME"`` for a
            network shipped with pystorms.
        controls: Ids of the controlled links (orifices, weirs, pumps, outlets); the
            decision has one setting in [0, 1] for each, in this order, held for the whole
            run: ``policy=Static(controls)``. Give ``controls`` or ``policy``, not both.
        objective: A sum of terms from :mod:`stormbo.objectives`; lower is better.
            ``SWMMEnv(inp, objective, policy=...)`` also works (the second argument is
            then the objective).
        fixed: ``{link id: setting}`` held for other links (e.g. valves left fully open).
        record: Extra readings that :meth:`simulate` returns (default: the depth of the
            node upstream of each controlled link, i.e. the basins).
        name: A short name for tables and plots.
        max_workers: Size of the env's own process pool (default: the number of cores);
            0 runs the simulations in this process, one after another (e.g. inside a Dask
            worker, which is itself one process per simulation).
        threads: SWMM's ``THREADS`` for the runs (default 1: the env runs one simulation per
            process, several in parallel, where more threads only compete for the cores;
            ``benchmarks/threads.py`` measures it); ``None`` keeps the file's own. When it
            differs from the file's, the runs use a private copy with ``THREADS`` set
            (``self.inp`` stays the file you gave, ``self.run_inp`` is the copy).
        policy: A :class:`stormbo.control.Policy` that sets its links during the run
            from what it observes; the decision is its ``n_params`` parameters in [0, 1]
            (``env.dim``). It acts once after ``swmm_start``, before the first routing
            step (``t = 0``, the initial state), then after each routing step at which
            SWMM's clock (whole seconds since the start, as ``objectives.CLOCK`` reads it)
            first reaches or passes the next multiple of ``control_step``, on the state
            read after that step; its settings take effect from the next routing step.
            A NaN or a setting outside [0, 1] is a ``PolicyError`` naming the policy,
            the link and the time. ``fixed`` links are held as with ``controls``.
        control_step: Seconds between control steps (default: the policy's own
            ``control_step``, else 900 s). Ignored by ``Static``.
        overridden: What to do with a controlled or fixed link that SWMM would switch by
            itself during the run (``Network.overrides``). ``None`` (default): hold a
            pump's decision against its start-up/shut-off depths by setting it again
            before every routing step (pystorms' loop; SWMM's switch then does not carry into
            the next step, though SWMM switches again inside each step whose depth calls for
            it), and refuse a link that a ``[CONTROLS]`` rule sets, with an error naming
            the link and the rule (SWMM applies rules inside each step, after the setting,
            so a rule wins at every step its condition holds: re-applying cannot hold
            against it). ``"hold"``: re-apply against rules too (the decision then holds
            at the steps where no rule acts on the link). ``"refuse"``: refuse both.
        continuity_threshold: A run whose flow-routing continuity error exceeds this many
            percent (in absolute value; default 10) is flagged (:meth:`report`,
            :meth:`simulate`'s ``attrs``, the optimizers' history).
        units: The system of what :meth:`summary` and the command line show: ``"US"`` (ft,
            ft3, cfs) or ``"SI"`` (m, m3, cms); default None: the model's own (from its
            ``FLOW_UNITS``, flows in that unit). The objective stays in the model's units
            (its thresholds are): ``env.performance_unit``.
        timeout: The most wall-clock seconds one simulation may take (default None: no
            limit). A run past it raises :class:`~stormbo.engine.errors.SimulationTimeout`
            naming the decision; its worker process is killed and replaced, the batch's
            finished runs are kept (an optimizer's run is saved and can be resumed). Needs
            worker processes (``max_workers >= 1``); on an executor of your own (Dask) it is
            best effort (:func:`~stormbo.engine.pool.run_tasks`).
        executor: Where every simulation of the env runs instead of its own processes: a
            ``concurrent.futures.Executor`` or a Dask client (``distributed.Client``: its
            ``get_executor()``, each simulation a task of the cluster, carrying the network's
            text: its workers need not see the file, unless it names files of its own;
            one task at a time a worker, e.g. ``--nthreads 1``). A call's own ``executor=`` still wins. A worker lost mid-run is
            Dask's to retry elsewhere; a scheduler that goes away cancels the tasks, which is a
            ``SimulationError`` (an optimizer's finished evaluations are saved). Not sent
            along when the env goes to another process.
    """

    def __init__(
        self,
        inp: str | os.PathLike,
        controls: Sequence[str] | None = None,
        objective: Objective | None = None,
        fixed: dict[str, float] | None = None,
        record: Sequence[Reading] | None = None,
        name: str | None = None,
        max_workers: int | None = None,
        threads: int | None = 1,
        policy: Policy | None = None,
        control_step: float | None = None,
        overridden: str | None = None,
        continuity_threshold: float = 10.0,
        units: str | None = None,
        timeout: float | None = None,
        executor: Any = None,
    ):
        if isinstance(controls, Objective) and objective is None:  # SWMMEnv(inp, objective, policy=...)
            controls, objective = None, controls
        if policy is None:
            if controls is None:
                raise ValueError("give controls (links whose settings are held) or a policy (stormbo.control)")
            policy = Static(controls)
        elif controls is not None:
            raise ValueError("give controls or a policy, not both (controls=[...] means policy=Static(controls))")
        if not isinstance(policy, Policy):
            raise TypeError(f"policy must be a stormbo.control.Policy, got {type(policy).__name__}")
        self.policy = policy
        #: The settings are held from the first step (``Static``): run exactly as without policies.
        self.held = isinstance(policy, Static)
        controls = policy.controls
        self.control_step = check_policy(policy, control_step, self.held)
        self.inp = str(inp)
        path = Path(resolve_inp(self.inp))
        if not path.is_file():
            raise FileNotFoundError(f"SWMM input file not found: {path}")
        network = read_network(path)
        self.network = network
        threads = integer(threads, "threads", none=True)
        self.run_inp = self.inp  #: what the runs read: the file, or a private copy with THREADS set
        if threads is not None and network.threads != threads:
            self.run_inp = private_copy(self.inp, lambda lines: set_option(lines, "THREADS", str(threads)), self)
        if isinstance(controls, str):  # one link id, not its characters
            controls = [controls]
        self.controls: tuple[str, ...] = tuple(str(c) for c in controls)
        if not self.controls:
            raise ValueError("controls is empty: name at least one link to control")
        if len(set(self.controls)) != len(self.controls):
            raise ValueError(f"controls has repeated links: {list(self.controls)}")
        self.fixed = {str(k): float(v) for k, v in (fixed or {}).items()}
        if not isinstance(objective, Objective):
            raise TypeError(f"objective must be built from stormbo.objectives terms, got {type(objective).__name__}")
        self.objective = objective
        if record is None:
            basins = [network.link_nodes[c][0] for c in self.controls if c in network.link_nodes]
            record = [Reading("node", b, "depth") for b in dict.fromkeys(basins)]
        self.record = tuple(dict.fromkeys(list(objective.readings) + list(record)))
        try:
            for link in self.controls + tuple(self.fixed):
                check_settable(network, link, path.name)
            for reading in self.record + objective.final_readings + tuple(Reading(*o) for o in policy.observe):
                check_reading(network, reading, path.name)
        except ValueError:
            check_inp(path)  # an unknown id in an invalid file: say the file is invalid (SWMM's words)
            raise
        for link, setting in self.fixed.items():
            if link in self.controls:
                raise ValueError(f"link {link!r} is both controlled and fixed")
            check_fixed(network, link, setting)
        #: Whether the settings are set again before every routing step (SWMM would switch a link itself).
        self.reapply = check_overridden(network, self.controls + tuple(self.fixed), overridden, path.name)
        self.overridden = overridden
        if not (isinstance(continuity_threshold, (int, float)) and continuity_threshold >= 0.0):
            raise ValueError(f"continuity_threshold must be a percentage >= 0, got {continuity_threshold!r}")
        self.continuity_threshold = float(continuity_threshold)
        if units is not None and str(units).upper() not in SYSTEMS:
            raise ValueError(f"units must be one of {', '.join(SYSTEMS)} (or None: the model's own), got {units!r}")
        self.units = None if units is None else str(units).upper()
        self.name = name or path.stem
        max_workers = integer(max_workers, "max_workers", low=0, none=True)
        self.max_workers = (os.cpu_count() or 1) if max_workers is None else max_workers
        foreign = as_executor(executor)
        self._workers = Workers(self.max_workers, foreign)  #: the env's own worker processes, or the executor given
        self._texts: dict[str, str | None] = {}  #: the networks' texts shipped to a caller's executor, by path
        self.timeout = check_timeout(timeout, self.max_workers, foreign)

    # --- the call contract ---------------------------------------------------------------

    @property
    def dim(self) -> int:
        """Width ``d`` of a decision: the policy's ``n_params`` (the number of controlled
        links for ``controls=[...]``)."""
        return self.policy.n_params

    @property
    def decision_names(self) -> tuple[str, ...]:
        """The names of the decision's ``d`` columns: the controlled links (settings held), or the
        policy's ``param_names`` (e.g. ``"O1 window 1"``; ``param_0 ..`` by default)."""
        return self.controls if self.held else tuple(self.policy.param_names)

    @property
    def bounds(self) -> torch.Tensor:
        """``2 x d`` double tensor: settings lie in [0, 1]."""
        import torch

        return torch.stack([torch.zeros(self.dim), torch.ones(self.dim)]).to(torch.double)

    def __call__(self, X: ArrayLike | torch.Tensor) -> torch.Tensor:
        r"""Performance of each decision (lower is better).

        Args:
            X: ``n x d`` (or ``d``) array or tensor of settings inside ``bounds``.

        Returns:
            ``n x 1`` double tensor.
        """
        return self.evaluate(X)

    def evaluate(self, X: ArrayLike | torch.Tensor, executor: Executor | None = None,
                 callback: Callback | None = None) -> torch.Tensor:
        r"""Like ``env(X)``, on any ``concurrent.futures.Executor``.

        Args:
            X: ``n x d`` (or ``d``) array or tensor of settings inside ``bounds``.
            executor: Where to run the simulations (default: the env's process pool).
            callback: Called as ``callback(i, value, seconds)`` as soon as row ``i``
                finishes (in completion order), e.g. to persist it.

        Returns:
            ``n x 1`` double tensor of performance.

        Raises:
            ValueError: ``X`` has NaN/inf, values outside the bounds, or the wrong shape
                (before any simulation starts).
            SimulationError: SWMM failed or a worker died; ``row`` and ``settings`` name
                the failed decision, ``completed`` maps the rows that finished to their
                values (the other rows are collected before the error is raised).
        """
        import torch

        values = self.values(X, executor=executor, callback=callback)
        return torch.tensor(values, dtype=torch.double).reshape(-1, 1)

    def values(self, X: ArrayLike | torch.Tensor, executor: Executor | None = None,
               callback: Callback | None = None,
               result_callback: Callable[[int, Result], None] | None = None) -> np.ndarray:
        """Like :meth:`evaluate`, as an ``n`` numpy array (no torch needed).
        ``result_callback(i, result)``, if given, receives each row's whole
        :class:`~stormbo.engine.run.Result` (its continuity errors too) as it finishes."""
        x = self.check(X)

        def report(i: int, r: Result) -> None:
            if callback is not None:
                callback(i, r.value, r.seconds)
            if result_callback is not None:
                result_callback(i, r)

        both = callback is None and result_callback is None
        results = self._run([self._task(row) for row in x], executor, None if both else report)
        return np.array([r.value for r in results], dtype=np.float64)

    @property
    def performance_unit(self) -> str:
        """The unit of the performance in this model (``objective.unit``), e.g. ``"ft3"``, ``"penalty"``."""
        return Objective.unit(self.objective, self.network.flow_units)  # a one-term objective's weight too

    def flooding_outside(self, result: Result) -> dict[str, float]:
        """``{node: volume}`` (model's volume unit) of a run's flooding at nodes the objective does not charge."""
        return flooding_outside(self.objective, result.flooded)

    @property
    def term_names(self) -> tuple[str, ...]:
        """The names of the objective's ``n_terms`` terms, the columns of :meth:`terms`."""
        return self.objective.term_names

    def terms(self, X: ArrayLike | torch.Tensor, executor: Executor | None = None) -> np.ndarray:
        r"""Each term of the objective for each decision, from one simulation per decision.

        Args:
            X: ``n x d`` (or ``d``) array or tensor of settings inside ``bounds``.
            executor: Where to run the simulations (default: the env's process pool).

        Returns:
            ``n x n_terms`` float64 array (columns named by :attr:`term_names`); each row
            sums (``Objective.total``, left to right) to that decision's ``env(X)``. The
            same terms reach :meth:`values`' ``result_callback`` as ``result.terms``.
        """
        x = self.check(X)
        results = self._run([self._task(row) for row in x], executor)
        return np.array([r.terms for r in results], dtype=np.float64).reshape(len(x), len(self.term_names))

    def check(self, X: ArrayLike | torch.Tensor | Mapping[str, float]) -> np.ndarray:
        r"""Validate decisions (``n x d``, ``d``, or one as ``{name: value}`` over :attr:`decision_names`,
        e.g. ``{"O1": 0.3, "O2": 1.0}``) and return them as an ``n x d`` float64 array.

        Raises:
            ValueError: naming the problem: rank, width, NaN/inf, a value outside [0, 1], a name.
        """
        X = by_name(X, self.decision_names, self.name) if isinstance(X, Mapping) else X
        return check_decisions(X, self.dim, list(self.controls) if self.held else None, self.name, self.policy.name)

    # --- plumbing ---------------------------------------------------------------------------

    def _task(self, row: np.ndarray) -> Task:
        settings = dict(self.fixed)
        if not self.held:
            return Task(self.run_inp, settings, self.objective, policy=self.policy, params=tuple(row.tolist()),
                        control_step=self.control_step)
        settings.update(zip(self.controls, row.tolist()))
        return Task(self.run_inp, settings, self.objective)

    def _run(self, tasks: list[Task], executor: Executor | None, callback=None) -> list[Result]:
        if not tasks:
            return []
        if self.reapply:  # hold the decision against SWMM's own switching (see ``overridden``)
            tasks = [dataclasses.replace(t, reapply=True) for t in tasks]
        if executor is not None:
            return run_tasks(self._shipped(tasks), executor, callback, timeout=self.timeout)
        if self._workers.foreign is not None:
            return run_tasks(self._shipped(tasks), self._workers.foreign, callback, timeout=self.timeout)
        return run_tasks(tasks, self._workers.executor(), callback, self._workers, timeout=self.timeout)

    def _shipped(self, tasks: list[Task]) -> list[Task]:
        """The tasks for an executor of the caller's, which may run them on other machines:
        each carries its network's text (read at the first call), so no worker reads our files,
        unless the network names files of its own (rain or inflow files, a ``[FILES]`` entry),
        which the workers must then read where the network says."""
        texts = self._texts
        for task in tasks:
            if task.inp not in texts:
                text = Path(resolve_inp(task.inp)).read_text()
                texts[task.inp] = text if self_contained(text.splitlines()) else None
        return [dataclasses.replace(t, inp_text=texts[t.inp]) for t in tasks]

    def close(self) -> None:
        """Stop the env's worker processes (a later call starts new ones)."""
        self._workers.close()

    def __enter__(self) -> SWMMEnv:
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self) -> str:
        if not self.held:
            return f"{type(self).__name__}(name={self.name!r}, policy={self.policy!r})"
        return f"{type(self).__name__}(name={self.name!r}, controls={list(self.controls)})"
