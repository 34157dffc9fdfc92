"""Execute every chapter in notebooks/ top to bottom with WDAIL_FAST=1 (a cell error fails).

The kernel must be the interpreter that runs pytest (in CI: the fresh venv of ``.ci/run``), not
whatever ``python`` a globally installed ``python3`` kernelspec would find on PATH. So the test
writes a temporary kernelspec whose argv is ``sys.executable -m ipykernel_launcher`` and checks,
with one extra cell, that the kernel really runs under ``sys.prefix``.

Each notebook runs with notebooks/ as its working directory, as in Jupyter; it must make the
package importable itself: its first cell imports the installed package (``pip install -r
requirements.txt`` installs it, editable) or, when it is not installed, walks up to the
``pyproject.toml`` that names wdail_np and puts that folder on ``sys.path``. A copy of notebooks/
outside the repository runs too when the package is installed: every chapter runs from such a copy, and
chapter 02 also from notebooks/ itself (the last test).
Deselect with ``python -m pytest -m "not notebook"``.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from wdail_np.teaching.chapter_times import execute_notebook, write_kernelspec

ROOT = Path(__file__).resolve().parents[1]
NB_DIR = ROOT / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("*.ipynb"))
CELL_TIMEOUT = 900  # seconds per cell

pytestmark = pytest.mark.notebook


def _package_installed(cwd: Path) -> bool:
    return subprocess.run([sys.executable, "-c", "import wdail_np"], cwd=cwd, capture_output=True).returncode == 0


@pytest.fixture(scope="module")
def kernel_dir(tmp_path_factory) -> Path:
    return write_kernelspec(tmp_path_factory.mktemp("kernels"), {"WDAIL_FAST": "1"})


@pytest.fixture(scope="module")
def course_copy(tmp_path_factory):
    """notebooks/ copied alone, as a student downloads it, and a kernel that can import the package.

    Where the package is installed (CI: requirements.txt installs it) the copy relies on that;
    where it is not, the kernel gets the repository on PYTHONPATH, as an installed package would be.
    Either way no pyproject.toml lies above the copy, so the first cell cannot fall back on one.
    """
    base = tmp_path_factory.mktemp("course")
    copy = base / "notebooks"
    shutil.copytree(NB_DIR, copy, ignore=shutil.ignore_patterns("homework", ".ipynb_checkpoints", "*.TXT"))
    assert not any((p / "pyproject.toml").exists() for p in copy.parents), "a pyproject.toml above the copy"
    env = {"WDAIL_FAST": "1"} if _package_installed(base) else {"WDAIL_FAST": "1", "PYTHONPATH": str(ROOT)}
    return copy, write_kernelspec(base / "kernels", env)


def _execute(nb, kernels: Path, cwd: Path):
    execute_notebook(nb, kernels, cwd, CELL_TIMEOUT)  # raises CellExecutionError, with the cell's traceback


def test_there_is_a_notebook():
    assert any(p.name.startswith("01_") for p in NOTEBOOKS), "notebooks/01_*.ipynb is missing"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs_top_to_bottom_from_a_copy_outside_the_repository(path, course_copy, monkeypatch):
    """Each chapter, from the copy of notebooks/ (its working directory, as in Jupyter), in fast mode."""
    monkeypatch.setenv("WDAIL_FAST", "1")
    copy, kernels = course_copy
    nb = nbformat.read(copy / path.name, as_version=4)
    probe = nbformat.v4.new_code_cell("import os, sys\nprint(sys.prefix)\nprint(os.environ.get('WDAIL_FAST'))\n"
                                      "print(os.getcwd())")
    nb.cells.append(probe)
    _execute(nb, kernels, copy)
    out = "".join(o.get("text", "") for o in nb.cells[-1].outputs if o.get("output_type") == "stream")
    prefix, fast, cwd = out.splitlines()[:3]
    assert prefix == sys.prefix, f"kernel ran under {prefix}, pytest under {sys.prefix}"
    assert fast == "1"
    assert Path(cwd).resolve() == copy.resolve(), cwd
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.get("output_type") == "error"]
    assert not errors, errors


@pytest.mark.slow
def test_a_chapter_runs_inside_the_repository(kernel_dir, monkeypatch):
    """notebooks/ in the repository, as a student who cloned it opens it (its first cell finds the package
    installed or, failing that, through the pyproject.toml above it)."""
    monkeypatch.setenv("WDAIL_FAST", "1")
    nb = nbformat.read(NB_DIR / "02_input_gradients_and_double_backprop.ipynb", as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell("import os, sys, wdail_np\nprint(sys.prefix)\nprint(os.getcwd())"))
    _execute(nb, kernel_dir, NB_DIR)
    out = "".join(o.get("text", "") for o in nb.cells[-1].outputs if o.get("output_type") == "stream")
    prefix, cwd = out.splitlines()[:2]
    assert prefix == sys.prefix and Path(cwd).resolve() == NB_DIR.resolve(), out
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.get("output_type") == "error"]
    assert not errors, errors
