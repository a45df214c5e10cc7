r"""Other packages' optimizers as peers, under the same budget, seeds and evaluation path
(``pip install -e ".[peers]"``): Optuna's TPE, GP sampler and CMA-ES (:mod:`.optuna`), Ax
(:mod:`.ax`), HEBO (:mod:`.hebo`) and SMAC3 (:mod:`.smac`), each a :class:`~.base.Peer`.

Nothing here imports a peer's package: the registry (:data:`stormbo.optim.OPTIMIZERS`) imports
a peer's module only when it is asked for, and a peer whose package is missing says how to
install it when it is built.
"""
