"""SWMM's THREADS and parallel evaluations: beta with THREADS 1 (stormbo's default) vs its file's 4.

    nice -n 19 python benchmarks/threads.py [--per-worker 1] [--workers 1 2]

For each pool size (``--workers``), a warm pool of that many worker processes evaluates
``workers x per-worker`` random beta decisions, once with ``SWMMEnv(threads=1)`` (the default:
a private copy of the file with ``THREADS 1``) and once with ``threads=None`` (the file's own
``THREADS 4``), side by side on the same decisions; the values must be identical. Prints a
markdown table of wall seconds and the ratio THREADS 4 / THREADS 1 (> 1: one thread is faster).
"""

import argparse
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from machine import header  # benchmarks/ is on sys.path when run as a script
from swmm.toolkit import solver

from stormbo.scenarios import Beta


def warm() -> int:
    """Run in a worker: import the simulation side, so the timed runs find it loaded."""
    import stormbo.engine.run  # noqa: F401

    return os.getpid()


def timed(env, X, pool):
    t0 = time.perf_counter()
    values = env.values(X, executor=pool)
    return time.perf_counter() - t0, values


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-worker", type=int, default=1, help="evaluations per worker")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    one, files = Beta(threads=1), Beta(threads=None)
    print(f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; SWMM {solver.swmm_get_version()}; "
          f"beta's file asks THREADS {files.network.threads}\n")
    print("| workers | evaluations | THREADS 1 | THREADS 4 (the file's) | THREADS 4 / THREADS 1 | identical |")
    print("|---:|---:|---:|---:|---:|---|")
    for workers in args.workers:
        X = rng.random((workers * args.per_worker, 3))
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            for f in [pool.submit(warm) for _ in range(workers)]:
                f.result()  # start the workers (imports done) before timing
            t1, v1 = timed(one, X, pool)
            t4, v4 = timed(files, X, pool)
        print(f"| {workers} | {len(X)} | {t1:.1f} s | {t4:.1f} s | {t4 / t1:.2f}x | {np.array_equal(v1, v4)} |",
              flush=True)


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
