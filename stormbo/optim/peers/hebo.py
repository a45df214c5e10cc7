r"""HEBO as a peer (Huawei's heteroscedastic evolutionary BO, winner of the NeurIPS 2020
black-box optimization challenge).

HEBO 0.3.6's metadata pins ``numpy<1.25`` and ``pymoo==0.6.0``; it runs on the project's
numpy and on pymoo 0.6.2, so it is installed without its dependencies (``make setup`` runs
``pip install --no-deps hebo==0.3.6``; the ``peers`` extra brings what it imports: pymoo,
disjoint-set, scikit-learn).

HEBO draws from numpy's and torch's global generators, and pymoo >= 0.6.1 seeds its
evolutionary acquisition search from the operating system unless given a seed (0.6.0 drew
from numpy's global generator, which is why HEBO pinned it). So each ``suggest`` runs under
:func:`seeded`: the global generators seeded from (seed, number of evaluations), pymoo given
that seed, torch on one thread (HEBO's own setting, which it imposes at import), and the
caller's state restored afterwards. HEBO then is deterministic given its seed and what it
has seen, as the evaluation path's replay needs. (Global state: two HEBO runs must not share
a process's threads; the harness runs each in a single-threaded worker process.)
"""

from __future__ import annotations

import functools
from contextlib import contextmanager
from importlib.metadata import version
from typing import Any, Iterator

import numpy as np

from stormbo.optim.evaluations import Evaluations
from stormbo.optim.peers.base import Peer

__all__ = ["HEBO", "seeded"]


class HEBO(Peer):
    r"""HEBO with its defaults (a GPyTorch GP, Matérn kernel with ARD, on a Box-Cox or
    Yeo-Johnson transformed output; the MACE acquisition ensemble of EI, PI and UCB optimized
    by NSGA-II; ``d + 1`` Sobol decisions first), one decision at a time (``q`` at a time:
    HEBO's own batch, ``suggest(n_suggestions=q)``), on the unit cube mapped onto the bounds.

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``).
        budget: Number of evaluations.
        seed: Seed of HEBO's Sobol design and of every draw it makes.
        **kwargs: ``q`` as for :class:`~stormbo.optim.peers.base.Peer`; ``out``, ``resume``,
            ``progress``, ``initial_X`` as for :class:`~stormbo.optim.Optimizer`.
    """

    name = "hebo"
    package, module = "HEBO", "hebo"
    install = 'make setup, or pip install -e ".[peers]" && pip install --no-deps hebo==0.3.6'
    accepts_initial_X = True  # observed before its first suggestion

    @classmethod
    def require(cls) -> None:
        try:
            _import_hebo()
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError(f"the {cls.name} peer needs HEBO ({exc}): {cls.install}") from None

    @contextmanager
    def session(self, evaluations: Evaluations) -> Iterator[Any]:
        from hebo.design_space.design_space import DesignSpace

        names = [name for name, _, _ in self.space()]
        space = DesignSpace().parse([{"name": name, "type": "num", "lb": 0.0, "ub": 1.0} for name in names])
        optimizer = _import_hebo()(space, scramble_seed=self.seed)
        if evaluations.n:  # initial_X: observed before HEBO's first suggestion
            import pandas as pd

            lower, upper = self.bounds
            unit = (evaluations.X - lower) / (upper - lower)
            optimizer.observe(pd.DataFrame(unit, columns=names), evaluations.y.reshape(-1, 1))
        yield optimizer

    def ask(self, optimizer: Any, evaluations: Evaluations) -> tuple[Any, np.ndarray]:
        ((suggestion, x),) = self.ask_batch(optimizer, evaluations, 1)
        return suggestion, x

    def ask_batch(self, optimizer: Any, evaluations: Evaluations, q: int) -> list[tuple[Any, np.ndarray]]:
        """HEBO's own batch: ``suggest(n_suggestions=q)`` (its MACE Pareto front sampled)."""
        with seeded(self._seed(evaluations.n)):
            suggestion = optimizer.suggest(n_suggestions=q)
        lower, upper = self.bounds
        unit = suggestion[[f"x_{j}" for j in range(self.dim)]].to_numpy(dtype=np.float64)
        X = np.clip(lower + unit * (upper - lower), lower, upper)  # the affine map's rounding only
        return [(suggestion.iloc[[i]], X[i]) for i in range(len(X))]

    def tell(self, optimizer: Any, suggestion: Any, y: float) -> None:
        optimizer.observe(suggestion, np.array([[y]], dtype=np.float64))

    def info(self, optimizer: Any) -> dict:
        return {"pymoo": version("pymoo")}


@contextmanager
def seeded(seed: int) -> Iterator[None]:
    r"""Run HEBO's draws from ``seed``: numpy's and torch's global generators seeded, pymoo's
    ``minimize`` (as HEBO's acquisition optimizer calls it) given the seed, torch on one
    thread; all restored on exit."""
    import torch
    from hebo.acq_optimizers import evolution_optimizer

    state, threads, minimize = np.random.get_state(), torch.get_num_threads(), evolution_optimizer.minimize
    with torch.random.fork_rng(devices=[]):
        try:
            np.random.seed(seed)
            torch.manual_seed(seed)
            torch.set_num_threads(1)
            evolution_optimizer.minimize = functools.partial(minimize, seed=seed)
            yield
        finally:
            evolution_optimizer.minimize = minimize
            torch.set_num_threads(threads)
            np.random.set_state(state)


@functools.cache
def _import_hebo() -> type:
    """HEBO's optimizer class, imported without its import-time ``torch.set_num_threads(1)``
    leaking into the process."""
    import torch

    threads = torch.get_num_threads()
    from hebo.optimizers.hebo import HEBO as _HEBO

    torch.set_num_threads(threads)
    return _HEBO
