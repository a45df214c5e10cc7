r"""Seeded multi-run comparisons of optimizers on Dask, with statistics and plots."""

from stormbo.benchmark.compare import Problem, compare, run_one
from stormbo.benchmark.summary import summarize, summary_markdown

__all__ = ["Problem", "compare", "run_one", "summarize", "summary_markdown"]
