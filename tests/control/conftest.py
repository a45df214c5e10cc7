import json
import subprocess
import sys
from pathlib import Path

import pytest

EPSILON_ORACLE = Path(__file__).with_name("epsilon_controllers_oracle.py")


def epsilon_controller_oracle(controller, params, *options):
    """pystorms' epsilon under the authors' ``controller`` rule (epsilon_controllers_oracle.py),
    in a subprocess: ``(performance, number of actions)``."""
    out = subprocess.run([sys.executable, str(EPSILON_ORACLE), controller, ",".join(repr(float(p)) for p in params),
                          *options], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads(out.stdout)
    return result["value"], result["actions"]


@pytest.fixture(scope="session")
def epsilon_oracle():
    return epsilon_controller_oracle
