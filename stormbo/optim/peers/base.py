r"""What every peer shares: :class:`Peer`, another package's optimizer driven by ask / tell
through stormbo's evaluation path.

- The import guard (:meth:`Peer.require`): a missing package is an ``ImportError`` naming it
  and the install command, raised when the peer is built, not when stormbo is imported.
- The search space (:meth:`Peer.space`): one float parameter ``x_j`` per decision variable,
  on its bounds.
- The loop: the decisions of ``initial_X`` (if any) told to the peer's optimizer first
  (:meth:`Peer.session`), then until the budget is spent: :meth:`Peer.ask` a decision,
  evaluate it (:class:`~stormbo.optim.evaluations.Evaluations`: bounds, persistence, replay),
  :meth:`Peer.tell` the result; with ``q > 1``, ``q`` decisions asked (:meth:`Peer.ask_batch`),
  simulated together and told. A peer is deterministic given its seed and what it has been
  told, so a resumed run replays.
- The package's version, recorded in the result's ``info`` (``package``, ``version``), with
  what the peer adds (:meth:`Peer.info`).
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import version
from typing import Any, ContextManager

import numpy as np

from stormbo.optim.base import BlackBox, Optimizer
from stormbo.optim.evaluations import Evaluations
from stormbo.validation import integer

__all__ = ["Peer"]


class Peer(Optimizer):
    r"""Base of the peers: a package's optimizer asked one decision at a time.

    Subclasses name their ``package`` and ``module`` and implement :meth:`session`,
    :meth:`ask` and :meth:`tell`.

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``).
        budget: Number of evaluations.
        seed: Seed of the peer's optimizer.
        q: Decisions asked (and simulated in parallel) per round (default 1: one at a time).
        **kwargs: ``out``, ``resume``, ``progress``, ``initial_X`` as for :class:`Optimizer`
            (``initial_X`` where ``accepts_initial_X``).
    """

    #: The distribution whose version the result records (e.g. ``"optuna"``).
    package = ""
    #: The module the import guard imports (e.g. ``"optuna"``).
    module = ""
    #: How to install it.
    install = 'pip install -e ".[peers]"'

    def __init__(self, objective: BlackBox, budget: int = 30, seed: int = 0, q: int = 1, **kwargs: Any):
        self.require()
        super().__init__(objective, budget, seed, **kwargs)
        self.q = integer(q, "q")

    def config(self) -> dict:
        return {**super().config(), **({"q": self.q} if self.q > 1 else {})}  # q = 1: the run.json of before

    @classmethod
    def require(cls) -> None:
        """Import the peer's package, or raise an ``ImportError`` that says how to install it."""
        try:
            import_module(cls.module)
        except ImportError:
            raise ImportError(f"the {cls.name} peer needs {cls.package}: {cls.install}") from None

    def space(self) -> list[tuple[str, float, float]]:
        """The search space: ``(name, lower, upper)`` of each decision variable, ``x_0 .. x_{d-1}``."""
        lower, upper = self.bounds
        return [(f"x_{j}", float(lower[j]), float(upper[j])) for j in range(self.dim)]

    def session(self, evaluations: Evaluations) -> ContextManager[Any]:  # pragma: no cover
        """A context manager giving the peer's optimizer for this run, told the evaluations made
        so far (``initial_X``), set up (and its package's logging quieted) for the loop."""
        raise NotImplementedError

    def ask(self, state: Any, evaluations: Evaluations) -> tuple[Any, Any]:  # pragma: no cover
        """The next decision: ``(trial, x)``, the peer's handle of it and ``d`` values."""
        raise NotImplementedError

    def ask_batch(self, state: Any, evaluations: Evaluations, q: int) -> list[tuple[Any, Any]]:
        """The next ``q`` decisions, ``[(trial, x), ...]``, before any is told: :meth:`ask` ``q``
        times (a package with a batch proposal of its own overrides this)."""
        return [self.ask(state, evaluations) for _ in range(q)]

    def tell(self, state: Any, trial: Any, y: float) -> None:  # pragma: no cover
        """Report the performance ``y`` of the decision of ``trial``."""
        raise NotImplementedError

    def info(self, state: Any) -> dict:
        """Plain data of the run beside the package and its version (e.g. Ax's strategy)."""
        return {}

    def _optimize(self, evaluations: Evaluations) -> dict:
        with self.session(evaluations) as state:
            while evaluations.remaining > 0:
                asked = self.ask_batch(state, evaluations, evaluations.batch(self.q))
                if not asked:  # pragma: no cover - a package's bug
                    raise RuntimeError(f"{self.name} proposed no decision after {evaluations.n} evaluations")
                y = evaluations.evaluate(np.array([np.asarray(x, dtype=np.float64) for _, x in asked]))
                for (trial, _), value in zip(asked, y):
                    self.tell(state, trial, float(value))
            extra = self.info(state)
        return {"package": self.package, "version": version(self.package), **extra}
