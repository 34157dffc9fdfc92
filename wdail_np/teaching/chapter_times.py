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
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..experiments.provenance import code_commit
from ..rl.files import write_json

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = ROOT / "notebooks"
DEFAULT_OUT = os.path.join("wdail_np", "results", "chapter_times.json")
_USAGE = ("import resource\n"
          "s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)\n"
          "print(s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime)")


def _kernel_dir(base: Path) -> Path:
    spec = base / "wdail-np-times"
    spec.mkdir(parents=True)
    env = {k: v for k, v in os.environ.items() if k == "MUJOCO_GL"}
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "wdail_np chapter times", "language": "python", "env": env}), encoding="utf-8")
    return base


def time_chapter(path: Path, kernels: Path, timeout: int = 7200) -> dict:
    """Run one chapter in full mode; returns {"wall_seconds", "cpu_seconds"}."""
    import nbformat
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(_USAGE))
    km = KernelManager(kernel_name="wdail-np-times", kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(kernels)]))
    client = NotebookClient(nb, km=km, timeout=timeout, startup_timeout=120, kernel_name="wdail-np-times",
                            resources={"metadata": {"path": str(path.parent)}})
    t0 = time.time()
    try:
        client.execute()
    finally:
        if km.has_kernel:
            km.shutdown_kernel(now=True)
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
        kernels = _kernel_dir(Path(tmp))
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
