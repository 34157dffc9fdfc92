"""A class graded at once: ``python -m wdail_np grade --dir A B C --csv grades.csv``.

``grade_class(dirs, csv=...)`` grades every workspace as ``workspace.grade`` does (each file in
a child process, a time limit per function: one student's broken or hanging file stops only
that student's function), shows a line per workspace as it goes, and writes the gradebook: one
CSV row per workspace and function, columns ``COLUMNS``. The CSV is rewritten (atomically)
after every workspace, so an interrupted run keeps the rows of the workspaces already graded.
"""
from __future__ import annotations

import glob
import os
import time
from typing import Callable

from .engine import Result
from .reference import write_csv
from .sandbox import DEFAULT_TIMEOUT
from .workspace import HomeworkError, chapter_id, check_timeout, grade

COLUMNS = ("workspace", "chapter", "function", "status", "rel_error", "seconds", "diagnosis")
"""The gradebook's columns: the workspace as given, the chapter (ch01 ...), the function, its
status (pass, fail, skipped), the worst relative error (empty when nothing could be compared),
the seconds its grading took (empty when it was not run), and the diagnosis."""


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
        chapters = [b for b in bad if _is_chapter(b)]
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


def summary(results: list[Result]) -> str:
    """'12 of 16 attempted, 10 correct; FAIL: gae, sigmoid'."""
    attempted = sum(r.attempted for r in results)
    correct = sum(r.passed for r in results)
    failed = [r.name for r in results if r.status == "fail"]
    return (f"{attempted} of {len(results)} attempted, {correct} correct"
            + (f"; FAIL: {', '.join(failed)}" if failed else ""))


def rows(workspace: str, results: list[Result]) -> list[dict]:
    """The gradebook's rows of one workspace."""
    return [{"workspace": workspace, "chapter": r.chapter, "function": r.name, "status": r.status,
             "rel_error": "" if r.rel_error is None else f"{r.rel_error:.3e}",
             "seconds": "" if r.seconds is None else f"{r.seconds:.3f}",
             "diagnosis": " ".join(r.diagnosis.split())} for r in results]


def grade_class(dirs: list[str], chapter: str | None = None, csv: str | None = None,
                timeout: float = DEFAULT_TIMEOUT, log: Callable | None = print,
                cards: bool | None = None) -> dict[str, list[Result]]:
    """Grade every workspace of ``dirs`` (folders or globs, ``workspaces``): workspace -> its
    results. ``csv``: the gradebook file (``COLUMNS``). ``log`` gets a line per workspace (and,
    with ``cards``, each workspace's report card; default: when there is one workspace)."""
    check_timeout(timeout)
    folders = workspaces(dirs)
    cards = len(folders) == 1 if cards is None else cards
    if csv is not None and (not str(csv).strip() or os.path.isdir(csv)
                            or (os.path.lexists(csv) and not os.path.isfile(csv))):
        what = "a folder" if os.path.isdir(csv) else "empty" if not str(csv).strip() else "not a regular file"
        raise HomeworkError(f"--csv {csv!r} is {what}; name the gradebook's file, e.g. grades.csv")
    book, table = {}, []
    for i, ws in enumerate(folders, 1):
        t0 = time.monotonic()
        results = grade(ws, chapter, log=log if cards else None, timeout=timeout)
        book[ws] = results
        table += rows(ws, results)
        if csv is not None:
            write_csv(csv, table)
        if log:
            log(f"[{i}/{len(folders)}] {ws}: {summary(results)} ({time.monotonic() - t0:.1f} s)")
    if log:
        all_results = [r for rs in book.values() for r in rs]
        failing = sum(any(r.status == "fail" for r in rs) for rs in book.values())
        log(f"{len(folders)} workspaces graded, {failing} with a failing function; "
            f"{sum(r.passed for r in all_results)} of {len(all_results)} functions correct"
            + (f"; gradebook: {csv}" if csv is not None else ""))
    return book
