r"""Optuna's samplers as peers: TPE, the Gaussian-process sampler and CMA-ES.

Each asks Optuna's study for one decision at a time (``study.ask``), evaluates it and tells the
study the result (:class:`~stormbo.optim.peers.base.Peer`). Optuna logs each trial at INFO and,
on importing its GP sampler without the optional greenlet, a warning that it falls back to its
sequential L-BFGS-B (the same search, slower): neither is the user's to act on, so a run sets
Optuna's verbosity to ERROR and restores the caller's after.
"""

from __future__ import annotations

import warnings
from contextlib import contextmanager
from importlib.metadata import version
from typing import Any, Iterator

from stormbo.optim.base import BlackBox
from stormbo.optim.evaluations import Evaluations
from stormbo.optim.peers.base import Peer
from stormbo.validation import integer

__all__ = ["CMAES", "OptunaGP", "OptunaSampler", "TPE"]


class OptunaSampler(Peer):
    r"""Base of the Optuna peers: a study minimized one trial at a time.

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``).
        budget: Number of evaluations.
        seed: Seed of the sampler.
        **kwargs: ``out``, ``resume``, ``progress``, ``initial_X`` as for :class:`~stormbo.optim.Optimizer`.
    """

    name = "optuna"
    package = module = "optuna"
    accepts_initial_X = True  # told to the study as finished trials, from which the sampler learns

    def sampler(self) -> Any:
        """The seeded ``optuna.samplers.BaseSampler`` of this peer."""
        raise NotImplementedError  # pragma: no cover

    @contextmanager
    def session(self, evaluations: Evaluations) -> Iterator[Any]:
        import optuna

        verbosity = optuna.logging.get_verbosity()
        optuna.logging.set_verbosity(optuna.logging.ERROR)
        try:
            study = optuna.create_study(direction="minimize", sampler=self.sampler())
            space = {name: optuna.distributions.FloatDistribution(low, high) for name, low, high in self.space()}
            for x, y in zip(evaluations.X, evaluations.y):  # initial_X: told to the study as finished trials
                study.add_trial(optuna.trial.create_trial(params={f"x_{j}": float(v) for j, v in enumerate(x)},
                                                          distributions=space, value=float(y)))
            yield study
        finally:
            optuna.logging.set_verbosity(verbosity)

    def ask(self, study: Any, evaluations: Evaluations) -> tuple[Any, list[float]]:
        trial = study.ask()
        return trial, [trial.suggest_float(name, low, high) for name, low, high in self.space()]

    def tell(self, study: Any, trial: Any, y: float) -> None:
        study.tell(trial, y)


class TPE(OptunaSampler):
    r"""Tree-structured Parzen estimator (``optuna.samplers.TPESampler``), ``n_startup``
    random decisions first (Optuna's default: 10).

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``).
        budget: Number of evaluations.
        seed: Seed of the sampler.
        n_startup: Random decisions before TPE takes over.
        **kwargs: ``out``, ``resume``, ``progress``, ``initial_X`` as for :class:`~stormbo.optim.Optimizer`.
    """

    name = "tpe"

    def __init__(self, objective: BlackBox, budget: int = 30, seed: int = 0, n_startup: int = 10, **kwargs: Any):
        super().__init__(objective, budget, seed, **kwargs)
        self.n_startup = integer(n_startup, "n_startup", 0)

    def config(self) -> dict:
        return {**super().config(), "n_startup": self.n_startup}

    def sampler(self) -> Any:
        import optuna

        return optuna.samplers.TPESampler(seed=self.seed, n_startup_trials=self.n_startup)

    def info(self, study: Any) -> dict:
        return {"n_startup": self.n_startup}


class OptunaGP(OptunaSampler):
    r"""Optuna's Gaussian-process sampler (``optuna.samplers.GPSampler``) with
    ``deterministic_objective=True`` (a simulation repeated gives the same value), its
    defaults otherwise (10 random decisions first, log EI).
    """

    name = "optuna-gp"

    def sampler(self) -> Any:
        import optuna

        with warnings.catch_warnings():  # the argument is experimental in Optuna; we ask for it
            warnings.filterwarnings("ignore", message=".*deterministic_objective",
                                    category=optuna.exceptions.ExperimentalWarning)
            return optuna.samplers.GPSampler(seed=self.seed, deterministic_objective=True)


class CMAES(OptunaSampler):
    r"""CMA-ES (``optuna.samplers.CmaEsSampler``, on the ``cmaes`` package) with Optuna's
    defaults: the search starts at the centre of the bounds with a step size of a sixth of
    their smallest range; the population size is CMA-ES's ``4 + 3 ln d``.
    """

    name = "cmaes"
    accepts_initial_X = False  # Optuna's CmaEsSampler learns only from the trials it sampled itself

    def sampler(self) -> Any:
        import optuna

        return optuna.samplers.CmaEsSampler(seed=self.seed, warn_independent_sampling=False)

    def info(self, study: Any) -> dict:
        return {"cmaes": version("cmaes")}
