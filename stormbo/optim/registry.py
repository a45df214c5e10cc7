r"""The optimizers by name: ``OPTIMIZERS`` and :func:`make_optimizer`.

One table for the library, the harness and the command line: a name maps to a factory
``factory(objective, budget, seed, **options) -> Optimizer``. A factory imports its
optimizer's module only when called, so the table itself is cheap to import (no torch,
no Optuna) and a peer whose package is missing fails only when it is asked for.

Add an optimizer by adding a row (``OPTIMIZERS["mine"] = factory``).
"""

from __future__ import annotations

from typing import Any, Callable

from stormbo.optim.base import Optimizer
from stormbo.validation import choice


class LazyFactory:
    r"""``factory(objective, budget, seed, **options)``: imports ``module`` only when called
    and builds its class ``name`` (with ``fixed`` keyword arguments, e.g. a GA preset)."""

    def __init__(self, module: str, name: str, **fixed: Any):
        self.module, self.name, self.fixed = module, name, fixed

    def load(self) -> type[Optimizer]:
        """The optimizer's class (its module imported)."""
        from importlib import import_module

        return getattr(import_module(self.module), self.name)

    def __call__(self, objective: Any, budget: int, seed: int, **options: Any) -> Optimizer:
        return self.load()(objective, budget, seed, **self.fixed, **options)


Factory = Callable[..., Optimizer]

#: name -> ``factory(objective, budget, seed, **options)``; the names of ``stormbo optimize --optimizer``.
OPTIMIZERS: dict[str, Factory] = {
    "bo": LazyFactory("stormbo.optim.bo", "BayesianOptimization"),
    "ga": LazyFactory("stormbo.optim.ga", "GeneticAlgorithm", preset="real"),
    "ga-paper": LazyFactory("stormbo.optim.ga", "GeneticAlgorithm", preset="paper"),
    "random": LazyFactory("stormbo.optim.random_search", "RandomSearch"),
    "tpe": LazyFactory("stormbo.optim.peers.optuna", "TPE"),
    # risk-aware BO over a storm ensemble (an env with env.storms: uncertain-theta, uncertain-gamma)
    "risk-bo": LazyFactory("stormbo.optim.risk_bo", "RiskAwareBO"),
    # the peers (the `peers` extra): Optuna's GP sampler and CMA-ES, Ax, HEBO, SMAC3
    "optuna-gp": LazyFactory("stormbo.optim.peers.optuna", "OptunaGP"),
    "cmaes": LazyFactory("stormbo.optim.peers.optuna", "CMAES"),
    "ax": LazyFactory("stormbo.optim.peers.ax", "Ax"),
    "hebo": LazyFactory("stormbo.optim.peers.hebo", "HEBO"),
    "smac": LazyFactory("stormbo.optim.peers.smac", "SMAC"),
}


def make_optimizer(name: str, objective: Any, budget: int, seed: int, **options: Any) -> Optimizer:
    r"""An optimizer by its registry name.

    Args:
        name: A key of :data:`OPTIMIZERS` (``bo``, ``ga``, ``ga-paper``, ``random``, ``tpe``...).
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``); lower is better.
        budget: Number of evaluations.
        seed: Seed of the run.
        **options: The optimizer's keyword arguments (``out``, ``resume``, ``progress`` and
            its own, e.g. ``n_init`` for ``bo``).

    Returns:
        The optimizer, not yet run.
    """
    return OPTIMIZERS[choice(name, "optimizer", OPTIMIZERS)](objective, budget, seed, **options)
