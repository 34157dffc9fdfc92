"""How long a student waits for each chapter, run for real (without ``WDAIL_FAST``).

    python -m wdail_np.teaching.chapter_times [--chapters 01 07] [--out wdail_np/results/chapter_times.json]

Each chapter runs top to bottom in a fresh kernel of this interpreter (nbclient, as the tests
run them), from ``notebooks/``, and nothing is written back into the notebook. Recorded per
chapter: the wall time, and the CPU time of the kernel and the processes it waited for (user +
system). The chapters compute on one core, so the CPU time is what a student waits on an idle
laptop core; the wall time is what it took on the machine that measured it, which may have been
busy. The file is rewritten after each chapter, and a chapter already in it is skipped (delete
its entry to measure it again), so the measurement can be continued after an interruption.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from ..experiments.provenance import code_commit
from ..io.files import write_json

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = ROOT / "notebooks"
DEFAULT_OUT = os.path.join("wdail_np", "results", "chapter_times.json")
_USAGE = ("import resource\n"
          "s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)\n"
          "print(s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime)")


KERNEL_NAME = "wdail-np"


def write_kernelspec(kernels: Path, env: dict) -> Path:
    """A kernelspec in ``kernels`` whose kernel is this interpreter (``sys.executable``), not whatever
    ``python`` a global ``python3`` kernelspec finds on PATH, with ``env`` added to its environment."""
    spec = kernels / KERNEL_NAME
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": f"Python ({sys.executable})", "language": "python", "env": env}), encoding="utf-8")
    return kernels


def execute_notebook(nb, kernels: Path, cwd: Path, timeout: int) -> None:
    """Run every cell of ``nb`` (in place) in a fresh kernel of ``write_kernelspec``'s spec, working
    directory ``cwd``; raises nbclient's CellExecutionError, with the cell's traceback, on any error.
    The kernel is shut down afterwards (nbclient leaves one it was handed alive)."""
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager
    from nbclient import NotebookClient

    km = KernelManager(kernel_name=KERNEL_NAME, kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(kernels)]))
    client = NotebookClient(nb, km=km, timeout=timeout, startup_timeout=120, kernel_name=KERNEL_NAME,
                            resources={"metadata": {"path": str(cwd)}})
    try:
        client.execute()
    finally:
        if km.has_kernel:
            km.shutdown_kernel(now=True)


def time_chapter(path: Path, kernels: Path, timeout: int = 7200) -> dict:
    """Run one chapter in full mode; returns {"wall_seconds", "cpu_seconds"}."""
    import nbformat

    nb = nbformat.read(path, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(_USAGE))
    t0 = time.time()
    execute_notebook(nb, kernels, path.parent, timeout)
    wall = time.time() - t0
    out = "".join(o.get("text", "") for o in nb.cells[-1].outputs if o.get("output_type") == "stream")
    return {"wall_seconds": round(wall, 1), "cpu_seconds": round(float(out.strip().splitlines()[-1]), 1)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m wdail_np.teaching.chapter_times", description=__doc__.split("\n")[0])
    ap.add_argument("--chapters", nargs="*", default=None, help="two-digit chapter numbers (default: all)")
    ap.add_argument("--out", default=DEFAULT_OUT, help="the JSON file (relative to the current folder)")
    a = ap.parse_args(argv)
    if os.environ.get("WDAIL_FAST"):
        ap.error("unset WDAIL_FAST: this measures the chapters as a student runs them")
    paths = sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"))
    if a.chapters:
        paths = [p for p in paths if p.name[:2] in a.chapters]
    record = json.loads(Path(a.out).read_text(encoding="utf-8")) if os.path.exists(a.out) else {"chapters": {}}
    record.update(command="python -m wdail_np.teaching.chapter_times" + (f" --chapters {' '.join(a.chapters)}" if a.chapters else ""),
                  nproc=os.cpu_count())
    with tempfile.TemporaryDirectory() as tmp:
        kernels = write_kernelspec(Path(tmp), {k: v for k, v in os.environ.items() if k == "MUJOCO_GL"})
        for p in paths:
            if p.name in record["chapters"]:
                print(f"{p.name}: measured already ({record['chapters'][p.name]}), skipped")
                continue
            print(f"{p.name}: running ...", flush=True)
            load = os.getloadavg()[0]
            t = time_chapter(p, kernels)
            t.update(load_before=round(load, 2), code_commit=code_commit(), date=time.strftime("%Y-%m-%d %H:%M"))
            record["chapters"][p.name] = t
            write_json(a.out, record)
            print(f"{p.name}: {t['cpu_seconds']:.0f} s CPU, {t['wall_seconds']:.0f} s wall", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
