import subprocess
import sys

from distributed import Client

from stormbo.experiments.cluster import client_for

SCRIPT = """
import logging
from stormbo.experiments.cluster import client_for

def log():
    logger = logging.getLogger("distributed.worker")
    logger.error("Failed to communicate with scheduler during heartbeat.")
    logger.error("a worker error that matters")

if __name__ == "__main__":
    with client_for(None, 1) as client:
        client.run(log)
"""


def test_embedded_workers_drop_only_the_heartbeat_failure_from_their_log(tmp_path):
    """The worker processes' own stderr (inherited by the caller): the shutdown race's
    heartbeat message is gone, any other error of the worker is still printed."""
    script = tmp_path / "run.py"
    script.write_text(SCRIPT)
    done = subprocess.run([sys.executable, "-W", "default", str(script)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "a worker error that matters" in done.stderr
    assert "during heartbeat" not in done.stderr


def test_a_given_client_is_returned_as_is_and_left_open():
    with Client(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as given:
        with client_for(given, None) as client:
            assert client is given
        assert given.status == "running"
        plugins = given.run(lambda dask_worker: sorted(dask_worker.plugins))  # a user's workers: untouched
        assert plugins and all("stormbo-quiet-heartbeat" not in names for names in plugins.values())


def test_the_embedded_cluster_has_the_workers_asked_for_and_closes():
    with client_for(None, 2) as client:  # (of 1: the heartbeat test's)
        assert len(client.scheduler_info()["workers"]) == 2
        plugins = client.run(lambda dask_worker: sorted(dask_worker.plugins))
        assert all("stormbo-quiet-heartbeat" in names for names in plugins.values())
    assert client.status == "closed"
