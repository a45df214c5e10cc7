"""The tutorial notebooks run top to bottom in quick mode and draw their figures.

Each notebook in ``notebooks/`` is executed with nbclient on an in-memory copy (the committed file
is never written; the executed copy goes to the test's temporary directory), with
``STORMBO_QUICK=1`` (small budgets, same steps) and ``notebooks/`` as the working directory, as
a reader would run it. A cell that raises fails the test; so does a notebook that draws no figure
or prints a warning.
"""

from __future__ import annotations

import re
from pathlib import Path

import nbclient
import nbformat
import pytest

NOTEBOOKS_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOKS_DIR.glob("*.ipynb"))

#: Lines of a stderr stream that are a Python warning (``file:line: SomethingWarning: ...``) or a
#: logged warning (``... - WARNING - ...``).
WARNING_LINE = re.compile(r"^\S.*:\d+: \w*Warning: |\bWARNING\b")


@pytest.fixture(params=NOTEBOOKS, ids=lambda path: path.stem)
def notebook(request) -> Path:
    """Each notebook in turn (the slow tier: tests/conftest.py)."""
    return request.param


def test_notebooks_exist():
    assert len(NOTEBOOKS) >= 5, f"expected the tutorial notebooks in {NOTEBOOKS_DIR}"


def test_notebook_runs(notebook: Path, tmp_path: Path, monkeypatch):
    path = notebook
    monkeypatch.setenv("STORMBO_QUICK", "1")  # inherited by the kernel
    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # one torch thread, as the rest of the suite
    # The one third-party warning pyproject's filterwarnings also ignores: torch >= 2.14
    # warns (FutureWarning, shown in a kernel) when gpytorch/linear_operator call
    # torch.jit.script at import. Every other warning still fails the notebook.
    monkeypatch.setenv("PYTHONWARNINGS", "ignore:`torch.jit.script` is deprecated")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOKS_DIR)}}
    )
    try:
        client.execute()
    finally:
        nbformat.write(nb, tmp_path / path.name)  # the executed copy, for a look after a failure

    outputs = [out for cell in nb.cells if cell.cell_type == "code" for out in cell.get("outputs", [])]
    images = [out for out in outputs if out.get("output_type") in ("display_data", "execute_result")
              and "image/png" in out.get("data", {})]
    assert images, f"{path.name} drew no figure"
    stderr = "".join(out.get("text", "") for out in outputs
                     if out.get("output_type") == "stream" and out.get("name") == "stderr")
    warnings = [line for line in stderr.splitlines() if WARNING_LINE.search(line)]
    assert not warnings, f"{path.name} printed warnings:\n" + "\n".join(warnings)
