r"""The closed-loop experiment: optimizers tuning policies on scenarios, over seeds and budgets.

Each (scenario, policy) pair is one :func:`stormbo.experiments.compare` at the largest budget,
in ``OUT/SCENARIO/POLICY/`` (its tables and plots; its runs under way), all of them in one
table ``OUT/evaluations.csv.gz`` (:mod:`stormbo.experiments.store`, keyed by ``problem``,
``policy``, ``optimizer``, ``seed``), so the experiment resumes as ``compare`` does:
finished runs are read back, an interrupted run continues from its saved evaluations, a
larger budget extends the runs. The smaller budgets are read off
the same runs, as the best of their first ``b`` simulations: for BO with ``q = 1`` (its
Sobol design of 5 points for every budget of at least 10), random search, the GAs and TPE
that is exactly the run of budget ``b``. ``OUT/summary.csv`` holds one row per scenario,
policy, optimizer and budget::

    scenario, policy, optimizer, budget, runs, median, mean, std   (std: ddof = 1)

    >>> run_experiment("results/control", {"epsilon": ["static", "constant-flow", "equal-filling"]},
    ...                optimizers=["bo"], seeds=10, budgets=[30, 100])
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import pandas as pd

from stormbo.control.registry import POLICIES, with_policy
from stormbo.experiments.store import read, save

__all__ = ["PolicyProblem", "run_experiment", "best_at_budgets", "SUMMARY_COLUMNS"]

SUMMARY_COLUMNS = ["scenario", "policy", "optimizer", "budget", "runs", "median", "mean", "std"]


@dataclass(frozen=True)
class PolicyProblem:
    r"""A picklable env factory: a scenario (or problem file) under a policy of
    :data:`~stormbo.control.POLICIES`, built in each worker as ``problem(max_workers=0)``.

    Attributes:
        scenario: A scenario name or a problem file's path.
        policy: A name of :data:`~stormbo.control.POLICIES`.
        options: The policy's keyword arguments, as ``(key, value)`` pairs.
    """

    scenario: str
    policy: str
    options: tuple = ()

    def __call__(self, **env_options: Any):
        from stormbo.scenarios import make_env

        if self.policy not in POLICIES:
            raise ValueError(f"unknown policy {self.policy!r}; one of {', '.join(POLICIES)}")
        return with_policy(make_env(self.scenario, max_workers=0), self.policy, **dict(self.options), **env_options)


def best_at_budgets(evaluations: pd.DataFrame, budgets: Iterable[int]) -> pd.DataFrame:
    r"""The best of the first ``b`` evaluations of each run, summarized over the seeds.

    Args:
        evaluations: The tidy frame of :func:`stormbo.experiments.compare` (``optimizer``,
            ``seed``, ``evaluation`` counted from 1, ``y``).
        budgets: Budgets ``b``, each at most the runs' length.

    Returns:
        One row per optimizer and budget: ``optimizer, budget, runs, median, mean, std``.
    """
    rows = []
    for optimizer, group in evaluations.groupby("optimizer", sort=False):
        for b in budgets:
            first = group[group["evaluation"] <= b]
            if first.groupby("seed")["evaluation"].max().min() < b:
                raise ValueError(f"{optimizer}: a run has fewer than {b} evaluations")
            best = first.groupby("seed")["y"].min().to_numpy()
            rows.append({"optimizer": optimizer, "budget": int(b), "runs": len(best), "median": float(np.median(best)),
                         "mean": float(best.mean()), "std": float(best.std(ddof=1)) if len(best) > 1 else np.nan})
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS[2:])


def run_experiment(out: str | os.PathLike, experiments: Mapping[str, Iterable[str]],
                   optimizers: Iterable[str] = ("bo",), seeds: int | Iterable[int] = 10,
                   budgets: Iterable[int] | Mapping[str, Iterable[int]] = (30,), workers: int | None = None,
                   client: Any = None,
                   progress: bool | None = None) -> pd.DataFrame:
    r"""Run (or resume) every scenario x policy x optimizer x seed and write ``OUT/summary.csv``.

    Args:
        out: The experiment's directory.
        experiments: ``{scenario: [policy names]}``, e.g. ``{"theta": ["static", "depth-rule"]}``.
        optimizers: Names of :data:`stormbo.optim.OPTIMIZERS`.
        seeds: An int ``k`` (seeds ``0 .. k-1``) or the seeds.
        budgets: The budgets to report (the runs go to the largest), or ``{scenario:
            budgets}``.
        workers: Processes of the embedded Dask cluster (default: one per core).
        client: A Dask client or a scheduler's address instead (see ``compare``).
        progress: As ``compare``'s.

    Returns:
        The summary of these experiments (:data:`SUMMARY_COLUMNS`), also written to
        ``OUT/summary.csv``, which keeps the rows of the (scenario, policy) pairs not run
        this time (e.g. one policy's seeds extended, the others' rows as they were).
    """
    from stormbo.experiments import compare
    from stormbo.experiments.cluster import client_for  # one embedded cluster for all the pairs

    per_scenario = {}
    for scenario in experiments:
        chosen = budgets[scenario] if isinstance(budgets, Mapping) else budgets
        per_scenario[scenario] = sorted({int(b) for b in chosen})
        if not per_scenario[scenario] or per_scenario[scenario][0] < 1:
            raise ValueError(f"{scenario}: budgets must be positive integers, got {per_scenario[scenario]}")
    for scenario, policies in experiments.items():
        unknown = [p for p in policies if p not in POLICIES]
        if unknown:
            raise ValueError(f"{scenario}: unknown policies {unknown}; one of {', '.join(POLICIES)}")
    root = Path(out)
    frames = []
    with client_for(client, workers) as dask_client:
        for scenario, policies in experiments.items():
            for policy in policies:
                where = root / Path(str(scenario)).stem / policy
                evaluations, _ = compare(PolicyProblem(str(scenario), policy), list(optimizers), seeds,
                                         per_scenario[scenario][-1], client=dask_client, out=where, progress=progress,
                                         record=root, keys={"policy": policy})
                frame = best_at_budgets(evaluations, per_scenario[scenario])
                frame.insert(0, "policy", policy)
                frame.insert(0, "scenario", Path(str(scenario)).stem)
                frames.append(frame)
    summary = pd.concat(frames, ignore_index=True)[SUMMARY_COLUMNS]
    plan = {Path(str(s)).stem: {"policies": list(p), "budgets": per_scenario[s]} for s, p in experiments.items()}
    planned = [i["experiments"] for i in read(root).invocations if "experiments" in i]
    if not planned or planned[-1] != plan:  # what the tables report: each scenario's policies and budgets
        save(root, [], {"experiments": plan})
    path = root / "summary.csv"
    ran = {(Path(str(s)).stem, p) for s, policies in experiments.items() for p in policies}
    kept = pd.read_csv(path) if path.exists() else pd.DataFrame(columns=SUMMARY_COLUMNS)
    kept = kept[[pair not in ran for pair in zip(kept["scenario"], kept["policy"])]]  # pairs not run stay
    (pd.concat([kept, summary], ignore_index=True) if len(kept) else summary).to_csv(path, index=False)
    return summary
