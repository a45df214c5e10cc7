"""Independent oracles of the tests: pystorms' own step loops and the pystorms authors'
controllers (run in subprocesses: pystorms allows one scenario per process), a hand-written
loop on ``swmm.toolkit`` (:mod:`tests.oracles.hand_loop`), and pystorms' configurations; and
:func:`cut`, a scenario on a copy of its network cut to its first hours, on which the fast tier
runs both sides of a comparison (the slow tier runs the whole networks)."""

import json
import subprocess
import sys
from pathlib import Path

ORACLE = Path(__file__).with_name("pystorms_oracle.py")
EPSILON_ORACLE = Path(__file__).with_name("epsilon_controllers_oracle.py")


def imports_torch(code: str) -> bool:
    """Whether running ``code`` in a fresh interpreter leaves torch imported (it must run)."""
    out = subprocess.run([sys.executable, "-c", "import sys\n" + code + "\nprint('torch' in sys.modules)"],
                         capture_output=True, text=True, check=True)
    return out.stdout.strip().splitlines()[-1] == "True"


def oracle(name, actions, inp=None):
    """pystorms' own step loop (``gamma4``: the paper's code's loss), in a subprocess
    (on a copy of ``inp`` instead of pystorms' network if given)."""
    out = subprocess.run(
        [sys.executable, str(ORACLE), name, ",".join(repr(float(a)) for a in actions)] + ([str(inp)] if inp else []),
        capture_output=True, text=True, timeout=600,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout)["value"]


def pystorms_config(name: str) -> dict:
    """pystorms' own configuration of scenario ``name`` (its action space, its performance targets)."""
    import yaml
    from pystorms.config import load_config

    class SafeWithTuples(yaml.SafeLoader):
        """The safe loader plus the one Python tag pystorms' files use (``python/tuple``)."""

    SafeWithTuples.add_constructor("tag:yaml.org,2002:python/tuple", lambda loader, node: tuple(
        loader.construct_sequence(node)))
    with open(load_config(name)) as f:
        loader = SafeWithTuples(f)
        try:
            return loader.get_single_data()
        finally:
            loader.dispose()


_TARGET = {"flow": "flow", "flooding": "flooding", "depthN": "depth", "loading": "pollutant"}


def pystorms_targets(name: str) -> set[tuple[str, str]]:
    """``{(id, quantity)}`` of pystorms' performance targets, in :class:`Reading`'s words."""
    return {(i, _TARGET[q]) for i, q in pystorms_config(name)["performance_targets"]}


def objective_targets(env) -> set[tuple[str, str]]:
    """``{(id, quantity)}`` that an env's objective reads of the network's objects (per step and at
    the end; not the system's clock or flow units, which pystorms has no reader for)."""
    return {(r.id, r.quantity) for r in env.objective.readings + env.objective.final_readings if r.kind != "system"}


def epsilon_controller_oracle(controller, params, *options):
    """pystorms' epsilon under the authors' ``controller`` rule (epsilon_controllers_oracle.py),
    in a subprocess: ``(performance, number of actions)``."""
    out = subprocess.run([sys.executable, str(EPSILON_ORACLE), controller, ",".join(repr(float(p)) for p in params),
                          *options], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads(out.stdout)
    return result["value"], result["actions"]


def cut(env, hours, directory, **options):
    """``env``'s problem (its policy or controls, fixed links, objective, recordings and name)
    on a copy of the network it runs that ends ``hours`` after its start, written to
    ``directory``: what a test runs, and pystorms runs too (``oracle(name, x, short.run_inp)``),
    in seconds where the whole network takes minutes. ``options`` go to the new env
    (default: ``max_workers=0``, the simulations in this process)."""
    from stormbo.engine.inp import resolve_inp, set_end
    from stormbo.envs import SWMMEnv

    path = Path(directory) / f"{env.name}-{hours:g}h.inp"
    lines = Path(resolve_inp(env.run_inp)).read_text().splitlines()
    path.write_text("\n".join(set_end(lines, hours * 60.0)) + "\n")
    options.setdefault("max_workers", 0)
    if not env.held:
        options.setdefault("control_step", env.control_step)
    return SWMMEnv(path, env.objective, policy=env.policy, fixed=env.fixed or None, record=env.record,
                   name=env.name, **options)
