r"""Genetic algorithms with DEAP: a fair real-coded GA, and the paper's GA for history.

``preset="real"``: what a GA for continuous settings should be. Individuals are lists of
floats; a population of 6; parents by tournaments of 3; bounded simulated binary crossover
(``cxSimulatedBinaryBounded``, eta 2) and bounded polynomial mutation
(``mutPolynomialBounded``, eta 5, per-gene probability ``1/d``); survival of the best of parents and offspring (``mu + lambda``,
so the best decision is never lost: elitism). Every evaluation is counted, the initial
population included, and a decision already simulated (an unchanged clone, or a child equal
to its parent) is never simulated again. The defaults were chosen
for a 30-evaluation budget by measurement, on standard test functions rather than on the
scenarios (``benchmarks/ga_tuning.py``: 54 configurations, 20 seeds, Rosenbrock, Ackley, Levy
and Styblinski-Tang in d = 4 and 11; this one ranked first in both grids tried).

``preset="paper"`` reproduces the configuration of the paper's code (kLabUM/BaeOpt,
``basicGA_gamma.py`` / ``basicGA_epsilon.py``), adapted to count every evaluation:
population 10 for d <= 4 (gamma) and 20 otherwise (epsilon), ``cxTwoPoint`` with probability
0.5, ``mutFlipBit(indpb=0.05)`` with probability 0.5 (gamma) / 0.2 (epsilon), tournaments of 3,
the offspring replacing the population. Its defects are kept on purpose, documented here:

- ``mutFlipBit`` on continuous genes sets a gene to ``float(not gene)``: every non-zero
  setting becomes 0.0 and 0.0 becomes 1.0, so mutation only ever closes or opens a valve
  fully;
- no elitism: the best individual can be lost from one generation to the next (the best
  evaluation is still reported, from the history);
- every individual whose fitness was invalidated is simulated again, even when crossover
  or mutation left it equal to a decision already simulated: budget spent on repeats.

Two defects of the original are not reproduced, because they are bugs of bookkeeping rather
than of the algorithm: ``cxTwoPoint`` on numpy-array individuals swaps views (here
individuals are lists), and the original did not count the initial population in its
budget and seeded ``random`` from the clock in one variant (here every evaluation counts
and the seed is honoured).

Each generation is DEAP's own steps: ``selTournament`` for the parents, ``varAnd`` for
crossover and mutation (and ``selBest`` for the survivors of the elitist form); every
variation operator keeps the decisions inside the bounds (the bounded SBX and polynomial
mutation by their definition; the paper's flip-bit sets 0 or 1, so it needs unit bounds).

DEAP draws from Python's global ``random`` module; each GA keeps its own
``random.Random(seed)`` and swaps it in only around DEAP's calls, so runs are reproducible
whatever else uses ``random``.
"""

from __future__ import annotations

import random
from contextlib import contextmanager
from typing import Any

import numpy as np
from deap import algorithms, base, tools

from stormbo.optim.base import BlackBox, Optimizer, from_unit
from stormbo.optim.evaluations import Evaluations
from stormbo.validation import choice, integer


class _Fitness(base.Fitness):
    weights = (-1.0,)  # minimize


class _Individual(list):
    def __init__(self, genes):
        super().__init__(genes)
        self.fitness = _Fitness()


@contextmanager
def _global_random(rng: random.Random):
    """Let DEAP's calls to the ``random`` module draw from ``rng`` (and only those)."""
    saved = random.getstate()
    random.setstate(rng.getstate())
    try:
        yield
    finally:
        rng.setstate(random.getstate())
        random.setstate(saved)


PRESETS = {
    # tuned by benchmarks/ga_tuning.py: best mean rank over 8 test problems (d = 4, 11)
    "real": dict(population=6, cxpb=0.9, mutpb=1.0, eta_crossover=2.0, eta_mutation=5.0, indpb=None,
                 tournsize=3, elitist=True, deduplicate=True),
    "paper": dict(population=None, cxpb=0.5, mutpb=None, indpb=0.05, tournsize=3, elitist=False,
                  deduplicate=False),
}


class GeneticAlgorithm(Optimizer):
    r"""A DEAP genetic algorithm under an exact evaluation budget.

    Args:
        objective: Callable ``n x d -> n x 1`` with ``bounds`` (``2 x d``).
        budget: Number of evaluations, the initial population included.
        seed: Seed of the GA's own ``random.Random``.
        preset: ``"real"`` (the fair real-coded GA) or ``"paper"`` (the paper's GA).
        population: Population size (and offspring per generation). This and what follows:
            None (default) takes the preset's value (:data:`PRESETS`).
        cxpb: Probability that a pair of parents is crossed.
        mutpb: Probability that an offspring is mutated.
        indpb: Per-gene mutation probability (``real`` default: ``1/d``).
        tournsize: Tournament size of parent selection.
        eta_crossover: SBX distribution index (``real`` only).
        eta_mutation: Polynomial mutation distribution index (``real`` only).
        elitist: Survival of the best of parents and offspring (``mu + lambda``) instead
            of the offspring replacing the population.
        deduplicate: Never simulate a decision twice (reuse its performance).
        **kwargs: ``out``, ``resume``, ``progress``, ``initial_X`` as for :class:`Optimizer`.
    """

    name = "ga"
    accepts_initial_X = True  # the warm start takes the first places of the initial population

    def __init__(self, objective: BlackBox, budget: int = 30, seed: int = 0, preset: str = "real", *,
                 population: int | None = None, cxpb: float | None = None, mutpb: float | None = None,
                 indpb: float | None = None, tournsize: int | None = None, eta_crossover: float | None = None,
                 eta_mutation: float | None = None, elitist: bool | None = None, deduplicate: bool | None = None,
                 **kwargs: Any):
        choice(preset, "preset", PRESETS)
        super().__init__(objective, budget, seed, **kwargs)
        given = {k: v for k, v in dict(population=population, cxpb=cxpb, mutpb=mutpb, indpb=indpb, tournsize=tournsize,
                                       eta_crossover=eta_crossover, eta_mutation=eta_mutation, elitist=elitist,
                                       deduplicate=deduplicate).items() if v is not None}
        unknown = set(given) - set(PRESETS[preset])
        if unknown:
            raise ValueError(f"preset {preset!r} has no {', '.join(sorted(unknown))} (options of preset 'real')")
        self.preset = preset
        self.name = "ga" if preset == "real" else "ga-paper"
        if preset == "paper" and not (np.all(self.bounds[0] == 0.0) and np.all(self.bounds[1] == 1.0)):
            raise ValueError(f"the paper's GA needs bounds [0, 1] in every dimension (its mutFlipBit sets a "
                             f"setting to 0 or 1), got {self.bounds.tolist()}")
        p = {**PRESETS[preset], **given}
        small = self.dim <= 4
        if p["population"] is None:
            p["population"] = 10 if small else 20
        if p["mutpb"] is None:
            p["mutpb"] = 0.5 if small else 0.2
        if p["indpb"] is None:
            p["indpb"] = 1.0 / self.dim
        p["population"] = integer(p["population"], "population", 2)
        self.params = p

    def config(self) -> dict:
        return {**super().config(), "preset": self.preset, **self.params}

    def _toolbox(self) -> base.Toolbox:
        p, toolbox = self.params, base.Toolbox()
        low, up = self.bounds[0].tolist(), self.bounds[1].tolist()
        if self.preset == "real":
            toolbox.register("mate", tools.cxSimulatedBinaryBounded, eta=p["eta_crossover"], low=low, up=up)
            toolbox.register("mutate", tools.mutPolynomialBounded, eta=p["eta_mutation"], low=low, up=up,
                             indpb=p["indpb"])
        else:
            toolbox.register("mate", tools.cxTwoPoint if self.dim > 1 else lambda a, b: (a, b))
            toolbox.register("mutate", tools.mutFlipBit, indpb=p["indpb"])
        toolbox.register("select", tools.selTournament, tournsize=p["tournsize"])
        return toolbox

    def _optimize(self, evaluations: Evaluations) -> dict:
        self._seen = {}  # decision -> performance: a repeated decision is never re-simulated
        p, toolbox, rng = self.params, self._toolbox(), random.Random(self.seed)
        size = min(p["population"], self.budget)
        population = [_Individual(from_unit(np.array([rng.random() for _ in range(self.dim)]), self.bounds).tolist())
                      for _ in range(size)]
        for k, (x, y) in enumerate(zip(evaluations.X[:size], evaluations.y)):  # initial_X opens the population
            population[k] = _Individual(x.tolist())
            population[k].fitness.values = (float(y),)
            self._seen[tuple(population[k])] = float(y)
        self._evaluate(evaluations, [ind for ind in population if not ind.fitness.valid])
        generation = 0
        while evaluations.remaining > 0:
            generation += 1
            with _global_random(rng):
                offspring = algorithms.varAnd(toolbox.select(population, p["population"]), toolbox, p["cxpb"],
                                              p["mutpb"])
            self._evaluate(evaluations, [ind for ind in offspring if not ind.fitness.valid])
            offspring = [ind for ind in offspring if ind.fitness.valid]
            if p["elitist"]:
                population = tools.selBest(population + offspring, p["population"])
            elif offspring:
                population = offspring
            if generation > 100 * self.budget:  # pragma: no cover - nothing ever varies
                raise RuntimeError("the GA produced no new individual in many generations")
        return {"generations": generation}

    def _evaluate(self, evaluations: Evaluations, individuals: list) -> None:
        """Simulate the new decisions among ``individuals`` (up to the budget left)."""
        if not self.params["deduplicate"]:  # the paper's GA simulates whatever lost its fitness
            individuals = individuals[: evaluations.remaining]
            if individuals:
                for ind, value in zip(individuals, evaluations.evaluate(np.array(individuals))):
                    ind.fitness.values = (float(value),)
            return
        for ind in individuals:
            if tuple(ind) in self._seen:
                ind.fitness.values = (self._seen[tuple(ind)],)
        new = list(dict.fromkeys(tuple(ind) for ind in individuals if not ind.fitness.valid))
        new = new[: evaluations.remaining]
        if new:
            for x, value in zip(new, evaluations.evaluate(np.array(new))):
                self._seen[x] = float(value)
        for ind in individuals:
            if not ind.fitness.valid and tuple(ind) in self._seen:
                ind.fitness.values = (self._seen[tuple(ind)],)
