"""The oracle: pystorms' own step loop (and, for gamma, the paper's code's loss).

Run as a script in a subprocess (pystorms allows one scenario per process)::

    python pystorms_oracle.py gamma4 0.34,1,0.21,0.2

prints a JSON object with ``value``, the objective the reference computes. pystorms writes
its report next to the network it runs, so the network is copied to a temporary directory
first: nothing is written into site-packages. A third argument names the ``.inp`` to run
instead of pystorms' own (a scenario's private copy, e.g. delta's, whose shipped file does
not load on SWMM 5.2, or a copy cut to its first hours, :func:`tests.oracles.cut`)::

    python pystorms_oracle.py delta 0.1,0.2,0.3,0.4,0.5 /tmp/stormbo-copy-xyz/delta.inp
"""

import importlib
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from pystorms.networks import load_network


def scenario(name, tmp, inp=None):
    """pystorms' scenario ``name`` running on a private copy of its network (or of ``inp``)."""
    module = importlib.import_module(f"pystorms.scenarios.{name}")
    copy = Path(tmp) / f"{name}.inp"
    shutil.copy(inp or load_network(name), copy)
    module.load_network = lambda _name: str(copy)
    return getattr(module, name)()


def pystorms_loop(name, actions, tmp, inp=None):
    """pystorms' ``performance()`` after its own step loop (``actions`` set every step)."""
    env = scenario(name, tmp, inp)
    done = False
    while not done:
        done = env.step(actions)
    return env.performance()


def paper_gamma4(actions, tmp, inp=None):
    """The paper's code (kLabUM/BaeOpt, gamma4_baeopt_run.py): its logger and its loss."""
    env = scenario("gamma", tmp, inp)
    env.data_log["depthN"] = {str(i): [] for i in range(1, 5)}
    for i in range(5, 12):
        del env.data_log["flow"][f"O{i}"]
        del env.data_log["flooding"][str(i)]
    done = False
    while not done:
        done = env.step(actions)
    data = env.data_log
    depths = pd.DataFrame.from_dict(data["depthN"])
    flows = pd.DataFrame.from_dict(data["flow"])
    flooding = pd.DataFrame.from_dict(data["flooding"])
    loss = 0.0
    for node in flooding.keys():
        if flooding[node].sum() > 0.0:
            loss += 10**4 * flooding[node].sum()
    flows = flows.sub(4.0)
    flows[flows < 0.0] = 0.0
    loss += flows.sum().sum()
    for d in depths.values[-1]:
        if d > 0.1:
            loss += d * 10**3
    return loss


def main():
    name, actions = sys.argv[1], np.array([float(a) for a in sys.argv[2].split(",")])
    inp = sys.argv[3] if len(sys.argv) > 3 else None
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        if name == "gamma4":
            value = paper_gamma4(actions, tmp, inp)
        else:
            value = pystorms_loop(name, actions, tmp, inp)
    print(json.dumps({"value": float(value), "seconds": time.perf_counter() - t0}))


if __name__ == "__main__":
    main()
