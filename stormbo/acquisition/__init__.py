r"""Acquisition functions from BoTorch by name, optimized with ``optimize_acqf``; Thompson
sampling for noisy objectives."""

from stormbo.acquisition.factory import (
    ACQUISITIONS,
    default_acquisition,
    make_acquisition,
    optimize_acquisition,
)
from stormbo.acquisition.thompson import thompson_sampling

__all__ = ["ACQUISITIONS", "default_acquisition", "make_acquisition", "optimize_acquisition", "thompson_sampling"]
