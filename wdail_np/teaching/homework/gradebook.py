"""A class graded at once: ``python -m wdail_np grade --dir 'class/*' --csv grades.csv``.

``grade_class(dirs, csv=...)`` grades every workspace as ``workspace.grade`` does (each by a
fresh child interpreter of its own, a time limit per function), ``jobs`` of them at a time,
within ``class_timeout`` seconds for the whole class (the workspaces not started by then are
listed as not graded), on the same hidden cases for everyone (one ``seed``, printed). It shows
a line per workspace as it goes and, once every child has ended and been swept for, writes:

- ``csv`` (e.g. grades.csv): a row per student, ``STUDENT_COLUMNS`` (the points from the
  ``points`` file, which the teacher can edit: ``POINTS``);
- ``<stem>_functions.csv``: a row per student and function, ``FUNCTION_COLUMNS``;
- ``<stem>_similar.csv``: the similarity report (``flags.similar``), also printed.

Each file is written atomically, and never inside a workspace being graded.
"""
from __future__ import annotations

import glob
import json
import os
import shutil
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable

from . import flags
from .engine import Result
from .outside import watched_places
from .reference import write_csv, write_text_atomic
from .sandbox import DEFAULT_TIMEOUT, Graded, copy_files
from .workspace import CHAPTERS, TASKS, TEMPLATES, HomeworkError, chapter_id, check_timeout, draw_seed, grade

POINTS = Path(__file__).resolve().parent / "points.json"
"""The default points per function (copy it, edit it, pass it with ``--points``)."""
STUDENT_COLUMNS = ("workspace", "points", "max_points", "passed", "failed", "skipped", "failing", "flags", "seconds")
FUNCTION_COLUMNS = ("workspace", "chapter", "function", "status", "points", "max_points", "rel_error", "seconds",
                    "case", "diagnosis", "flags")
SIMILAR_COLUMNS = ("function", "workspace_a", "workspace_b", "alike")
SHOWN_PAIRS = 20
"""Similar pairs printed (all of them are in the CSV)."""


def workspaces(dirs: list[str]) -> list[str]:
    """The folders ``dirs`` name, each glob pattern expanded (sorted), each folder once. A name
    that is no folder, or a pattern that matches none, is a HomeworkError naming them all."""
    found, bad = [], []
    for d in dirs:
        if os.path.isdir(d):
            matches = [d]
        elif glob.has_magic(d):
            matches = sorted(m for m in glob.glob(d) if os.path.isdir(m))
        else:
            matches = []
        if not matches:
            bad.append(d)
        found += [m for m in matches if m not in found]
    if bad:
        files = [b for b in bad if os.path.isfile(b)]
        chapters = [b for b in bad if _is_chapter(b) and not os.path.exists(b)]
        if files:
            raise HomeworkError(f"--dir {files[0]!r} is a file, not a homework folder: --dir takes the folder "
                                "that holds the chapter files")
        hint = f"; a chapter ({chapters[0]}) goes before --dir: grade {chapters[0]} --dir A B" if chapters else ""
        raise HomeworkError(f"no homework folder {', '.join(map(repr, bad))}: --dir takes workspaces "
                            f"(made by 'python -m wdail_np homework init --dir DIR') or a glob matching them{hint}")
    return found


def _is_chapter(name: str) -> bool:
    try:
        chapter_id(name)
    except HomeworkError:
        return False
    return True


def read_points(path: str | None) -> dict[str, float]:
    """function -> points, from the JSON file ``path`` (default ``POINTS``); a function it does
    not name is worth 0; a malformed file is a HomeworkError."""
    path = str(POINTS if path is None else path)
    try:
        with open(path, encoding="utf-8") as f:
            points = json.load(f)
    except (OSError, ValueError) as e:
        raise HomeworkError(f"--points {path!r} cannot be read as JSON ({type(e).__name__}: {e})") from None
    if not isinstance(points, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0
                                               for v in points.values()):
        raise HomeworkError(f"--points {path!r} must map function names to points >= 0, e.g. {{\"gae\": 10}}")
    unknown = sorted(set(points) - set(TASKS))
    if unknown:
        raise HomeworkError(f"--points {path!r} names no homework function {', '.join(unknown)}; known: "
                            f"{', '.join(TASKS)}")
    return {n: float(points.get(n, 0.0)) for n in TASKS}


def summary(results: list[Result]) -> str:
    """'12 of 16 attempted, 10 correct; FAIL: gae, sigmoid'."""
    attempted = sum(r.attempted for r in results)
    correct = sum(r.passed for r in results)
    failed = [r.name for r in results if r.status == "fail"]
    return (f"{attempted} of {len(results)} attempted, {correct} correct"
            + (f"; FAIL: {', '.join(failed)}" if failed else ""))


def _all_flags(results) -> list[str]:
    out = [f"{r.name}: {f}" for r in results for f in r.flags]
    return out + [f"workspace: {n}" for n in getattr(results, "notes", [])]


def _cell(text: str) -> str:
    """A cell a spreadsheet shows as text: what a student's code wrote never runs as a formula."""
    text = " ".join(str(text).split())
    return "'" + text if text[:1] in ("=", "+", "-", "@") else text


def rows(workspace: str, results: list[Result], points: dict | None = None) -> list[dict]:
    """The per-function rows of one workspace."""
    points = points or {n: 1.0 for n in TASKS}
    return [{"workspace": workspace, "chapter": r.chapter, "function": r.name, "status": r.status,
             "points": f"{points[r.name] if r.passed else 0.0:g}", "max_points": f"{points[r.name]:g}",
             "rel_error": "" if r.rel_error is None else f"{r.rel_error:.3e}",
             "seconds": "" if r.seconds is None else f"{r.seconds:.3f}", "case": _cell(r.case),
             "diagnosis": _cell(r.diagnosis), "flags": _cell(" | ".join(r.flags))} for r in results]


def student_row(workspace: str, results: list[Result], points: dict, seconds: float) -> dict:
    failing = [f"{r.name}" + (f" ({r.case})" if r.case else "") for r in results if r.status == "fail"]
    return {"workspace": workspace, "points": f"{sum(points[r.name] for r in results if r.passed):g}",
            "max_points": f"{sum(points[r.name] for r in results):g}", "passed": sum(r.passed for r in results),
            "failed": sum(r.status == "fail" for r in results), "skipped": sum(r.status == "skipped" for r in results),
            "failing": _cell("; ".join(failing)), "flags": _cell(" | ".join(_all_flags(results))),
            "seconds": f"{seconds:.1f}"}


def _check_csv(csv: str, folders: list[str]) -> None:
    if not str(csv).strip() or os.path.isdir(csv) or (os.path.lexists(csv) and not os.path.isfile(csv)):
        what = "a folder" if os.path.isdir(csv) else "empty" if not str(csv).strip() else "not a regular file"
        raise HomeworkError(f"--csv {csv!r} is {what}; name the gradebook's file, e.g. grades.csv")
    where = Path(csv).resolve().parent
    for f in folders:
        ws = Path(f).resolve()
        if where == ws or ws in where.parents:
            raise HomeworkError(f"--csv {csv!r} is inside the workspace {f!r}: write the gradebook outside every "
                                "workspace graded")


def companion(csv: str, what: str) -> str:
    """grades.csv -> grades_<what>.csv (the gradebook's other files)."""
    root, ext = os.path.splitext(csv)
    return f"{root}_{what}{ext or '.csv'}"


def grade_class(dirs: list[str], chapter: str | None = None, csv: str | None = None,
                timeout: float = DEFAULT_TIMEOUT, log: Callable | None = print, cards: bool | None = None,
                seed="random", jobs: int = 1, class_timeout: float | None = None,
                points: str | None = None) -> dict[str, list[Result]]:
    """Grade every workspace of ``dirs`` (folders or globs, ``workspaces``): workspace -> its
    results (see the module docstring). ``log`` gets a line per workspace (and, with ``cards``,
    each workspace's report card; default: when there is one workspace)."""
    check_timeout(timeout)
    if class_timeout is not None:
        check_timeout(class_timeout, "--class-timeout")
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise HomeworkError(f"-j must be a whole number >= 1, got {jobs!r}")
    folders = workspaces(dirs)
    worth = read_points(points)
    cards = len(folders) == 1 if cards is None else cards
    if csv is not None:
        _check_csv(csv, folders)
    seed = draw_seed(seed)
    chapters = None if chapter is None else chapter_id(chapter)
    for t in TASKS.values():
        t.prepare(seed)  # once, before the workspaces are graded side by side
    watch = watched_places(folders)
    if csv is not None:
        watch = (watch[0], watch[1] + [str(Path(csv).resolve().parent)])
    t_start, book, seconds = time.monotonic(), {}, {}
    # every workspace copied before any is graded: a classmate's code changing a file cannot
    # change what is graded (the change itself is reported, ``watch``)
    before = Path(tempfile.mkdtemp(prefix="wdail-class-"))
    sources = {ws: before / str(i) for i, ws in enumerate(folders)}
    copied = {ws: copy_files(Path(ws), copy) for ws, copy in sources.items()}  # notes: links followed, ...

    def one(ws: str):
        if class_timeout is not None and time.monotonic() - t_start > class_timeout:
            return ws, None, 0.0
        t0 = time.monotonic()
        others = [f for f in folders if f != ws]
        results = grade(ws, chapters, log=log if cards else None, timeout=timeout, seed=seed, others=others,
                        watch=watch, source=str(sources[ws]))
        results.notes[:0] = copied[ws]
        return ws, results, time.monotonic() - t0

    if log and seed is not None:
        log(f"hidden cases from seed {seed} (--seed {seed} draws them again)")
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        for i, (ws, results, s) in enumerate(pool.map(one, folders), 1):
            if i == len(folders):
                shutil.rmtree(before, ignore_errors=True)
            if results is None:
                names = [t for t in TASKS.values() if chapters is None or t.chapter == chapters]
                results = Graded([Result(t.chapter, t.name, "skipped", diagnosis="not graded: the class's time "
                                         f"limit ({class_timeout:g} s) ran out") for t in names])
            book[ws], seconds[ws] = results, s
            if log:
                log(f"[{i}/{len(folders)}] {ws}: {summary(results)} ({s:.1f} s)"
                    + (f"; {len(_all_flags(results))} flags" if _all_flags(results) else ""))
    orphans = [o for rs in book.values() for o in getattr(rs, "orphans", [])]
    for rs in book.values():  # a process that may be another's: on each workspace graded when it started
        lo, hi = getattr(rs, "window", (0.0, 0.0))
        rs.notes += [note for born, note in orphans if lo - 1 <= born <= hi + 1 and note not in rs.notes]
    pairs = _similarity(folders, chapters)
    if csv is not None:  # every child has ended and been swept for: only now is the gradebook written
        write_csv(csv, [student_row(ws, book[ws], worth, seconds[ws]) for ws in folders])
        write_csv(companion(csv, "functions"), [row for ws in folders for row in rows(ws, book[ws], worth)])
        if pairs:
            write_csv(companion(csv, "similar"), [dict(zip(SIMILAR_COLUMNS, p)) for p in pairs])
        else:
            write_text_atomic(companion(csv, "similar"), ",".join(SIMILAR_COLUMNS) + "\n")
    if log:
        for name, a, b, alike in pairs[:SHOWN_PAIRS]:
            log(f"similar: {name} in {a} and {b} ({alike:.0%} alike after renaming)")
        if len(pairs) > SHOWN_PAIRS:
            log(f"similar: ... and {len(pairs) - SHOWN_PAIRS} more pairs" + (f" ({companion(csv, 'similar')})" if csv
                                                                             else ""))
        all_results = [r for rs in book.values() for r in rs]
        failing = sum(any(r.status == "fail" for r in rs) for rs in book.values())
        log(f"{len(folders)} workspaces graded, {failing} with a failing function; "
            f"{sum(r.passed for r in all_results)} of {len(all_results)} functions correct; "
            f"{len(pairs)} similar pairs" + (f"; gradebook: {csv}" if csv is not None else ""))
    return book


def _similarity(folders: list[str], chapter: str | None) -> list[tuple]:
    by_ws, stubs = {}, {}
    for c, stem in CHAPTERS.items():
        if chapter is not None and c != chapter:
            continue
        names = [n for n, t in TASKS.items() if t.chapter == c]
        stubs.update({n: v[0] for n, v in flags.functions((TEMPLATES / f"{stem}.py").read_text("utf-8"), names).items()})
        for ws in folders:
            path = Path(ws) / f"{stem}.py"
            if path.is_file():
                by_ws.setdefault(ws, {}).update(flags.functions(path.read_text("utf-8", errors="replace"), names))
    return flags.similar(by_ws, stubs)
