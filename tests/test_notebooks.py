"""Execute every chapter in notebooks/ top to bottom with WDAIL_FAST=1 (a cell error fails).

The kernel must be the interpreter that runs pytest (in CI: the fresh venv of ``.ci/run``), not
whatever ``python`` a globally installed ``python3`` kernelspec would find on PATH. So the test
writes a temporary kernelspec whose argv is ``sys.executable -m ipykernel_launcher`` and checks,
with one extra cell, that the kernel really runs under ``sys.prefix``.

Each notebook runs with notebooks/ as its working directory, as in Jupyter; it must make the
package importable itself (its first cell puts the repository root on ``sys.path``).
Deselect with ``python -m pytest -m "not notebook"``.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import nbformat
import pytest
from jupyter_client.kernelspec import KernelSpecManager
from jupyter_client.manager import KernelManager
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
NB_DIR = ROOT / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("*.ipynb"))
KERNEL_NAME = "wdail-np-pytest"
CELL_TIMEOUT = 900  # seconds per cell

pytestmark = pytest.mark.notebook


@pytest.fixture(scope="module")
def kernel_dir(tmp_path_factory) -> Path:
    kernels = tmp_path_factory.mktemp("kernels")
    spec_dir = kernels / KERNEL_NAME
    spec_dir.mkdir()
    spec = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": f"Python ({sys.executable})",
        "language": "python",
        "env": {"WDAIL_FAST": "1"},
    }
    (spec_dir / "kernel.json").write_text(json.dumps(spec), encoding="utf-8")
    return kernels


def test_there_is_a_notebook():
    assert any(p.name.startswith("01_") for p in NOTEBOOKS), "notebooks/01_*.ipynb is missing"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs_top_to_bottom(path, kernel_dir, monkeypatch):
    monkeypatch.setenv("WDAIL_FAST", "1")
    nb = nbformat.read(path, as_version=4)
    probe = nbformat.v4.new_code_cell("import os, sys\nprint(sys.prefix)\nprint(os.environ.get('WDAIL_FAST'))")
    nb.cells.append(probe)
    km = KernelManager(kernel_name=KERNEL_NAME,
                       kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(kernel_dir)]))
    client = NotebookClient(nb, km=km, timeout=CELL_TIMEOUT, startup_timeout=120,
                            kernel_name=KERNEL_NAME, resources={"metadata": {"path": str(NB_DIR)}})
    client.execute()  # raises CellExecutionError, with the cell's traceback, on any error
    out = "".join(o.get("text", "") for o in nb.cells[-1].outputs if o.get("output_type") == "stream")
    prefix, fast = out.splitlines()[:2]
    assert prefix == sys.prefix, f"kernel ran under {prefix}, pytest under {sys.prefix}"
    assert fast == "1"
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.get("output_type") == "error"]
    assert not errors, errors
