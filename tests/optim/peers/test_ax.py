import subprocess
import sys

from ax.utils.common.logger import ROOT_STREAM_HANDLER

from tests.optim.peers import check_peer


def test_ax_peer_in_four_evaluations(tmp_path):
    check_peer("ax", "ax-platform", 4, [0], tmp_path, better=None)  # the centre and 3 Sobol


def test_ax_peer(tmp_path, peer_check):
    level = ROOT_STREAM_HANDLER.level
    peer_check("ax", "ax-platform", 9, [0, 1, 2], tmp_path)  # the centre, 4 Sobol, then BoTorch
    assert ROOT_STREAM_HANDLER.level == level  # Ax's log level is the caller's again


def test_ax_import_prints_nothing():
    """Ax logs "Ax SQL storage initialized ..." at INFO when first imported; a user running
    the ax peer (e.g. a Dask worker's first task) must not see it."""
    code = "from stormbo.optim.peers.ax import Ax; Ax.require(); import logging; print(logging.root.manager.disable)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stderr == ""
    assert done.stdout.strip() == "0"  # logging is enabled again after the import
