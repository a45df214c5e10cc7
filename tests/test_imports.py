"""The package's layers: no import cycle between stormbo's modules or between its packages,
lazy imports (inside functions) and type-checking imports included, and every import goes
down the layers (an independent walk of the source's syntax trees, nothing imported)."""

import ast
import subprocess
import sys
from pathlib import Path

import stormbo

ROOT = Path(stormbo.__file__).parent

#: The top-level parts of stormbo, lowest first: a part imports only from itself and the parts before it.
LAYERS = ["validation", "progress", "objectives", "engine", "storms", "envs", "control", "scenarios", "models",
          "acquisition", "optim", "plotting", "experiments", "cli", "__main__"]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in ROOT.rglob("*.py")}


def imported(path: Path) -> set[str]:
    """The stormbo modules ``path`` imports anywhere in it (a package's ``__init__`` where the
    name imported is not a module of its own)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in MODULES else node.module
                     for a in node.names]
        else:
            continue
        found.update(n for n in names if n == "stormbo" or n.startswith("stormbo."))
    return found


GRAPH = {name: imported(path) - {name} for name, path in MODULES.items()}


def part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_walk_sees_the_imports():
    # the oracle itself: a known import is found, lazy ones too
    assert "stormbo.engine.run" in GRAPH["stormbo.envs.swmm"]
    assert any(m.startswith("stormbo.optim") for m in GRAPH["stormbo.experiments.compare"])


def test_no_cycle_between_modules():
    assert cycles(GRAPH) == []


def test_no_cycle_between_parts():
    parts = {}
    for source, targets in GRAPH.items():
        parts.setdefault(part(source), set()).update(part(t) for t in targets if part(t) != part(source))
    assert cycles(parts) == []


def test_imports_go_down_the_layers():
    assert set(filter(None, map(part, MODULES))) == set(LAYERS)
    upward = sorted((s, t) for s, ts in GRAPH.items() for t in ts
                    if part(t) and part(s) and LAYERS.index(part(t)) > LAYERS.index(part(s)))
    assert upward == []


def test_no_module_over_400_lines():
    assert {name: n for name, path in MODULES.items() if (n := len(path.read_text().splitlines())) > 400} == {}


def test_star_import_works_for_every_module_that_lists_all():
    """``from stormbo.X import *`` for every module whose source lists ``__all__``: each name
    it lists is there (defined, imported, a submodule, or given lazily by ``__getattr__``)."""
    listing = sorted(name for name, path in MODULES.items() if "__all__" in path.read_text())
    assert "stormbo.experiments.uq" in listing
    for name in listing:
        exec(f"from {name} import *", {})  # an AttributeError or ImportError names the missing one


QUIET_SCRIPT = """
import torch
from stormbo.envs import SWMMEnv
from stormbo.objectives import FlowExceedance, Flooding
from stormbo.optim import BayesianOptimization

if __name__ == "__main__":
    env = SWMMEnv("pystorms:theta", ["1", "2"], FlowExceedance("8", 0.5, weight=10.0) + Flooding("P1"),
                  max_workers=2)
    print("shape", tuple(env(torch.rand(3, 2, dtype=torch.double)).shape))
    result = BayesianOptimization(env, budget=5, seed=0, n_init=4, progress=False).run()
    print("evaluations", len(result.history))
"""


def test_plain_library_use_prints_nothing_but_its_own_output(tmp_path):
    # a user's script: the env's worker processes, a BO run, the end of the interpreter (the
    # env left open, as scripts do): no third-party warning, no error at shutdown
    script = tmp_path / "script.py"
    script.write_text(QUIET_SCRIPT)
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stderr == ""
    assert out.stdout.splitlines() == ["shape (3, 1)", "evaluations 5"]
