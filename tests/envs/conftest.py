import json
import subprocess
import sys
from pathlib import Path

import pytest

ORACLE = Path(__file__).with_name("pystorms_oracle.py")


def imports_torch(code: str) -> bool:
    """Whether running ``code`` in a fresh interpreter leaves torch imported (it must run)."""
    out = subprocess.run([sys.executable, "-c", "import sys\n" + code + "\nprint('torch' in sys.modules)"],
                         capture_output=True, text=True, check=True)
    return out.stdout.strip().splitlines()[-1] == "True"


def oracle(name, actions):
    """pystorms' own step loop (``gamma4``: the paper's code's loss), in a subprocess."""
    out = subprocess.run(
        [sys.executable, str(ORACLE), name, ",".join(repr(float(a)) for a in actions)],
        capture_output=True, text=True, timeout=600,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout)["value"]


@pytest.fixture(scope="session")
def pystorms_oracle():
    return oracle
