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


def _bo(objective, budget: int, seed: int, **options) -> Optimizer:
    from stormbo.optim.bo import BayesianOptimization

    return BayesianOptimization(objective, budget, seed, **options)


def _ga(objective, budget: int, seed: int, **options) -> Optimizer:
    from stormbo.optim.ga import GeneticAlgorithm

    return GeneticAlgorithm(objective, budget, seed, preset="real", **options)


def _ga_paper(objective, budget: int, seed: int, **options) -> Optimizer:
    from stormbo.optim.ga import GeneticAlgorithm

    return GeneticAlgorithm(objective, budget, seed, preset="paper", **options)


def _random(objective, budget: int, seed: int, **options) -> Optimizer:
    from stormbo.optim.random_search import RandomSearch

    return RandomSearch(objective, budget, seed, **options)


def _tpe(objective, budget: int, seed: int, **options) -> Optimizer:
    from stormbo.optim.optuna_samplers import TPE

    return TPE(objective, budget, seed, **options)


def _optuna_gp(objective, budget: int, seed: int, **options) -> Optimizer:
    from stormbo.optim.optuna_samplers import OptunaGP

    return OptunaGP(objective, budget, seed, **options)


def _cmaes(objective, budget: int, seed: int, **options) -> Optimizer:
    from stormbo.optim.optuna_samplers import CMAES

    return CMAES(objective, budget, seed, **options)


def _ax(objective, budget: int, seed: int, **options) -> Optimizer:
    from stormbo.optim.ax_peer import Ax

    return Ax(objective, budget, seed, **options)


def _hebo(objective, budget: int, seed: int, **options) -> Optimizer:
    from stormbo.optim.hebo_peer import HEBO

    return HEBO(objective, budget, seed, **options)


def _smac(objective, budget: int, seed: int, **options) -> Optimizer:
    from stormbo.optim.smac_peer import SMAC

    return SMAC(objective, budget, seed, **options)


Factory = Callable[..., Optimizer]

#: name -> factory(objective, budget, seed, **options); the names of ``stormbo optimize --optimizer``.
OPTIMIZERS: dict[str, Factory] = {
    "bo": _bo,
    "ga": _ga,
    "ga-paper": _ga_paper,
    "random": _random,
    "tpe": _tpe,
    # the peers (the `peers` extra): Optuna's GP sampler and CMA-ES, Ax, HEBO, SMAC3
    "optuna-gp": _optuna_gp,
    "cmaes": _cmaes,
    "ax": _ax,
    "hebo": _hebo,
    "smac": _smac,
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
    if name not in OPTIMIZERS:
        raise ValueError(f"unknown optimizer {name!r}; one of {', '.join(OPTIMIZERS)}")
    return OPTIMIZERS[name](objective, budget, seed, **options)
