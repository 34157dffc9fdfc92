"""Files changed outside a workspace's copy while it was graded: a listing before and after.

``Snapshot(places)`` records size and modification time of every file under the folders it is
given whole (the class's workspaces, the package) and of the entries of the folders it is given
shallow (each site-packages folder, where a ``.pth`` file would run at every interpreter start,
and the real home folder). ``changed(before, after)`` lists what was created, changed or deleted.
The parent takes both listings; nothing the child does can change them afterwards.
"""
from __future__ import annotations

import os
import site
from pathlib import Path

import wdail_np

LIMIT = 20_000
"""The most files listed under one folder (a folder bigger than that is listed in part)."""


def _walk(root: str, deep: bool, out: dict) -> None:
    stack, seen = [root], 0
    while stack and seen < LIMIT:
        folder = stack.pop()
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for e in entries:
            seen += 1
            try:
                st = e.stat(follow_symlinks=False)
            except OSError:
                continue
            out[e.path] = (st.st_size, st.st_mtime_ns)
            if deep and e.is_dir(follow_symlinks=False):
                stack.append(e.path)


class Snapshot:
    """path -> (size, mtime) of what lies in ``deep`` folders and at the top of ``shallow`` ones."""

    def __init__(self, deep: list[str], shallow: list[str]):
        self.files: dict = {}
        for d in dict.fromkeys(deep):
            _walk(d, True, self.files)
        for d in dict.fromkeys(shallow):
            _walk(d, False, self.files)


def changed(before: Snapshot, after: Snapshot) -> list[str]:
    """'created PATH', 'changed PATH', 'deleted PATH' between two snapshots."""
    out = [f"created {p}" for p in after.files if p not in before.files]
    out += [f"changed {p}" for p in after.files if p in before.files and after.files[p] != before.files[p]
            and not os.path.isdir(p)]
    out += [f"deleted {p}" for p in before.files if p not in after.files]
    return sorted(out)


def watched_places(workspaces: list[str]) -> tuple[list[str], list[str]]:
    """(folders listed whole, folders listed at their top) for a class of ``workspaces``."""
    deep = [str(Path(w).resolve()) for w in workspaces] + [str(Path(wdail_np.__file__).resolve().parent)]
    shallow = list(site.getsitepackages()) if hasattr(site, "getsitepackages") else []
    try:
        shallow.append(site.getusersitepackages())
    except (AttributeError, TypeError):
        pass
    shallow.append(str(Path.home()))
    return deep, [s for s in shallow if os.path.isdir(s)]
