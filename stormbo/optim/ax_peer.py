r"""Ax's default generation strategy as a peer (``ax-platform``, ``pip install -e ".[peers]"``).

Ax chooses the strategy itself from the search space: the centre of the bounds, a scrambled
Sobol design, then BoTorch (a ``SingleTaskGP`` with qLogNEI, Ax's "MBM" node). stormbo asks
its :class:`ax.api.client.Client` for one trial at a time and reports each result back.
"""

from __future__ import annotations

import logging
from importlib.metadata import version

from stormbo.optim.base import Objective, Optimizer
from stormbo.optim.evaluations import Evaluations


def _import_ax_quietly() -> None:
    """Import Ax without its INFO line at import ("Ax SQL storage initialized ..."): Ax sets
    its loggers' levels while importing, so only a process-wide ``logging.disable`` for the
    length of the import silences it; the previous setting is restored."""
    previous = logging.root.manager.disable
    logging.disable(logging.INFO)
    try:
        import ax  # noqa: F401
    except ImportError:  # pragma: no cover - depends on the install
        raise ImportError('the ax peer needs ax-platform: pip install -e ".[peers]"') from None
    finally:
        logging.disable(previous)


class Ax(Optimizer):
    r"""Ax's ``Client`` with its default generation strategy, seeded (``random_seed``).

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``).
        budget: Number of evaluations.
        seed: Ax's ``random_seed`` (Sobol's scrambling and BoTorch's restarts).
        **kwargs: ``out``, ``resume``, ``progress`` as for :class:`Optimizer`.
    """

    name = "ax"
    accepts_initial_X = True  # attached as completed trials before Ax's first proposal

    def __init__(self, objective: Objective, budget: int = 30, seed: int = 0, **kwargs):
        _import_ax_quietly()
        super().__init__(objective, budget, seed, **kwargs)

    def _optimize(self, evaluations: Evaluations) -> dict:
        from ax.api.client import Client
        from ax.api.configs import RangeParameterConfig
        from ax.utils.common.logger import ROOT_STREAM_HANDLER

        level = ROOT_STREAM_HANDLER.level
        ROOT_STREAM_HANDLER.setLevel(logging.WARNING)  # Ax logs every trial at INFO
        try:
            client = Client(random_seed=self.seed)
            lower, upper = self.bounds
            client.configure_experiment(
                parameters=[RangeParameterConfig(name=f"x_{j}", parameter_type="float",
                                                 bounds=(float(lower[j]), float(upper[j]))) for j in range(self.dim)],
                name="stormbo",
            )
            client.configure_optimization(objective="-y")  # minimize y
            for x, y in zip(evaluations.X, evaluations.y):  # initial_X: attached as completed trials
                index = client.attach_trial(parameters={f"x_{j}": float(v) for j, v in enumerate(x)})
                client.complete_trial(trial_index=index, raw_data={"y": float(y)})
            while evaluations.remaining > 0:
                ((index, parameters),) = client.get_next_trials(max_trials=1).items()
                (y,) = evaluations.evaluate([[parameters[f"x_{j}"] for j in range(self.dim)]])
                client.complete_trial(trial_index=index, raw_data={"y": float(y)})
            strategy = client._generation_strategy.name  # no public getter in Ax 1.x
        finally:
            ROOT_STREAM_HANDLER.setLevel(level)
        return {"package": "ax-platform", "version": version("ax-platform"), "generation_strategy": strategy}
