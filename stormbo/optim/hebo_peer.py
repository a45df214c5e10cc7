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
from typing import Iterator

import numpy as np

from stormbo.optim.base import Objective, Optimizer
from stormbo.optim.evaluations import Evaluations


class HEBO(Optimizer):
    r"""HEBO with its defaults (a GPyTorch GP, Matérn kernel with ARD, on a Box-Cox or
    Yeo-Johnson transformed output; the MACE acquisition ensemble of EI, PI and UCB optimized
    by NSGA-II; ``d + 1`` Sobol decisions first),
    one decision at a time, on the unit cube mapped onto the bounds.

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``).
        budget: Number of evaluations.
        seed: Seed of HEBO's Sobol design and of every draw it makes.
        **kwargs: ``out``, ``resume``, ``progress`` as for :class:`Optimizer`.
    """

    name = "hebo"
    accepts_initial_X = True  # observed before its first suggestion

    def __init__(self, objective: Objective, budget: int = 30, seed: int = 0, **kwargs):
        _import_hebo()
        super().__init__(objective, budget, seed, **kwargs)

    def _optimize(self, evaluations: Evaluations) -> dict:
        from hebo.design_space.design_space import DesignSpace

        names = [f"x_{j}" for j in range(self.dim)]
        space = DesignSpace().parse([{"name": name, "type": "num", "lb": 0.0, "ub": 1.0} for name in names])
        optimizer = _import_hebo()(space, scramble_seed=self.seed)
        lower, upper = self.bounds
        if evaluations.n:  # initial_X: observed before HEBO's first suggestion
            import pandas as pd

            unit = (evaluations.X - lower) / (upper - lower)
            optimizer.observe(pd.DataFrame(unit, columns=names), evaluations.y.reshape(-1, 1))
        while evaluations.remaining > 0:
            with seeded(int(np.random.SeedSequence([self.seed, evaluations.n]).generate_state(1)[0])):
                suggestion = optimizer.suggest(n_suggestions=1)
            unit = suggestion[names].to_numpy(dtype=np.float64)
            x = np.clip(lower + unit * (upper - lower), lower, upper)  # the affine map's rounding only
            y = evaluations.evaluate(x)
            optimizer.observe(suggestion, y.reshape(-1, 1))
        return {"package": "HEBO", "version": version("HEBO"), "pymoo": version("pymoo")}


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
def _import_hebo():
    """HEBO's optimizer class, imported without its import-time ``torch.set_num_threads(1)``
    leaking into the process."""
    try:
        import torch

        threads = torch.get_num_threads()
        from hebo.optimizers.hebo import HEBO as _HEBO
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError(f'the hebo peer needs HEBO ({exc}): make setup, or pip install -e ".[peers]" '
                          '&& pip install --no-deps hebo==0.3.6') from None
    torch.set_num_threads(threads)
    return _HEBO
