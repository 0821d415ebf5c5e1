"""The research notebooks in notebooks/ run top to bottom, headless, with their quick parameters.

Each notebook reads SMOOTHJAX_NOTEBOOK_QUICK=1 in its first cell and then uses small sizes; its key
facts are `assert` statements in its cells (a failing one fails the run), and its last cell prints
"all checks passed". The kernel is this interpreter (`sys.executable`), through a kernel spec
written for the test, so the test does not depend on which `python3` kernel a machine has installed.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = (
    "01_smoothing_functions.ipynb",
    "02_bandlimiting_a_shader.ipynb",
    "03_correlation_and_stability.ipynb",
    "04_optimising_through_smoothing.ipynb",
)
KERNEL = "smoothjax-notebook-test"
CELL_TIMEOUT_S = 300


def _code_cells(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


@pytest.fixture
def notebook_env(tmp_path, monkeypatch):
    """A kernel spec for this interpreter, quick parameters, and scratch folders under tmp_path."""
    spec = tmp_path / "jupyter" / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "smoothjax notebook test",
        "language": "python",
    }))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.setenv("JUPYTER_PLATFORM_DIRS", "1")
    monkeypatch.setenv("SMOOTHJAX_NOTEBOOK_QUICK", "1")
    monkeypatch.setenv("SMOOTHJAX_NOTEBOOK_OUT", str(tmp_path / "out"))
    monkeypatch.setenv("SMOOTHJAX_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("JAX_PLATFORMS", "cpu")
    # Quick runs are dominated by XLA compilation: skip LLVM's optimisations (about a quarter less
    # time; the printed timings then mean nothing, the checks are unaffected).
    flags = os.environ.get("XLA_FLAGS", "")
    monkeypatch.setenv("XLA_FLAGS", (flags + " --xla_backend_optimization_level=0").strip())
    return tmp_path


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_is_committed_clean(name):
    nb = nbformat.read(NOTEBOOK_DIR / name, as_version=4)
    nbformat.validate(nb)
    code = _code_cells(nb)
    assert not any(c.outputs or c.execution_count for c in code), (
        "clear the outputs before committing")
    assert "SMOOTHJAX_NOTEBOOK_QUICK" in code[0].source, "the first code cell holds the parameters"


@pytest.mark.slow
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs(name, notebook_env):
    nb = nbformat.read(NOTEBOOK_DIR / name, as_version=4)
    client = NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name=KERNEL,
                            resources={"metadata": {"path": str(notebook_env)}})
    client.execute()  # raises CellExecutionError if any cell fails, a failed assert included
    code = _code_cells(nb)
    assert all(c.execution_count for c in code), "every code cell ran"
    assert not [o for c in code for o in c.outputs if o.output_type == "error"]
    checks = [line for c in code for line in c.source.splitlines()
              if line.lstrip().startswith("assert ")]
    assert len(checks) >= 3, "the notebook checks its key facts"
    last = "".join(o.get("text", "") for o in code[-1].outputs if o.output_type == "stream")
    assert "all checks passed" in last
