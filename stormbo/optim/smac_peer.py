r"""SMAC3's black-box facade as a peer (``smac``, ``pip install -e ".[peers]"``).

:class:`smac.BlackBoxFacade` is SMAC's configuration for expensive continuous problems: a
Sobol initial design, a Gaussian process (Matérn 5/2 kernel, hyperparameters by maximum
likelihood), expected improvement maximized by local and random search, and an interleaved
random decision with probability 0.08. stormbo drives it by ``ask``/``tell``, one decision
at a time; SMAC's output directory is a private temporary one, and SMAC leaves the
process's logging configuration alone (``logging_level=False``).
"""

from __future__ import annotations

import functools
import tempfile
from importlib.metadata import version

from stormbo.optim.base import Objective, Optimizer
from stormbo.optim.evaluations import Evaluations
from stormbo.validation import integer


def default_n_init(budget: int, dim: int) -> int:
    r"""SMAC's default size of the black-box initial design: 8 per dimension, at most a
    quarter of the budget, at least 1."""
    return int(max(1, min(8 * dim, 0.25 * budget)))


class SMAC(Optimizer):
    r"""SMAC3's ``BlackBoxFacade``, deterministic objective, seeded.

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``).
        budget: Number of evaluations.
        seed: SMAC's seed (scenario and configuration space).
        n_init: Size of the Sobol initial design (default None: SMAC's default,
            :func:`default_n_init`; a run extended to a larger budget keeps the one it
            started with).
        **kwargs: ``out``, ``resume``, ``progress`` as for :class:`Optimizer`.
    """

    name = "smac"

    def __init__(self, objective: Objective, budget: int = 30, seed: int = 0, n_init: int | None = None, **kwargs):
        try:
            import smac  # noqa: F401
        except ImportError:  # pragma: no cover - depends on the install
            raise ImportError('the smac peer needs SMAC3: pip install -e ".[peers]"') from None
        super().__init__(objective, budget, seed, **kwargs)
        self._n_init_default = n_init is None
        if n_init is None:
            n_init = default_n_init(self.budget, self.dim)
        self.n_init = integer(n_init, "n_init (SMAC's initial design)", 1, self.budget, bounds=f"[1, budget={self.budget}]")

    def config(self) -> dict:
        return {**super().config(), "n_init": self.n_init}

    def _adopt(self, saved: dict) -> None:
        n_init = saved.get("n_init")
        if self._n_init_default and isinstance(n_init, int) and 1 <= n_init <= self.budget:
            self.n_init = n_init

    def _optimize(self, evaluations: Evaluations) -> dict:
        from ConfigSpace import ConfigurationSpace, Float
        from smac import BlackBoxFacade, Scenario
        from smac.runhistory.dataclasses import TrialValue

        space = ConfigurationSpace(seed=self.seed)
        lower, upper = self.bounds
        space.add([Float(f"x_{j}", (float(lower[j]), float(upper[j]))) for j in range(self.dim)])
        with tempfile.TemporaryDirectory(prefix="stormbo-smac-") as tmp:
            scenario = Scenario(space, deterministic=True, n_trials=self.budget, seed=self.seed, output_directory=tmp)
            maximizer = BlackBoxFacade.get_acquisition_maximizer(scenario)
            maximizer._local_search.__class__ = _start_points_in_order()  # see there: SMAC 2.4.1
            facade = BlackBoxFacade(
                scenario, target_function=_told_not_called, overwrite=True, logging_level=False,
                initial_design=BlackBoxFacade.get_initial_design(scenario, n_configs=self.n_init),
                acquisition_maximizer=maximizer,
            )
            while evaluations.remaining > 0:
                info = facade.ask()
                (y,) = evaluations.evaluate([[info.config[f"x_{j}"] for j in range(self.dim)]])
                facade.tell(info, TrialValue(cost=float(y)))
        return {"package": "smac", "version": version("smac"), "n_init": self.n_init}


@functools.cache
def _start_points_in_order() -> type:
    from smac.acquisition.maximizer.local_search import LocalSearch

    class StartPointsInOrder(LocalSearch):
        r"""SMAC's local search with its start points in one order whatever the process.

        SMAC 2.4.1 deduplicates the start points through a ``set`` of configurations, whose
        hash is that of their ``repr`` (a string): their order, and with it which start point
        draws which random seed, followed ``PYTHONHASHSEED``, so one seed gave a different
        run in every process. The points are the same; here they are sorted by their values.
        """

        def _get_init_points_from_previous_configs(self, previous_configs, n_points, additional_start_points):
            points = super()._get_init_points_from_previous_configs(previous_configs, n_points, additional_start_points)
            return sorted(points, key=lambda config: tuple(config.get_array()))

    return StartPointsInOrder


def _told_not_called(config, seed: int = 0) -> float:  # pragma: no cover - ask/tell never calls it
    raise RuntimeError("stormbo evaluates SMAC's decisions itself (ask/tell)")
