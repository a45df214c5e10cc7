"""The Dask client of a comparison: the caller's, one connected to an address, or an embedded cluster.

The embedded cluster is a ``LocalCluster`` of single-threaded worker processes (one per
core by default): one simulation per process, SWMM's rule, and no server to install.
"""

from __future__ import annotations

import logging
import os
from typing import Any

from distributed import Client, LocalCluster
from distributed.diagnostics.plugin import WorkerPlugin


class _QuietHeartbeat(WorkerPlugin):
    """Our own workers' log without "Failed to communicate with scheduler during heartbeat".

    The embedded scheduler lives in the caller's process and closes last: a heartbeat in
    flight when it closes fails, and the worker logs it with a traceback though nothing is
    wrong. Any other failure of the cluster still reaches the caller as an error from its
    tasks (a dead worker, a lost scheduler), so this message tells a user nothing.
    """

    name = "stormbo-quiet-heartbeat"

    def setup(self, worker: Any) -> None:
        logging.getLogger("distributed.worker").addFilter(_drop_heartbeat_failure)


def _drop_heartbeat_failure(record: logging.LogRecord) -> bool:
    return not record.getMessage().startswith("Failed to communicate with scheduler during heartbeat")


class client_for:
    """A Dask client: the given one, one connected to an address, or an embedded cluster."""

    def __init__(self, client: Any, workers: int | None):
        self.given, self.workers = client, workers
        self.own = []

    def __enter__(self):
        if isinstance(self.given, Client):
            return self.given
        if self.given is not None:
            client = Client(self.given, timeout="30s")
            self.own = [client]
            return client
        cluster = LocalCluster(n_workers=self.workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, dashboard_address=":0")
        client = Client(cluster)
        self.own = [client, cluster]
        client.register_plugin(_QuietHeartbeat())
        return client

    def __exit__(self, *exc):
        # Closing our own cluster: a worker that imported torch may take over the nanny's
        # 4 s to exit on a busy machine and is then killed, with a warning; nothing is lost.
        nanny = logging.getLogger("distributed.nanny")
        level = nanny.level
        if len(self.own) == 2:
            nanny.setLevel(logging.ERROR)
        try:
            for thing in self.own:
                thing.close()
        finally:
            nanny.setLevel(level)
