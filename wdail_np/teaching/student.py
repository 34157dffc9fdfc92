"""The student's function where it passes its grade, the package's otherwise: what drives a chapter.

A chapter asks for a homework function (``linear_backward``, ``input_gradient_backward``, ...) and
from then on computes with whichever version is right::

    lin = yours_or_package("linear_backward")      # prints which one, and why
    dx, grads = lin.fn(dz, cache)
    plt.title(f"... ({lin.label})")                # "your linear_backward" or "the package's linear_backward"

The workspace is the folder made by ``python -m wdail_np homework init`` (``notebooks/homework``,
which a chapter, running in ``notebooks/``, sees as ``homework``; the ``WDAIL_HOMEWORK``
environment variable names another). It is graded afresh on every call, through
``homework.workspace.load_workspace`` (the same grading as ``python -m wdail_np grade`` and
``train --homework``): a function that passes is the student's; one not written yet (still
raising NotImplementedError), one that fails its grade, or a missing workspace gives the
package's implementation, and the printed line says which and why.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Callable

from .homework.reference import REFERENCE
from .homework.tasks import TASKS
from .homework.workspace import CHAPTERS, HomeworkError, load_workspace

CHAPTER_WORKSPACE = "homework"
"""The workspace as a chapter sees it: chapters run in notebooks/, the workspace is notebooks/homework."""


@dataclass(frozen=True)
class Chosen:
    """The function a chapter computes with: ``fn``; ``mine`` is True when it is the student's;
    ``label`` ("your NAME" or "the package's NAME") is what figure titles say; ``why`` one line."""

    name: str
    fn: Callable
    mine: bool
    why: str

    @property
    def label(self) -> str:
        return f"your {self.name}" if self.mine else f"the package's {self.name}"


def workspace_dir(workspace: str | None = None) -> str:
    """``workspace``, else $WDAIL_HOMEWORK, else ``homework`` (notebooks/homework seen from notebooks/)."""
    return workspace or os.environ.get("WDAIL_HOMEWORK") or CHAPTER_WORKSPACE


def yours_or_package(name: str, workspace: str | None = None, log: Callable | None = print) -> Chosen:
    """The workspace's ``name`` if it is implemented and passes its grade, else the package's.

    ``log`` gets one line: which function the chapter uses and why."""
    if name not in TASKS:
        raise KeyError(f"no homework function {name!r}; known: {', '.join(TASKS)}")
    ws = workspace_dir(workspace)
    stem = CHAPTERS[TASKS[name].chapter]
    if not os.path.isdir(ws):
        why = (f"no workspace at {ws!r} (python -m wdail_np homework init --dir notebooks/homework makes one; "
               f"write {name} in {stem}.py)")
        chosen = Chosen(name, REFERENCE[name], False, why)
    else:
        try:
            found = load_workspace(ws, [name])
        except HomeworkError as e:  # implemented but failing: say so, and compute with the package's
            chosen = Chosen(name, REFERENCE[name], False, f"yours fails its grade: {e}")
        else:
            if name in found:
                chosen = Chosen(name, found[name], True, f"yours passes its grade ({ws}/{stem}.py)")
            else:
                chosen = Chosen(name, REFERENCE[name], False, f"not written yet in {ws}/{stem}.py")
    if log:
        log(f"{name}: using {chosen.label} ({chosen.why})")
    return chosen


def overrides(*chosen: Chosen) -> dict:
    """name -> function of the chosen functions that are the student's: what ``Critic``, ``PPO`` and
    ``train_bc`` take as ``overrides`` (empty when none is: the package's code throughout)."""
    return {c.name: c.fn for c in chosen if c.mine}


def passing_workspace(workspace: str | None = None) -> str | None:
    """The workspace if it exists and every function written in it passes its grade (what
    ``train --homework`` needs), else None."""
    ws = workspace_dir(workspace)
    if not os.path.isdir(ws):
        return None
    try:
        load_workspace(ws)
    except HomeworkError:
        return None
    return ws
