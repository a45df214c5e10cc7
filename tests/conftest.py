"""Shared by the whole suite: the two tiers, one torch thread, and the fixtures that cost.

**Tiers.** ``make test`` runs the fast tier (``-m "not slow"``): every module and every public
behaviour, on short simulations (networks cut to their first hours, :func:`tests.oracles.cut`;
theta; small budgets; tiny problems). ``make test-all`` runs both tiers (CI). The tier is
assigned here and nowhere else, from the fixtures a test uses: a test that uses one of
:data:`SLOW` is slow (:func:`pytest_collection_modifyitems` marks it), any other test is fast.
A slow test checks what needs the whole thing (a whole network, a process of its own, a budget
where an optimizer must win); the property it checks that a short run can show too is checked
in the fast tier as well, on the short run.

**One torch thread.** The library leaves the thread count to its caller (the command line and
the Dask workers of :mod:`stormbo.experiments.compare` set one); the tests do the same, since on a
2-core machine busy with simulation workers a second intra-op thread made an MLH-GP fit ~10x
slower (93 s against 7 s), and GP fits are bit-reproducible only at a fixed thread count.
"""

import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tests.oracles import epsilon_controller_oracle, oracle

#: The fixtures that make a test slow, and what each one costs.
SLOW = {
    "pystorms_oracle": "pystorms' own step loop on a scenario's whole network, in a subprocess (beta: a minute)",
    "epsilon_oracle": "the pystorms authors' controllers on the whole of epsilon (15 days), in a subprocess",
    "epsilon": "the Epsilon scenario, 15 days a simulation",
    "dask_processes": "a `dask scheduler` and two `dask worker` processes of their own",
    "notebook": "a tutorial notebook, top to bottom in quick mode, in a kernel of its own",
    "uncertain_gamma": "uncertain gamma's 20 storms, each a whole gamma run (6.5 days)",
    "peer_check": "a peer optimizer at the budget where it must beat random search (seconds a decision)",
    "every_optimizer": "every optimizer of the registry, the peers' too, run in fresh processes",
}


def pytest_collection_modifyitems(config, items):
    """Mark ``slow`` every test that uses a fixture of :data:`SLOW` (directly or through another
    fixture); a ``slow`` mark set by hand is an error (the tier would then be said in two places)."""
    for item in items:
        if item.get_closest_marker("slow") is not None:
            raise pytest.UsageError(f"{item.nodeid}: marked slow by hand; use a fixture of tests/conftest.py's SLOW")
        if SLOW.keys() & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(autouse=True, scope="session")
def one_torch_thread():
    """One torch thread for the session; restored afterwards."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def pystorms_oracle():
    """pystorms' own step loop (:func:`tests.oracles.oracle`) on a scenario's whole network, in a
    subprocess. The fast tier calls :func:`~tests.oracles.oracle` itself on a :func:`~tests.oracles.cut` copy."""
    return oracle


@pytest.fixture(scope="session")
def epsilon_oracle():
    """pystorms' whole epsilon under the authors' controllers (:func:`tests.oracles.epsilon_controller_oracle`).
    The fast tier calls the oracle itself with ``--inp`` on a :func:`~tests.oracles.cut` copy."""
    return epsilon_controller_oracle


@pytest.fixture(scope="module")
def dask_client():
    """A local Dask cluster of one worker process (the fast tier's cluster), shared by a module's tests."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        yield client


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_processes(tmp_path):
    """A real Dask cluster: `dask scheduler` and two `dask worker` processes on 127.0.0.1;
    yields its address and the two worker processes."""
    from distributed import Client

    dask = str(Path(sys.executable).with_name("dask"))
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)]
    for i in range(2):
        procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                                       "--name", f"w{i}", "--local-directory", str(tmp_path / f"w{i}")],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path))
    try:
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        yield address, procs[1:]
    finally:
        for proc in procs[::-1]:
            proc.kill()
            proc.wait()


@pytest.fixture
def epsilon():
    """The Epsilon scenario, its simulations in this process (the fast tier cuts it: :func:`tests.oracles.cut`)."""
    from stormbo.scenarios import Epsilon

    with Epsilon(max_workers=0) as env:
        yield env


@pytest.fixture
def uncertain_gamma():
    """Uncertain gamma with its default ensemble (20 storms) on two worker processes."""
    from stormbo.scenarios import UncertainGamma

    with UncertainGamma(max_workers=2) as env:
        yield env


@pytest.fixture(scope="session")
def peer_check():
    """The whole check of a peer optimizer (:func:`tests.optim.peers.check_peer`): its budget,
    its resume, and its median best below random search's over a few seeds."""
    from tests.optim.peers import check_peer

    return check_peer


@pytest.fixture(scope="session")
def every_optimizer():
    """The names of every optimizer of the registry (:data:`stormbo.optim.OPTIMIZERS`), the peers' included."""
    from stormbo.optim import OPTIMIZERS

    return sorted(OPTIMIZERS)
