r"""Ax's default generation strategy as a peer (``ax-platform``).

Ax chooses the strategy itself from the search space: the centre of the bounds, a scrambled
Sobol design, then BoTorch (a ``SingleTaskGP`` with qLogNEI, Ax's "MBM" node). stormbo asks
its :class:`ax.api.client.Client` for one trial at a time and reports each result back
(:class:`~stormbo.optim.peers.base.Peer`).
"""

from __future__ import annotations

import logging
from contextlib import contextmanager
from typing import Any, Iterator

from stormbo.optim.evaluations import Evaluations
from stormbo.optim.peers.base import Peer

__all__ = ["Ax"]


class Ax(Peer):
    r"""Ax's ``Client`` with its default generation strategy, seeded (``random_seed``).

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``).
        budget: Number of evaluations.
        seed: Ax's ``random_seed`` (Sobol's scrambling and BoTorch's restarts).
        **kwargs: ``q`` as for :class:`~stormbo.optim.peers.base.Peer`; ``out``, ``resume``,
            ``progress``, ``initial_X`` as for :class:`~stormbo.optim.Optimizer`.
    """

    name = "ax"
    package, module = "ax-platform", "ax"
    accepts_initial_X = True  # attached as completed trials before Ax's first proposal

    @classmethod
    def require(cls) -> None:
        """Import Ax without its INFO line at import ("Ax SQL storage initialized ..."): Ax sets
        its loggers' levels while importing, so only a process-wide ``logging.disable`` for the
        length of the import silences it; the previous setting is restored."""
        previous = logging.root.manager.disable
        logging.disable(logging.INFO)
        try:
            super().require()
        finally:
            logging.disable(previous)

    @contextmanager
    def session(self, evaluations: Evaluations) -> Iterator[Any]:
        from ax.api.client import Client
        from ax.api.configs import RangeParameterConfig
        from ax.utils.common.logger import ROOT_STREAM_HANDLER

        level = ROOT_STREAM_HANDLER.level
        ROOT_STREAM_HANDLER.setLevel(logging.WARNING)  # Ax logs every trial at INFO
        try:
            client = Client(random_seed=self.seed)
            client.configure_experiment(
                parameters=[RangeParameterConfig(name=name, parameter_type="float", bounds=(low, high))
                            for name, low, high in self.space()],
                name="stormbo",
            )
            client.configure_optimization(objective="-y")  # minimize y
            for x, y in zip(evaluations.X, evaluations.y):  # initial_X: attached as completed trials
                index = client.attach_trial(parameters={f"x_{j}": float(v) for j, v in enumerate(x)})
                client.complete_trial(trial_index=index, raw_data={"y": float(y)})
            yield client
        finally:
            ROOT_STREAM_HANDLER.setLevel(level)

    def ask_batch(self, client: Any, evaluations: Evaluations, q: int) -> list[tuple[int, list[float]]]:
        """Ax's own batch: ``get_next_trials(max_trials=q)``, which may give fewer: its
        strategy moves from Sobol to BoTorch only once the Sobol trials are complete (it then
        warns, "q trials requested but only k could be generated"; the round is smaller)."""
        log = logging.getLogger("ax.api.client")
        log.addFilter(_fewer_trials)
        try:
            trials = client.get_next_trials(max_trials=q)
        finally:
            log.removeFilter(_fewer_trials)
        return [(index, [parameters[f"x_{j}"] for j in range(self.dim)]) for index, parameters in trials.items()]

    def ask(self, client: Any, evaluations: Evaluations) -> tuple[int, list[float]]:
        ((index, x),) = self.ask_batch(client, evaluations, 1)
        return index, x

    def tell(self, client: Any, index: int, y: float) -> None:
        client.complete_trial(trial_index=index, raw_data={"y": y})

    def info(self, client: Any) -> dict:
        return {"generation_strategy": client._generation_strategy.name}  # no public getter in Ax 1.x


def _fewer_trials(record: logging.LogRecord) -> bool:
    """Drop Ax's warning that a batch has fewer trials than asked (the round is smaller)."""
    return "could be generated" not in record.getMessage()
