r"""Optuna's samplers as peers, under the same budget, seeds and evaluation path: TPE, the
Gaussian-process sampler and CMA-ES (``pip install -e ".[peers]"``).

Each asks Optuna's study for one decision at a time (``study.ask``), evaluates it through
:class:`~stormbo.optim.evaluations.Evaluations` and tells the study the result. A sampler is
deterministic given its seed and what it has been told, so a resumed run replays.
"""

from __future__ import annotations

import warnings
from importlib.metadata import version

from stormbo.optim.base import Objective, Optimizer
from stormbo.optim.evaluations import Evaluations


class OptunaSampler(Optimizer):
    r"""Base of the Optuna peers: a study minimized one trial at a time.

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``).
        budget: Number of evaluations.
        seed: Seed of the sampler.
        **kwargs: ``out``, ``resume``, ``progress`` as for :class:`Optimizer`.
    """

    name = "optuna"
    accepts_initial_X = True  # told to the study as finished trials, from which the sampler learns

    def __init__(self, objective: Objective, budget: int = 30, seed: int = 0, **kwargs):
        try:
            import optuna  # noqa: F401
        except ImportError:  # pragma: no cover - depends on the install
            raise ImportError(f'the {self.name} peer needs Optuna: pip install -e ".[peers]"') from None
        super().__init__(objective, budget, seed, **kwargs)

    def sampler(self):
        """The seeded ``optuna.samplers.BaseSampler`` of this peer."""
        raise NotImplementedError  # pragma: no cover

    def _optimize(self, evaluations: Evaluations) -> dict:
        import optuna

        # Optuna logs each trial at INFO and, on importing its GP sampler without the optional
        # greenlet, a warning that it falls back to its sequential L-BFGS-B (the same search,
        # slower): neither is the user's to act on. The caller's verbosity is restored after.
        verbosity = optuna.logging.get_verbosity()
        optuna.logging.set_verbosity(optuna.logging.ERROR)
        try:
            return self._study(evaluations)
        finally:
            optuna.logging.set_verbosity(verbosity)

    def _study(self, evaluations: Evaluations) -> dict:
        import optuna

        study = optuna.create_study(direction="minimize", sampler=self.sampler())
        lower, upper = self.bounds
        space = {f"x_{j}": optuna.distributions.FloatDistribution(float(lower[j]), float(upper[j]))
                 for j in range(self.dim)}
        for x, y in zip(evaluations.X, evaluations.y):  # initial_X: told to the study as finished trials
            study.add_trial(optuna.trial.create_trial(params={f"x_{j}": float(v) for j, v in enumerate(x)},
                                                      distributions=space, value=float(y)))
        while evaluations.remaining > 0:
            trial = study.ask()
            x = [trial.suggest_float(f"x_{j}", float(lower[j]), float(upper[j])) for j in range(self.dim)]
            (y,) = evaluations.evaluate([x])
            study.tell(trial, float(y))
        return {"package": "optuna", "version": version("optuna")}


class TPE(OptunaSampler):
    r"""Tree-structured Parzen estimator (``optuna.samplers.TPESampler``), ``n_startup``
    random decisions first (Optuna's default: 10).

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``).
        budget: Number of evaluations.
        seed: Seed of the sampler.
        n_startup: Random decisions before TPE takes over.
        **kwargs: ``out``, ``resume``, ``progress`` as for :class:`Optimizer`.
    """

    name = "tpe"

    def __init__(self, objective: Objective, budget: int = 30, seed: int = 0, n_startup: int = 10, **kwargs):
        super().__init__(objective, budget, seed, **kwargs)
        self.n_startup = int(n_startup)

    def config(self) -> dict:
        return {**super().config(), "n_startup": self.n_startup}

    def sampler(self):
        import optuna

        return optuna.samplers.TPESampler(seed=self.seed, n_startup_trials=self.n_startup)

    def _optimize(self, evaluations: Evaluations) -> dict:
        return {"n_startup": self.n_startup, **super()._optimize(evaluations)}


class OptunaGP(OptunaSampler):
    r"""Optuna's Gaussian-process sampler (``optuna.samplers.GPSampler``) with
    ``deterministic_objective=True`` (a simulation repeated gives the same value), its
    defaults otherwise (10 random decisions first, log EI).
    """

    name = "optuna-gp"

    def sampler(self):
        import optuna

        with warnings.catch_warnings():  # the argument is experimental in Optuna; we ask for it
            warnings.filterwarnings("ignore", message=".*deterministic_objective", category=optuna.exceptions.ExperimentalWarning)
            return optuna.samplers.GPSampler(seed=self.seed, deterministic_objective=True)


class CMAES(OptunaSampler):
    r"""CMA-ES (``optuna.samplers.CmaEsSampler``, on the ``cmaes`` package) with Optuna's
    defaults: the search starts at the centre of the bounds with a step size of a sixth of
    their smallest range; the population size is CMA-ES's ``4 + 3 ln d``.
    """

    name = "cmaes"
    accepts_initial_X = False  # Optuna's CmaEsSampler learns only from the trials it sampled itself

    def sampler(self):
        import optuna

        return optuna.samplers.CmaEsSampler(seed=self.seed, warn_independent_sampling=False)

    def _optimize(self, evaluations: Evaluations) -> dict:
        return {**super()._optimize(evaluations), "cmaes": version("cmaes")}
