import numpy as np
import pytest

from stormbo.envs import Gamma, GammaPystorms, Theta
from stormbo.envs.simulation import SimulationError, Task, run
from tests.envs.conftest import imports_torch


def test_run_is_deterministic_and_counts_every_step():
    task = Gamma()._task(np.array([0.3, 0.6, 0.2, 0.9]))
    a, b = run(task), run(task)
    assert a.value == b.value  # bit for bit
    assert a.steps == b.steps > 10_000


@pytest.mark.parametrize("env, x", [(Theta(), [0.0, 0.0]), (GammaPystorms(), [0.0] * 11)])
def test_deferred_flooding_reads_equal_reading_every_step(env, x):
    task = env._task(np.array(x))
    deferred = run(task)  # flooding read only if the node flooded, then re-run
    eager = run(Task(task.inp, task.settings, task.objective, record=env.record))
    flooding = [r for r in env.record if r.quantity == "flooding"]
    assert any(eager.series[r].max() > 0 for r in flooding), "the decision should flood"
    assert deferred.value == eager.value


def test_swmm_error_carries_code_and_message(tmp_path):
    bad = tmp_path / "bad.inp"
    bad.write_text("[JUNCTIONS]\nJ1 not-a-number 0 0\n")
    with pytest.raises(SimulationError, match="ERROR 211") as info:
        run(Task(str(bad)))
    assert info.value.code == 211
    assert any("211" in m for m in info.value.messages)
    assert list(tmp_path.iterdir()) == [bad]  # nothing written next to the .inp


def test_simulation_side_does_not_import_torch():
    code = (
        "from stormbo.envs import Theta\n"
        "from stormbo.envs.simulation import run\n"
        "import numpy as np\n"
        "r = run(Theta()._task(np.array([0.5, 0.5])))\n"
        "assert r.value > 0"
    )
    assert not imports_torch(code)
