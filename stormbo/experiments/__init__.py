r"""The experiments of stormbo: seeded multi-run comparisons on Dask, and the tables and figures
of docs/results.md.

- :mod:`~stormbo.experiments.compare`: seeds x optimizers x a budget on Dask (the paper's Table 1),
  on the embedded cluster or any scheduler (:mod:`~stormbo.experiments.cluster`), with tables and
  Wilcoxon tests (:mod:`~stormbo.experiments.summary`);
- :mod:`~stormbo.experiments.control`: closed-loop policies tuned by BO against static BO;
- :mod:`~stormbo.experiments.risk`: risk-aware BO against the other ways to a robust decision;
- :mod:`~stormbo.experiments.uncertain_gamma`: decisions for the design storm against an ensemble;
- :mod:`stormbo.experiments.uq`: the storm-ensemble experiment (the paper's Fig. 6).
"""

from stormbo.experiments.compare import Problem, compare, run_one
from stormbo.experiments.summary import summarize, summary_markdown

__all__ = ["Problem", "compare", "run_one", "summarize", "summary_markdown"]
