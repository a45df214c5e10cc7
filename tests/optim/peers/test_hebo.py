import pytest
import numpy as np
import torch

from tests.optim.peers import check_peer


@pytest.mark.slow  # a few seconds a decision: run in CI (make test), not in make test-fast
def test_hebo_peer(tmp_path):
    np.random.seed(7)
    torch.manual_seed(7)
    threads = torch.get_num_threads()
    numpy_state, torch_state = np.random.get_state(), torch.get_rng_state()
    check_peer("hebo", "HEBO", 15, [0, 1, 2], tmp_path)  # 3 Sobol (d + 1), then the GP and MACE
    # HEBO draws from the global generators and sets torch's threads: the caller's are kept
    assert torch.get_num_threads() == threads
    assert torch.equal(torch.get_rng_state(), torch_state)
    after = np.random.get_state()
    assert np.array_equal(after[1], numpy_state[1]) and after[2:] == numpy_state[2:]
