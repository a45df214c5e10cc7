import pytest
from ax.utils.common.logger import ROOT_STREAM_HANDLER

from tests.optim.peers import check_peer


@pytest.mark.slow  # a few seconds a decision: run in CI (make test), not in make test-fast
def test_ax_peer(tmp_path):
    level = ROOT_STREAM_HANDLER.level
    check_peer("ax", "ax-platform", 9, [0, 1, 2], tmp_path)  # the centre, 4 Sobol, then BoTorch
    assert ROOT_STREAM_HANDLER.level == level  # Ax's log level is the caller's again
