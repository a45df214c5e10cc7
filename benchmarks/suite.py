"""The A/B development suite: every kind of problem stormbo offers, by name.

| kind | problems (d) |
|---|---|
| static decisions | theta (2), gamma (4), zeta (4), alpha (5), epsilon (11) |
| closed-loop policies | theta-depth-rule (6), gamma-schedule (8), epsilon-constant-flow (11), gamma-depth-rule (12), epsilon-equal-filling (13) |
| synthetic cliffs | ackley5c (5), basins6c (6), levy8c (8); their scalar forms ackley5, basins6, levy8 |

Each problem has its budget and its number of A/B seeds (0 .. seeds - 1): many for the cheap
ones, few for epsilon (7-25 s a simulation), whose problems run only when named. The
published comparison tables use seeds from 1000 on, which no A/B uses.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from synthetic import SYNTHETIC, SYNTHETIC_TERMS, Synthetic, SyntheticTerms


@dataclass(frozen=True)
class Problem:
    """One problem of the suite: its kind, size, budget and A/B seeds."""

    kind: str  # "static", "closed-loop" or "synthetic"
    dim: int
    budget: int
    seeds: int
    scenario: str = ""
    policy: str = ""


PROBLEMS: dict[str, Problem] = {
    # static decisions of pystorms' networks (time-weighted volumes: zeta m3, alpha ft3, gamma ft3 + penalties)
    "theta": Problem("static", 2, 20, 20, "theta"),
    "gamma": Problem("static", 4, 30, 20, "gamma"),
    "zeta": Problem("static", 4, 30, 20, "zeta"),
    "alpha": Problem("static", 5, 30, 20, "alpha"),
    "epsilon": Problem("static", 11, 30, 10, "epsilon"),
    # closed-loop policies tuned by BO
    "theta-depth-rule": Problem("closed-loop", 6, 30, 20, "theta", "depth-rule"),
    "gamma-schedule": Problem("closed-loop", 8, 60, 10, "gamma", "schedule"),
    "gamma-depth-rule": Problem("closed-loop", 12, 60, 10, "gamma", "depth-rule"),
    "epsilon-constant-flow": Problem("closed-loop", 11, 100, 5, "epsilon", "constant-flow"),
    "epsilon-equal-filling": Problem("closed-loop", 13, 100, 5, "epsilon", "equal-filling"),
    # BO in batches (benchmarks/batch.py): 64 simulations, 8 rounds of 8
    "gamma-64": Problem("static", 4, 64, 10, "gamma"),
    "epsilon-64": Problem("static", 11, 64, 5, "epsilon"),
    # synthetic cliffs (plain numpy): with their plateaus as terms, and as one scalar
    **{name: Problem("synthetic", d, 30, 20) for name, (_, d) in SYNTHETIC.items()},
}
#: Problems run when none are named (epsilon's only when named: hours a seed).
DEFAULT_SUITE = ["theta", "gamma", "zeta", "alpha", "theta-depth-rule", "gamma-schedule", "gamma-depth-rule",
                 "ackley5c", "basins6c", "levy8c"]
EXPENSIVE = ["epsilon", "epsilon-constant-flow", "epsilon-equal-filling", "epsilon-64"]


def make_problem(name: str) -> Any:
    """The problem's objective, simulating in the calling process (``max_workers=0``)."""
    if name in SYNTHETIC:
        f, d = SYNTHETIC[name]
        if name in SYNTHETIC_TERMS:
            return SyntheticTerms(name, d, f, *SYNTHETIC_TERMS[name])
        return Synthetic(name, d, f)
    problem = PROBLEMS[name]
    if problem.policy:
        from stormbo.experiments.control import PolicyProblem

        return PolicyProblem(problem.scenario, problem.policy)(max_workers=0)
    from stormbo.scenarios import make_env

    return make_env(problem.scenario, max_workers=0)
