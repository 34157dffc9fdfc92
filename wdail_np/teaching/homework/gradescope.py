"""The container route: a Gradescope autograder bundle, for grades that count.

``build_bundle(out)`` writes a zip holding the grader (the package's Python files, no data),
``setup.sh`` (installs numpy), ``run_autograder`` and ``config.json`` (points, time limit and the
visibility of the hidden cases' tests). Gradescope unpacks it in ``/autograder/source``, puts a
submission in ``/autograder/submission`` and runs ``run_autograder`` in a fresh container per
submission; that runs ``python3 -m wdail_np.teaching.homework.gradescope run``, which

- finds the chapter files in the submission (at its top or in one folder),
- grades them twice: on the public cases, and on the public and hidden ones (a fresh seed),
- writes ``/autograder/results/results.json`` in Gradescope's format: a test per function on
  the public cases (visible) and one on the hidden cases (``hidden_visibility``, by default
  "after_published"), each with ``score``, ``max_score``, ``name`` and ``output`` (the
  diagnosis and the failing case), the copy flags in the output, and the total ``score``.

``AUTOGRADER_ROOT`` (default /autograder) and ``PYTHON`` (default python3) let a test run it in a
simulated layout.
"""
from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

import wdail_np

from .gradebook import read_points
from .reference import write_text_atomic
from .sandbox import DEFAULT_TIMEOUT
from .workspace import CHAPTERS, TASKS, HomeworkError, check_timeout, draw_seed, grade

SETUP = """#!/usr/bin/env bash
# Gradescope runs this once, when it builds the autograder's image.
set -e
apt-get update && apt-get install -y python3 python3-pip
python3 -m pip install numpy
"""
RUN = """#!/usr/bin/env bash
# Gradescope runs this for every submission, in a container of its own.
ROOT="${AUTOGRADER_ROOT:-/autograder}"
cd "$ROOT/source" && exec "${PYTHON:-python3}" -m wdail_np.teaching.homework.gradescope run --root "$ROOT"
"""
SKIPPED_PARTS = {"data", "results", "docs", "__pycache__"}


def _package_files():
    root = Path(wdail_np.__file__).resolve().parent
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root.parent)
        if p.is_file() and not SKIPPED_PARTS & set(rel.parts[1:-1]) and p.suffix in (".py", ".json", ".md"):
            yield p, rel


def build_bundle(out: str, points: str | None = None, timeout: float = DEFAULT_TIMEOUT,
                 hidden_visibility: str = "after_published") -> str:
    """Write the bundle ``out`` (a .zip); returns a line saying what it holds."""
    check_timeout(timeout)
    worth = read_points(points)
    if not str(out).endswith(".zip") or os.path.isdir(out):
        raise HomeworkError(f"--out {out!r} must name a .zip file, e.g. autograder.zip")
    config = {"points": worth, "timeout": timeout, "hidden_visibility": hidden_visibility}
    tmp = f"{out}.tmp"
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for name, text in (("setup.sh", SETUP), ("run_autograder", RUN)):
            info = zipfile.ZipInfo(name)
            info.external_attr = 0o755 << 16
            z.writestr(info, text)
        z.writestr("config.json", json.dumps(config, indent=1))
        n = 0
        for p, rel in _package_files():
            z.write(p, rel.as_posix())
            n += 1
    os.replace(tmp, out)
    return f"wrote {out}: setup.sh, run_autograder, config.json and the grader ({n} files); upload it as the " \
           "assignment's autograder (GRADING.md)"


def _find_files(submission: Path) -> dict[str, Path]:
    found = {}
    for stem in CHAPTERS.values():
        hits = sorted(submission.rglob(f"{stem}.py"), key=lambda p: len(p.parts))
        if hits:
            found[stem] = hits[0]
    return found


def _test(r, points: float, name: str, visibility: str) -> dict:
    output = r.line() + (f"\nfailing case: {r.case}" if r.case else "")
    output += "".join(f"\nflag: {f}" for f in r.flags)
    return {"name": name, "score": points if r.passed else 0.0, "max_score": points, "output": output,
            "visibility": visibility}


def run(root: str) -> dict:
    """Grade the submission under ``root`` and write ``root/results/results.json``; returns it."""
    root = Path(root)
    config = json.loads((root / "source" / "config.json").read_text(encoding="utf-8"))
    worth, timeout = config["points"], float(config["timeout"])
    with tempfile.TemporaryDirectory(prefix="wdail-submission-") as tmp:
        ws = Path(tmp) / "workspace"
        ws.mkdir()
        found = _find_files(root / "submission")
        for stem, path in found.items():
            shutil.copyfile(path, ws / f"{stem}.py")
        public = {r.name: r for r in grade(str(ws), log=None, timeout=timeout, seed=None)}
        seed = draw_seed("random")
        full = grade(str(ws), log=None, timeout=timeout, seed=seed)
    tests = []
    for r in full:
        half = worth.get(r.name, 0.0) / 2
        tests.append(_test(public[r.name], half, f"{r.chapter} {r.name} (public cases)", "visible"))
        tests.append(_test(r, half, f"{r.chapter} {r.name} (hidden cases, seed {seed})",
                           config.get("hidden_visibility", "after_published")))
    missing = [f"{s}.py" for s in CHAPTERS.values() if s not in found]
    output = (f"graded {len(found)} chapter files" + (f"; not found: {', '.join(missing)}" if missing else "")
              + "".join(f"\nnote: {n}" for n in getattr(full, "notes", [])))
    results = {"score": sum(t["score"] for t in tests), "output": output, "tests": tests}
    (root / "results").mkdir(parents=True, exist_ok=True)
    write_text_atomic(str(root / "results" / "results.json"), json.dumps(results, indent=1))
    return results


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 3 or argv[0] != "run" or argv[1] != "--root":
        print("usage: python -m wdail_np.teaching.homework.gradescope run --root /autograder", file=sys.stderr)
        return 2
    run(argv[2])
    return 0


if __name__ == "__main__":
    sys.exit(main())

__all__ = ["TASKS", "build_bundle", "run"]
