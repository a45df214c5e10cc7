"""Shared by the whole suite: one torch thread, as a process per core runs.

The library leaves the thread count to its caller (the command line and the Dask workers
of :mod:`stormbo.experiments.compare` set one); the tests do the same, since on a 2-core
machine busy with simulation workers a second intra-op thread made an MLH-GP fit ~10x
slower (93 s against 7 s), and GP fits are bit-reproducible only at a fixed thread count.
"""

import pytest
import torch

from tests.oracles import epsilon_controller_oracle, oracle


@pytest.fixture(autouse=True, scope="session")
def one_torch_thread():
    """One torch thread for the session; restored afterwards."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def pystorms_oracle():
    """pystorms' own step loop (:func:`tests.oracles.oracle`), in a subprocess."""
    return oracle


@pytest.fixture(scope="session")
def epsilon_oracle():
    """pystorms' epsilon under the authors' controllers (:func:`tests.oracles.epsilon_controller_oracle`)."""
    return epsilon_controller_oracle
