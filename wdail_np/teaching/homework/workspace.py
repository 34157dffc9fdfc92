"""The student's workspace: a folder with one Python file per chapter, made from the templates.

- ``init(workspace)`` copies the templates there and never overwrites a file that exists;
- ``grade(workspace, chapter)`` reads the files afresh (edits are seen at once) and grades every
  function in them on the public cases and on hidden ones drawn from a seed, printing the report
  card: the workspace is graded by a fresh child interpreter of its own with a time limit per
  function (``sandbox``), so that nothing the student's code does (loop, exit, crash, patch the
  grader) stops the grading of the rest or reaches a verdict; the copy flags of each function
  (``flags``) are on the card, and a failing function that calls a failing one names it;
- ``check(name, fn)`` grades one function written in a notebook cell, in this process, with a
  time limit;
- ``load_workspace(workspace, names)`` returns the functions the student has implemented (not
  raising NotImplementedError) and that pass their grade, as a mapping name -> callable that
  the training code takes as ``overrides``; an implemented function that fails its grade
  stops it with a one-line error naming the function. Only then are the files imported into
  this process (within the time limit, ``os._exit`` raising instead of exiting).

A file is executed as a fresh module on every load (no bytecode is cached in the workspace).
A file that cannot be loaded (a syntax error, an exception or an exit at import, an import that
does not end) fails all its functions with the error and its line; a function missing from its
file is skipped.
"""
from __future__ import annotations

import os
import secrets
import types
from pathlib import Path
from typing import Callable

from . import flags
from .engine import Result, grade_function
from .reference import TRAINING_FUNCTIONS, StudentExit, TimeLimitExceeded, exit_raises, time_limit
from .outside import watched_places
from .report import format_results
from .sandbox import DEFAULT_TIMEOUT, Graded, describe, exec_file, grade_workspace
from .tasks import TASKS

__all__ = ["CHAPTERS", "DEFAULT_TIMEOUT", "DEFAULT_WORKSPACE", "TASKS", "TEMPLATES", "TRAINING_FUNCTIONS",
           "HomeworkError", "chapter_file", "chapter_id", "check", "check_timeout", "grade", "init", "load_module",
           "load_workspace", "workspace_files"]
"""The workspace's interface; TRAINING_FUNCTIONS, TASKS and DEFAULT_TIMEOUT are passed on from
``reference``, ``tasks`` and ``sandbox`` for the command line and the notebooks."""

DEFAULT_WORKSPACE = os.path.join("notebooks", "homework")
"""Where ``homework init`` puts the workspace, relative to the current folder."""
TEMPLATES = Path(__file__).resolve().parent / "templates"
CHAPTERS: dict[str, str] = {"ch01": "ch01_backprop", "ch02": "ch02_double_backprop", "ch03": "ch03_critic_loss",
                            "ch04": "ch04_ppo", "ch06": "ch06_bc", "ch09": "ch09_reward_shapes"}
"""chapter -> the stem of its workspace file."""


class HomeworkError(ValueError):
    """A workspace that cannot be used as asked (missing, or an implemented function failing)."""


def chapter_id(chapter: str) -> str:
    """"ch01", "01", "1" or "ch01_backprop" -> "ch01"; anything else is a HomeworkError."""
    c = str(chapter).strip().lower()
    c = c.split("_")[0]
    c = c[2:] if c.startswith("ch") else c
    key = f"ch{int(c):02d}" if c.isdigit() else None
    if key not in CHAPTERS:
        raise HomeworkError(f"no homework for chapter {chapter!r}; chapters with homework: {', '.join(CHAPTERS)}")
    return key


def init(workspace: str = DEFAULT_WORKSPACE, log: Callable | None = print) -> dict[str, list[str]]:
    """Copy every chapter's template into ``workspace`` (created if needed), keeping every file
    that is already there. Returns {"created": [...], "kept": [...]} (file names)."""
    ws = Path(workspace)
    if ws.exists() and not ws.is_dir():
        raise HomeworkError(f"homework folder {str(ws)!r} is a file, not a folder")
    if not ws.exists() and any(p.is_symlink() for p in (ws, *ws.parents)):
        raise HomeworkError(f"homework folder {str(ws)!r} goes through a link that leads nowhere (a loop of links, "
                            "or one whose target is gone); name a real folder")
    try:
        ws.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise HomeworkError(f"homework folder {str(ws)!r} cannot be created: {e.strerror or e}") from None
    done = {"created": [], "kept": []}
    for stem in CHAPTERS.values():
        target = ws / f"{stem}.py"
        if target.exists():
            done["kept"].append(target.name)
            continue
        text = (TEMPLATES / f"{stem}.py").read_text(encoding="utf-8")
        with open(target, "x", encoding="utf-8") as f:  # "x": never overwrite, even if created meanwhile
            f.write(text)
        done["created"].append(target.name)
    if log:
        if done["created"]:
            log(f"created in {ws}: {', '.join(done['created'])}")
        if done["kept"]:
            log(f"kept (already there, not overwritten): {', '.join(done['kept'])}")
        log(f"write your code in place of each 'raise NotImplementedError', then: python -m wdail_np grade --dir {ws}")
    return done


def _missing_workspace(ws: Path) -> HomeworkError:
    return HomeworkError(f"homework folder {str(ws)!r} does not exist; create it with "
                         f"'python -m wdail_np homework init --dir {ws}'")


def check(name: str, fn: Callable, log: Callable | None = print, timeout: float = DEFAULT_TIMEOUT) -> Result:
    """Grade one function written anywhere (e.g. in a notebook cell) as the homework's ``name``;
    prints one line and returns the ``Result``. It runs in this process (a cell's function cannot
    be sent to another), within ``timeout`` seconds where a time limit can be set (``time_limit``:
    the main thread, as a notebook's cells run)."""
    if name not in TASKS:
        raise HomeworkError(f"no homework function {name!r}; known: {', '.join(TASKS)}")
    task = TASKS[name]
    task.prepared  # the grader's own time, outside the limit
    try:
        with time_limit(check_timeout(timeout)) as limit, exit_raises():
            r = grade_function(task, fn)
        if limit["expired"]:
            raise TimeLimitExceeded()
    except TimeLimitExceeded:
        r = Result(task.chapter, name, "fail", diagnosis=f"timed out after {timeout:g} s: does it loop forever?")
    except (SystemExit, StudentExit) as e:  # an exit would end the notebook's kernel
        r = Result(task.chapter, name, "fail", diagnosis=f"stopped the grading: {describe(e, _own_file(fn))}")
    if log:
        log(r.line())
    return r


def chapter_file(workspace: str, chapter: str) -> Path:
    """The workspace's file of ``chapter``."""
    return Path(workspace) / f"{CHAPTERS[chapter_id(chapter)]}.py"


def _own_file(fn) -> str:
    code = getattr(fn, "__code__", None)
    return code.co_filename if code is not None else ""


def load_module(workspace: str, chapter: str) -> types.ModuleType:
    """Execute ``workspace/<chapter file>.py`` as a fresh module, in this process. Raises
    FileNotFoundError when the file is missing, and whatever the file raises when it cannot be
    executed (``grade`` never calls it: it grades in child processes, ``sandbox``)."""
    path = chapter_file(workspace, chapter)
    return exec_file(path, f"wdail_homework_{path.stem}")


def draw_seed(seed) -> int | None:
    """The seed of the hidden cases: ``seed`` itself (an int >= 0), None for the public cases
    alone, a fresh random one for "random"; anything else is a HomeworkError."""
    if seed is None:
        return None
    if seed == "random":
        return secrets.randbelow(10 ** 6)
    try:
        value = int(seed)
    except (TypeError, ValueError):
        value = -1
    if value < 0 or str(seed).strip().lstrip("+") != str(value):
        raise HomeworkError(f"--seed must be a whole number >= 0, got {seed!r}")
    return value


def grade(workspace: str = DEFAULT_WORKSPACE, chapter: str | None = None, log: Callable | None = print,
          names=None, timeout: float = DEFAULT_TIMEOUT, seed="random", others=(), watch=None,
          source: str | None = None) -> Graded:
    """Grade the workspace's functions (of one chapter, or all) and print the report card.
    ``names`` restricts the grading to those functions; the workspace is graded by a fresh child
    interpreter of its own, with ``timeout`` seconds for each function (``sandbox``), on the
    public cases and on hidden ones drawn from ``seed`` ("random": a fresh seed, printed; None:
    the public cases alone). ``others``: the class's other workspaces; ``watch``: where writes
    are looked for (default: this workspace, the package, site-packages and the home folder);
    ``source``: where the files are read from (a copy of the workspace taken before a class was
    graded, so that no classmate's code can change them), default the workspace itself."""
    ws = Path(workspace)
    if ws.is_file():
        raise HomeworkError(f"--dir {str(ws)!r} is a file, not a homework folder: --dir takes the folder that holds "
                            "the chapter files")
    if not ws.is_dir():
        raise _missing_workspace(ws)
    check_timeout(timeout)
    seed = draw_seed(seed)
    chapters = list(CHAPTERS) if chapter is None else [chapter_id(chapter)]
    skipped, files = {}, []
    for c in chapters:
        tasks = [t for t in TASKS.values() if t.chapter == c and (names is None or t.name in names)]
        path = chapter_file(str(source or ws), c)
        if tasks and path.is_file():
            files.append((str(path), tasks))
        for t in tasks if not path.is_file() else ():
            skipped[t.name] = Result(c, t.name, "skipped", diagnosis=f"no {path.name} (homework init adds it)")
    graded = grade_workspace(source or ws, files, timeout, seed, others, watch or watched_places([str(ws)])) if files \
        else Graded()
    scanned, called = {}, {}
    for path, tasks in files:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
        seen = flags.scan(text, (TEMPLATES / Path(path).name).read_text(encoding="utf-8"))
        scanned.update({t.name: seen.get(t.name, []) + seen[""] for t in tasks})
        called.update(flags.calls(text))
    graded = Graded([Result(**{**r.__dict__, "flags": tuple(dict.fromkeys((*scanned.get(r.name, ()), *r.flags)))})
                     for r in graded], graded.notes, graded.orphans, graded.window)
    by_name = {**skipped, **{r.name: r for r in graded}}
    results = Graded([_knock_on(by_name[n], by_name, called) for n in TASKS if n in by_name], graded.notes,
                     graded.orphans, graded.window)
    if log:
        hidden = "" if seed is None else f"; hidden cases from seed {seed} (--seed {seed} draws them again)"
        log(f"homework in {ws}{hidden}\n" + format_results(results))
    return results


def _knock_on(r: Result, results: dict, called: dict) -> Result:
    """A failing function that calls another of the homework's that fails too: its diagnosis
    names that one first (the error may well be there alone)."""
    if r.status != "fail":
        return r
    upstream = [n for n in called.get(r.name, ()) if n != r.name and n in results and results[n].status == "fail"]
    if not upstream:
        return r
    first = ", ".join(upstream)
    return Result(**{**r.__dict__, "diagnosis": f"calls {first}, which fails its own grade: fix {first} first, then "
                                                f"grade again ({r.diagnosis})"})


def check_timeout(timeout, flag: str = "--timeout") -> float:
    """``timeout`` if it is a number of seconds > 0, else a HomeworkError naming ``flag``."""
    try:
        ok = float(timeout) > 0 and float(timeout) < float("inf")
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise HomeworkError(f"{flag} must be a number of seconds > 0, got {timeout!r}")
    return float(timeout)


def load_workspace(workspace: str, names=None, log: Callable | None = None,
                   timeout: float = DEFAULT_TIMEOUT) -> dict[str, Callable]:
    """name -> the workspace's function, for every function (of ``names``, default all) that the
    student has implemented and that passes its grade. An implemented function that fails (or a
    file that cannot be loaded, or a time limit run out) raises HomeworkError naming it;
    unattempted ones are left out. The grading runs in child processes (``grade``); only then are
    the files of the passing functions imported here, within ``timeout`` seconds each."""
    unknown = sorted(set(names or ()) - set(TASKS))
    if unknown:
        raise HomeworkError(f"no homework function {', '.join(unknown)}; known: {', '.join(TASKS)}")
    results = grade(workspace, None, log, names, timeout)
    failed = [r for r in results if r.status == "fail"]
    if failed:
        r = failed[0]
        more = f" (and {len(failed) - 1} more)" if len(failed) > 1 else ""
        raise HomeworkError(f"homework function {r.name} ({CHAPTERS[r.chapter]}.py) fails its grade{more}: "
                            f"{r.diagnosis}; 'python -m wdail_np grade {r.chapter} --dir {workspace}' shows the checks")
    found = {}
    for chapter in dict.fromkeys(r.chapter for r in results if r.passed):
        file = f"{CHAPTERS[chapter]}.py"
        try:
            with time_limit(timeout) as limit, exit_raises():
                module = load_module(workspace, chapter)
        except TimeLimitExceeded:
            raise HomeworkError(f"importing {file} timed out after {timeout:g} s (it did not when graded)") from None
        except KeyboardInterrupt:
            raise
        except BaseException as e:  # graded a moment ago, yet the import fails: whatever it is, it is reported
            raise HomeworkError(f"{file} cannot be loaded: {describe(e, chapter_file(workspace, chapter), True)}") from None
        if limit["expired"]:
            raise HomeworkError(f"importing {file} timed out after {timeout:g} s (it did not when graded)")
        found.update({r.name: getattr(module, r.name) for r in results if r.passed and r.chapter == chapter})
    return found


def workspace_files(workspace: str, names) -> dict[str, str]:
    """name -> 'WORKSPACE/<chapter file>.py' of each of ``names`` (what an error names)."""
    return {n: str(chapter_file(workspace, TASKS[n].chapter)) for n in names if n in TASKS}
