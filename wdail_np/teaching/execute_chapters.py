"""Executed copies of the chapters, with every output, for a reader who does not run them.

    python -m wdail_np.teaching.execute_chapters [--fast] [--chapters 01 07] [--out notebooks/executed]

Each chapter ``notebooks/NN_*.ipynb`` runs top to bottom in a fresh kernel of this interpreter, from
``notebooks/`` (as ``chapter_times`` and the tests run them), and its executed copy is written to
``notebooks/executed/NN_*.ipynb`` (atomically); the source chapter is never written. The copies
are made against a fresh homework workspace (``homework init`` in a temporary folder, named by
``WDAIL_HOMEWORK``), whatever workspace exists in ``notebooks/``: every stub is still open, so each
chapter computes with the package's functions and says so as it would to a student who has not
started (a reader sees the course as it is shipped). ``--fast`` sets ``WDAIL_FAST=1`` (the mechanics, in minutes);
without it each chapter runs at its full budget (``wdail_np/results/chapter_times.json``: how long).

Resumable: a copy whose cells equal its chapter's (code and text) and that was executed in the same
mode is kept (delete it to run it again), so an interrupted run continues with the next chapter. Each
copy records in its metadata (``wdail_np``) the mode, the CPU and wall seconds and the machine's
load when it started. Outputs name no folder of the machine that made them (``portable_outputs``).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

from .chapter_times import _USAGE, NOTEBOOKS, execute_notebook, write_kernelspec
from .homework.workspace import init

DEFAULT_OUT = os.path.join("notebooks", "executed")
FRESH_WORKSPACE = "homework"
"""The fresh workspace's folder, inside the run's temporary folder, that ``WDAIL_HOMEWORK`` names."""


def code_cells(nb) -> list[str]:
    """The sources of a notebook's code cells, in order (``nb``: a dict or an nbformat node)."""
    return ["".join(c["source"]) if isinstance(c["source"], list) else c["source"]
            for c in nb["cells"] if c["cell_type"] == "code"]


def cells(nb) -> list[tuple[str, str]]:
    """(type, source) of every cell."""
    return [(c["cell_type"], "".join(c["source"]) if isinstance(c["source"], list) else c["source"]) for c in nb["cells"]]


def is_current(copy: Path, chapter: Path, mode: str) -> bool:
    """Is ``copy`` an executed copy of ``chapter`` as it is now (every cell's text), made in ``mode``?"""
    if not copy.exists():
        return False
    try:
        done = json.loads(copy.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    src = json.loads(chapter.read_text(encoding="utf-8"))
    return done.get("metadata", {}).get("wdail_np", {}).get("mode") == mode and cells(done) == cells(src)


TEXT_OUTPUTS = ("text/plain", "text/html", "text/markdown")


def portable_outputs(nb, root: Path, temp: str = tempfile.gettempdir()) -> None:
    """Outputs that name no folder of the machine that made them: a path inside the repository
    ``root`` becomes relative to it, a path inside the temporary folder ``temp`` becomes
    ``<temporary folder>/...`` (in place; images are left alone)."""
    prefix = re.compile(re.escape(str(root).rstrip(os.sep) + os.sep))
    scratch = re.compile(re.escape(temp.rstrip(os.sep) + os.sep) + r"[^/\s'\"]+")

    def clean(s):
        if isinstance(s, list):
            return [clean(x) for x in s]
        return scratch.sub("<temporary folder>", prefix.sub("", s)) if isinstance(s, str) else s

    for c in nb["cells"]:
        for o in c.get("outputs", []):
            if "text" in o:
                o["text"] = clean(o["text"])
            for key in TEXT_OUTPUTS:
                if key in o.get("data", {}):
                    o["data"][key] = clean(o["data"][key])
            if "traceback" in o:
                o["traceback"] = clean(o["traceback"])


def execute_chapter(chapter: Path, out: Path, kernels: Path, mode: str, timeout: int = 7200) -> dict:
    """Run ``chapter`` and write its executed copy to ``out``; returns what its metadata records."""
    import nbformat

    nb = nbformat.read(chapter, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(_USAGE))  # the CPU time, read back and then removed
    load = os.getloadavg()[0]
    t0 = time.time()
    execute_notebook(nb, kernels, chapter.parent, timeout)
    wall = time.time() - t0
    usage = nb.cells.pop()
    cpu = float("".join(o.get("text", "") for o in usage.outputs if o.get("output_type") == "stream").split()[-1])
    record = {"mode": mode, "cpu_seconds": round(cpu, 1), "wall_seconds": round(wall, 1), "load_before": round(load, 2)}
    nb.metadata["wdail_np"] = record
    portable_outputs(nb, NOTEBOOKS.parent)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
    os.close(fd)
    try:
        nbformat.write(nb, tmp)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return record


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m wdail_np.teaching.execute_chapters", description=__doc__.split("\n")[0])
    ap.add_argument("--fast", action="store_true", help="WDAIL_FAST=1: the mechanics only (default: the full budget)")
    ap.add_argument("--chapters", nargs="*", default=None, help="two-digit chapter numbers (default: all)")
    ap.add_argument("--out", default=DEFAULT_OUT, help="where the copies go (relative to the current folder)")
    ap.add_argument("--force", action="store_true",
                    help="run a chapter even when its copy is current (after a change of the package's numbers)")
    a = ap.parse_args(argv)
    paths = sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"))
    if a.chapters:
        unknown = sorted(set(a.chapters) - {p.name[:2] for p in paths})
        if unknown:
            ap.error(f"no chapter {', '.join(unknown)}; chapters: {', '.join(p.name[:2] for p in paths)}")
        paths = [p for p in paths if p.name[:2] in a.chapters]
    mode = "fast" if a.fast else "full"
    env = {k: v for k, v in os.environ.items() if k == "MUJOCO_GL"}
    failed = []
    with tempfile.TemporaryDirectory() as tmp:
        workspace = os.path.join(tmp, FRESH_WORKSPACE)
        init(workspace, log=None)
        env.update({"WDAIL_HOMEWORK": workspace, **({"WDAIL_FAST": "1"} if a.fast else {})})
        kernels = write_kernelspec(Path(tmp), env)
        for p in paths:
            out = Path(a.out) / p.name
            if not a.force and is_current(out, p, mode):
                print(f"{p.name}: {out} is current ({mode}), kept")
                continue
            print(f"{p.name}: running ({mode}) ...", flush=True)
            try:
                r = execute_chapter(p, out, kernels, mode)
            except Exception as e:  # a failing cell: report it, keep going, exit non-zero
                failed.append(p.name)
                print(f"{p.name}: failed ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); no copy written",
                      file=sys.stderr, flush=True)
                continue
            print(f"{p.name}: {r['cpu_seconds']:.0f} s CPU, {r['wall_seconds']:.0f} s wall -> {out}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
