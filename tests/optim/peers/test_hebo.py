import numpy as np
import torch

from tests.optim.peers import check_peer


def test_hebo_peer_in_four_evaluations(tmp_path):
    check_peer("hebo", "HEBO", 4, [0], tmp_path, better=None)  # 3 Sobol, then one of the GP and MACE


def test_hebo_peer(tmp_path, peer_check):
    np.random.seed(7)
    torch.manual_seed(7)
    threads = torch.get_num_threads()
    numpy_state, torch_state = np.random.get_state(), torch.get_rng_state()
    peer_check("hebo", "HEBO", 15, [0, 1, 2], tmp_path)  # 3 Sobol (d + 1), then the GP and MACE
    # HEBO draws from the global generators and sets torch's threads: the caller's are kept
    assert torch.get_num_threads() == threads
    assert torch.equal(torch.get_rng_state(), torch_state)
    after = np.random.get_state()
    assert np.array_equal(after[1], numpy_state[1]) and after[2:] == numpy_state[2:]
