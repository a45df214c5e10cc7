import numpy as np
import pytest
import torch

BO_FAST = {"num_restarts": 2, "raw_samples": 32}  # a small acquisition search: tests of the evaluation path


class Branin:
    """A cheap plain-function objective (with bounds), counting its evaluations."""

    name = "branin"

    def __init__(self):
        self.bounds = torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.double)
        self.calls = 0

    def __call__(self, X):
        self.calls += len(X)
        x1, x2 = 15 * X[:, 0] - 5, 15 * X[:, 1]
        y = (x2 - 5.1 / (4 * np.pi**2) * x1**2 + 5 / np.pi * x1 - 6) ** 2 + 10 * (1 - 1 / (8 * np.pi)) * torch.cos(x1) + 10
        return y.unsqueeze(-1)


@pytest.fixture
def branin():
    return Branin()


def same_history(a, b):
    """Bit-for-bit equal histories, but for the wall-time column."""
    return a.drop(columns="seconds").equals(b.drop(columns="seconds"))
