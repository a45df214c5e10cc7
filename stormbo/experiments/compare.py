r"""Many seeds x many optimizers x a budget, on Dask: the paper's Table 1, done honestly.

The problem is a scenario name, a problem file (``.toml``) or any picklable env factory
(a user's own network). Every (optimizer, seed) pair is one Dask task. A task builds the
env in its worker process and simulates there, one simulation at a time (a Dask worker
with one thread is one simulation per process, SWMM's rule), persisting every evaluation
in ``OUT/runs/OPTIMIZER-SEED/`` as it goes. Hence:

- finished runs are read back from disk and not submitted again when the command is
  repeated;
- a worker that dies mid-run has its task retried by Dask on another worker, and the
  retried task *resumes* the run from its persisted evaluations, so every row comes back
  exactly once (rows are keyed by optimizer, seed and evaluation).

The engine (:mod:`stormbo.experiments.cluster`) is an embedded ``LocalCluster`` of
single-threaded worker processes (one per core) by default, with no server to install;
``client`` may instead be a ``dask.distributed.Client`` or the address of any running
scheduler (workers on other machines, or a SLURM/PBS cluster through dask-jobqueue; see
the README).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, Iterator, Union

import pandas as pd

from stormbo.envs import SWMMEnv
from stormbo.experiments.saved import Saved as _Saved
from stormbo.experiments.summary import summarize, summary_markdown
from stormbo.progress import Progress
from stormbo.scenarios import make_env
from stormbo.scenarios.registry import is_problem_file
from stormbo.validation import integer

RUN_COLUMNS = ["optimizer", "seed", "evaluation", "y", "best_so_far"]

#: What :func:`compare` optimizes: a scenario name, a problem file's path (``.toml``), or a
#: picklable factory ``factory(max_workers=0) -> SWMMEnv`` (e.g. an env class or a
#: ``functools.partial(SWMMEnv, "my.inp", controls=[...], objective=...)``).
Problem = Union[str, os.PathLike, Callable[..., SWMMEnv]]


def build_env(problem: Problem, **options: Any) -> SWMMEnv:
    r"""The env of a problem (see :data:`Problem`).

    Args:
        problem: A scenario name, a problem file's path, or an env factory.
        **options: Keyword arguments of the env or the factory (e.g. ``max_workers``).

    Returns:
        The env.
    """
    if isinstance(problem, (str, os.PathLike)):
        return make_env(problem, **options)
    if isinstance(problem, SWMMEnv):
        raise TypeError(f"problem {problem!r} is an env; pass a factory that builds it in each worker (e.g. its "
                        "class, or a functools.partial of SWMMEnv), not an env")
    if not callable(problem):
        raise TypeError(f"problem must be a scenario name, a problem file (.toml) or a factory returning an env "
                        f"(e.g. an env class, or a functools.partial of SWMMEnv), got {problem!r}")
    env = problem(**options)
    if not isinstance(env, SWMMEnv):
        raise TypeError(f"the problem factory {problem!r} returned {type(env).__name__}, not an SWMMEnv")
    return env


def run_one(problem: Problem, optimizer: str, seed: int, budget: int, out: str,
            options: dict | None = None) -> dict:
    r"""One optimizer run with one seed, in this process (the body of a Dask task).

    Args:
        problem: A scenario name, a problem file's path, or an env factory (see
            :data:`Problem`); the env is built here with ``max_workers=0`` (simulations
            in this process, one at a time).
        optimizer: A name of :data:`stormbo.optim.OPTIMIZERS`.
        seed: The run's seed.
        budget: Simulations of the run.
        out: The run's directory (resumed if it holds part of this run).
        options: Keyword arguments of the optimizer.

    Returns:
        Plain data: ``history`` (the history as a dict of lists), ``best_x``, ``best_y``,
        ``recommended_x``, ``seconds`` (wall time of the task) and ``n_simulated`` (the
        simulations this call ran; the others were read back from ``out``).
    """
    import torch

    from stormbo.optim import make_optimizer

    torch.set_num_threads(1)  # one core per worker: no oversubscription
    t0 = time.perf_counter()
    with build_env(problem, max_workers=0) as env:
        opt = make_optimizer(optimizer, env, budget, seed, out=out, resume=True, progress=False, **(options or {}))
        result = opt.run()
    return {"history": result.history.to_dict("list"), "best_x": result.best_x.tolist(), "best_y": result.best_y,
            "recommended_x": result.recommended_x.tolist(), "seconds": time.perf_counter() - t0,
            "n_simulated": opt.last_evaluations.n_simulated}


def compare(
    problem: Problem,
    optimizers: str | Iterable[str],
    seeds: int | Iterable[int],
    budget: int = 30,
    client: Any = None,
    out: str | os.PathLike | None = None,
    workers: int | None = None,
    options: dict[str, dict] | None = None,
    progress: bool | None = None,
    record: str | os.PathLike | None = None,
    keys: Mapping[str, Any] | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    r"""Run every (optimizer, seed) pair and summarize.

    Args:
        problem: A scenario name (``stormbo scenarios``), the path of a problem file
            (``.toml``, :func:`stormbo.scenarios.problem.load_problem`), or a picklable factory
            returning an env, called in each worker as ``problem(max_workers=0)`` (e.g.
            ``functools.partial(SWMMEnv, "my.inp", controls=[...], objective=...)``). The
            tables and plots are named by the env's ``name``.
        optimizers: Names of :data:`stormbo.optim.OPTIMIZERS` (``bo``, ``ga``,
            ``ga-paper``, ``random``, ``tpe`` with the ``peers`` extra).
        seeds: An int ``k`` (seeds ``0 .. k-1``) or an iterable of seeds.
        budget: Simulations per run.
        client: None (an embedded ``LocalCluster``), a ``dask.distributed.Client``, or a
            scheduler address such as ``"tcp://10.0.0.5:8786"``.
        out: Directory for the runs and the tables (default: a temporary directory).
        workers: Worker processes of the embedded cluster (default: one per core).
        options: ``{optimizer: {keyword: value}}`` passed to the optimizers.
        progress: Report runs done / total and the best so far per optimizer
            (:class:`stormbo.progress.Progress`: a bar on a terminal, a line now and then in
            a pipe or a log); default None: report, False: silent.
        record: The directory of the experiment's table (:mod:`stormbo.experiments.store`:
            ``evaluations.csv.gz`` and ``runs.json``), ``out`` or one above it (default
            ``out``): several comparisons may share one table, told apart by ``keys``.
        keys: The runs' keys beside ``problem`` (the env's name), ``optimizer`` and
            ``seed`` in that table, e.g. ``{"policy": "schedule"}``.

    Returns:
        ``(evaluations, summary)``: the tidy DataFrame, one row per evaluation (``optimizer``,
        ``seed``, ``evaluation``, ``y``, ``best_so_far``, ``x_*``, ``seconds``), and the
        summary per optimizer (see :func:`stormbo.experiments.summary.summarize`).
        ``evaluations.attrs`` holds ``name`` (the env's), ``wall_seconds``,
        ``runs_submitted``, ``runs_skipped`` and ``simulated`` (``{"OPTIMIZER-SEED":
        simulations this call ran}``; a run read back from disk ran 0, a run resumed after
        a lost worker fewer than ``budget``).
    """
    from stormbo.optim.registry import OPTIMIZERS

    optimizers = [optimizers] if isinstance(optimizers, str) else list(optimizers)
    seeds = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    unknown = [o for o in optimizers if o not in OPTIMIZERS]
    if unknown:
        raise ValueError(f"unknown optimizers {unknown}; one of {', '.join(OPTIMIZERS)}")
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct and at least one, got {seeds}")
    budget = integer(budget, "budget")
    if isinstance(problem, (str, os.PathLike)) and is_problem_file(problem):
        problem = str(Path(problem).resolve())  # workers may run elsewhere (a shared file system)
    options = options or {}
    with build_env(problem, max_workers=0) as env:  # a clear error now, before any cluster starts
        name, names, flagged = env.name, list(env.decision_names), env.flagged
        # the baseline of the figure: one simulation of the network as written (not under a storm ensemble)
        baseline = env.uncontrolled() if out is not None and getattr(env, "storms", None) is None else None
        saved = _Saved(out, record, {"problem": name, **(keys or {})}, names)
        for optimizer in optimizers:
            for seed in seeds:
                _check_saved(saved.config(optimizer, seed), saved.where(optimizer, seed), env, optimizer, seed,
                             budget, options)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="stormbo-compare-") as scratch:
        root = Path(out).resolve() if out is not None else Path(scratch)
        runs = root / "runs"
        runs.mkdir(parents=True, exist_ok=True)
        results, todo = {}, []
        for optimizer in optimizers:
            for seed in seeds:
                finished = (_finished(runs / f"{optimizer}-{seed}", budget)
                            or saved.finished(optimizer, seed, budget, flagged))
                if finished is not None:
                    results[(optimizer, seed)] = finished
                else:
                    saved.restore(optimizer, seed)  # what the table holds of it, to resume from
                    todo.append((optimizer, seed))
        best: dict[str, float] = {}
        for (optimizer, _), result in results.items():
            best[optimizer] = min(best.get(optimizer, math.inf), result["best_y"])
        with Progress(len(optimizers) * len(seeds), desc=f"{name} runs", enabled=progress,
                      initial=len(results)) as bar:
            if todo:
                from stormbo.experiments.cluster import client_for  # distributed only when there is work

                bar.update(0, **best)
                try:
                    with client_for(client, workers) as dask_client:
                        futures = {
                            dask_client.submit(run_one, problem, o, s, budget, str(runs / f"{o}-{s}"), options.get(o),
                                               key=f"stormbo-{name}-{o}-{s}-{budget}-{time.time_ns()}",
                                               pure=False): (o, s)
                            for o, s in todo
                        }
                        for future in _completed(dask_client, futures, watch=client is None, root=root):
                            optimizer, seed = futures[future]
                            results[(optimizer, seed)] = result = future.result()
                            saved.finish(optimizer, seed)
                            best[optimizer] = min(best.get(optimizer, math.inf), result["best_y"])
                            bar.update(1, **{optimizer: best[optimizer]})
                finally:
                    saved.keep_unfinished(todo)  # nothing finished is lost, in the table too
        evaluations = _tidy(results, optimizers, seeds)
        summary = summarize(evaluations)
        simulated = {(o, s): results[(o, s)]["n_simulated"] for o in optimizers for s in seeds}
        evaluations.attrs.update(name=name, wall_seconds=time.perf_counter() - t0, runs_submitted=len(todo),
                                 runs_skipped=len(optimizers) * len(seeds) - len(todo),
                                 simulated={f"{o}-{s}": n for (o, s), n in simulated.items()})
        if out is not None:
            saved.invocation(simulated, evaluations.attrs["wall_seconds"])
            _write(root, name, evaluations, summary, budget, baseline)
    return evaluations, summary


#: How long the embedded cluster may have no worker before compare stops with an error.
NO_WORKER_SECONDS = 120.0


def _completed(client: Any, futures: dict, watch: bool, root: Path, poll: float = 10.0) -> Iterator[Any]:
    r"""The futures as they complete; an error, never a hang, when the workers are gone.

    Dask retries a task whose worker died, on another worker. If none is left (the embedded
    cluster's processes were killed), it would wait for ever: when ``watch`` (our own
    cluster), no worker for :data:`NO_WORKER_SECONDS` is a ``RuntimeError``. An external
    scheduler may legitimately wait for workers (a batch queue), so it is not watched.
    """
    from distributed import wait

    pending, alone_since = set(futures), None
    while pending:
        try:
            done, pending = wait(pending, timeout=poll, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        yield from done
        if done or not watch:
            alone_since = None
            continue
        if client.scheduler_info().get("workers"):
            alone_since = None
        elif alone_since is None:
            alone_since = time.monotonic()
        elif time.monotonic() - alone_since > NO_WORKER_SECONDS:
            raise RuntimeError(
                f"the embedded Dask cluster has had no worker for {NO_WORKER_SECONDS:.0f} s with "
                f"{len(pending)} runs unfinished; every finished evaluation is saved under {root / 'runs'}: "
                "repeat the command to resume")


def _check_saved(saved: dict | None, where: Path, env: SWMMEnv, optimizer: str, seed: int, budget: int,
                 options: dict) -> None:
    """A clear error, before any simulation, when a run saved (its directory, or the table)
    is a run of other settings than the one asked (another default, other options): reading
    it back as finished would mix two optimizers in one table."""
    from stormbo.optim import make_optimizer

    if saved is None:
        return
    saved = dict(saved)
    opt = make_optimizer(optimizer, env, budget, seed, **(options.get(optimizer) or {}))
    opt._adopt(saved)  # what a resumed run takes over (e.g. BO's initial design size)
    asked = json.loads(json.dumps({k: v for k, v in opt.config().items() if k != "budget"}))
    saved_budget = saved.pop("budget", None)
    saved.pop("earlier_budgets", None)
    if saved != asked:
        diff = {k: (saved.get(k), asked.get(k)) for k in sorted(set(saved) | set(asked)) if saved.get(k) != asked.get(k)}
        raise ValueError(f"{where} holds a run of other settings than asked; differences (saved, asked): {diff}. "
                         "Move it away (or choose another --out) to recompute it")
    if saved_budget is not None and saved_budget > budget:
        raise ValueError(f"{where} holds a run of budget {saved_budget}, more than the {budget} asked: ask for that "
                         "budget, or choose another --out")


def _finished(run: Path, budget: int) -> dict | None:
    """The result of a finished run read back from disk, or None."""
    path, history = run / "result.json", run / "history.csv"
    if not (path.exists() and history.exists()):
        return None
    frame = pd.read_csv(history)
    if len(frame) != budget:
        return None
    saved = json.loads(path.read_text())
    return {"history": frame.to_dict("list"), "best_x": saved["best_x"], "best_y": saved["best_y"],
            "recommended_x": saved["recommended_x"], "seconds": float(frame["seconds"].sum()), "n_simulated": 0}


def _tidy(results: dict, optimizers: list[str], seeds: list[int]) -> pd.DataFrame:
    frames = []
    for optimizer in optimizers:
        for seed in seeds:
            history = pd.DataFrame(results[(optimizer, seed)]["history"])
            history.insert(0, "seed", seed)
            history.insert(0, "optimizer", optimizer)
            frames.append(history)
    frame = pd.concat(frames, ignore_index=True)
    if frame.duplicated(["optimizer", "seed", "evaluation"]).any():  # pragma: no cover
        raise RuntimeError("duplicate evaluation rows")
    return frame


def _write(root: Path, name: str, evaluations: pd.DataFrame, summary: pd.DataFrame, budget: int,
           baseline: float | None = None) -> None:
    import matplotlib.pyplot as plt

    from stormbo.plotting import plot_convergence

    summary.to_csv(root / "summary.csv", index=False)
    (root / "summary.md").write_text(summary_markdown(summary, name, budget))
    histories = {o: [g for _, g in frame.groupby("seed")] for o, frame in evaluations.groupby("optimizer", sort=False)}
    n_seeds = evaluations["seed"].nunique()
    fig = plot_convergence(histories, title=f"{name}: {n_seeds} seeds, {budget} simulations each",
                           best_known=float(evaluations["y"].min()), uncontrolled=baseline)
    fig.savefig(root / "convergence.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
