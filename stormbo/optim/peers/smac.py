r"""SMAC3's black-box facade as a peer (``smac``).

:class:`smac.BlackBoxFacade` is SMAC's configuration for expensive continuous problems: a
Sobol initial design, a Gaussian process (Matérn 5/2 kernel, hyperparameters by maximum
likelihood), expected improvement maximized by local and random search, and an interleaved
random decision with probability 0.08. stormbo drives it by ``ask``/``tell``, one decision
at a time (:class:`~stormbo.optim.peers.base.Peer`); SMAC's output directory is a private
temporary one, and SMAC leaves the process's logging configuration alone
(``logging_level=False``). SMAC's scenario is given the budget (``n_trials``), so a run is
not extended to a larger budget: resumed, it is refused at its first different decision.
"""

from __future__ import annotations

import functools
import tempfile
from contextlib import contextmanager
from typing import Any, Iterator

from stormbo.optim.base import BlackBox
from stormbo.optim.evaluations import Evaluations
from stormbo.optim.peers.base import Peer

__all__ = ["SMAC", "default_n_init"]


def default_n_init(budget: int, dim: int) -> int:
    r"""SMAC's default size of the black-box initial design: 8 per dimension, at most a
    quarter of the budget, at least 1."""
    return int(max(1, min(8 * dim, 0.25 * budget)))


class SMAC(Peer):
    r"""SMAC3's ``BlackBoxFacade``, deterministic objective, seeded.

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``).
        budget: Number of evaluations.
        seed: SMAC's seed (scenario and configuration space).
        n_init: Size of the Sobol initial design, in ``[1, budget]`` (default None: SMAC's
            default, :func:`default_n_init`).
        **kwargs: ``out``, ``resume``, ``progress`` as for :class:`~stormbo.optim.Optimizer`.
    """

    name = "smac"
    package = module = "smac"

    def __init__(self, objective: BlackBox, budget: int = 30, seed: int = 0, n_init: int | None = None,
                 **kwargs: Any):
        super().__init__(objective, budget, seed, **kwargs)
        self.n_init = self._n_init(n_init, 1, "n_init (SMAC's initial design)")

    def default_n_init(self) -> int:
        """:func:`default_n_init` of the budget and the dimension."""
        return default_n_init(self.budget, self.dim)

    def config(self) -> dict:
        return {**super().config(), "n_init": self.n_init}

    @contextmanager
    def session(self, evaluations: Evaluations) -> Iterator[Any]:
        from ConfigSpace import ConfigurationSpace, Float
        from smac import BlackBoxFacade, Scenario

        space = ConfigurationSpace(seed=self.seed)
        space.add([Float(name, (low, high)) for name, low, high in self.space()])
        with tempfile.TemporaryDirectory(prefix="stormbo-smac-") as tmp:
            scenario = Scenario(space, deterministic=True, n_trials=self.budget, seed=self.seed, output_directory=tmp)
            maximizer = BlackBoxFacade.get_acquisition_maximizer(scenario)
            maximizer._local_search.__class__ = _start_points_in_order()  # see there: SMAC 2.4.1
            yield BlackBoxFacade(
                scenario, target_function=_told_not_called, overwrite=True, logging_level=False,
                initial_design=BlackBoxFacade.get_initial_design(scenario, n_configs=self.n_init),
                acquisition_maximizer=maximizer,
            )

    def ask(self, facade: Any, evaluations: Evaluations) -> tuple[Any, list[float]]:
        info = facade.ask()
        return info, [info.config[f"x_{j}"] for j in range(self.dim)]

    def tell(self, facade: Any, info: Any, y: float) -> None:
        from smac.runhistory.dataclasses import TrialValue

        facade.tell(info, TrialValue(cost=y))

    def info(self, facade: Any) -> dict:
        return {"n_init": self.n_init}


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


def _told_not_called(config: Any, seed: int = 0) -> float:  # pragma: no cover - ask/tell never calls it
    raise RuntimeError("stormbo evaluates SMAC's decisions itself (ask/tell)")
