"""Where a run came from, recorded without machine paths: the demo file and the code.

A run record (``config.json``, ``sweep_commands.json``, a demo file's ``meta``) must mean the same
on any machine, so it never holds an absolute path:

- ``portable_path(path)`` (from ``io.files``, so the expert's recorder can use it too): a path
  inside the repository, relative to its root
  (``wdail_np/data/Hopper-v5.npz``, the shipped file of a task); any other path by its file name
  only (``my_expert.npz``), since the folder it sat in exists only on that machine.
- ``demo_record(path)``: the demo file as ``portable_path`` names it, and its sha256, so a run made
  from a demo file that has since been remade is told apart from one made from the current file.
- ``shipped_sha256(env_id)``: the sha256 of the demo file shipped now for a task, the one a run's
  ``demos_sha256`` must equal for the run to be pooled with the committed results.
- ``code_commit()``: the git commit of the code that runs, ``"<sha>-dirty"`` when the package's
  files differ from it (``wdail_np/results/``, which runs write into, does not count), ``None``
  when neither git nor an archived commit says.
- ``run_origin(demos, env_id)``: the demo record and the code commit, as a run's ``config.json``
  holds them; ``recorded_demo_file`` finds a recorded demo file again (for a run that re-reads it).
- ``source_checkout()``: whether the package runs from a clone (the folder holding it has the
  ``pyproject.toml`` that names it), and ``check_report_target``: the commands that write reports
  (``report``, ``benchmark``, ``horizons``) never write into an installed package's folder.

"The repository" is the folder that holds the ``wdail_np`` package (when the package is
installed, that is site-packages, and shipped files still come out as ``wdail_np/data/...``).
A copy of the package made by ``git archive`` has no ``.git``; for it, ``code_commit`` reads the
commit that ``git archive`` wrote into ``_ARCHIVED_COMMIT`` below (the repository's
``.gitattributes`` marks this file ``export-subst``). Such a copy cannot tell whether it was
edited after extraction.

Standard library only (and ``imitation.demos`` for where the shipped files are).
"""
from __future__ import annotations

import hashlib
import os
import re
import subprocess
from pathlib import Path

from ..imitation.demos import shipped_demos_path
from ..io.files import PACKAGE_DIR, portable_path, REPO_ROOT

DIRTY = "-dirty"
_ARCHIVED_COMMIT = "$Format:%H$"  # git archive replaces this with the commit (export-subst)
_SHA1 = re.compile(r"^[0-9a-f]{40}$")
_IGNORED_CHANGES = ("results",)  # run outputs inside the package: not code


def file_sha256(path, chunk: int = 1 << 20) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(chunk), b""):
            h.update(block)
    return h.hexdigest()


def demo_record(path, root: Path | None = None) -> dict:
    """``{"demos": <portable path>, "demos_sha256": <hex>}`` for the demo file at ``path``.
    Raises FileNotFoundError naming the file when it does not exist."""
    if not os.path.isfile(path):
        raise FileNotFoundError(f"demo file {os.fspath(path)!r} does not exist")
    return {"demos": portable_path(path, root), "demos_sha256": file_sha256(path)}


def run_origin(demos, env_id: str) -> dict:
    """What a run's ``config.json`` records of its origin: ``demo_record`` of its demo file (``demos``;
    None: the file shipped for ``env_id``) and ``code_commit``."""
    return {**demo_record(demos or shipped_demos_path(env_id)), "code_commit": code_commit()}


def recorded_demo_file(name: str, sha256: str, root: Path | None = None) -> str | None:
    """The file a record's ``demos`` names inside the repository, if it is there with the recorded
    bytes (``sha256``); None otherwise (a file outside the repository, or changed since)."""
    path = Path(REPO_ROOT if root is None else root) / name
    return str(path) if path.is_file() and file_sha256(path) == sha256 else None


_SHIPPED_SHA: dict[tuple, str] = {}


def shipped_sha256(env_id: str) -> str | None:
    """sha256 of the demo file shipped for ``env_id`` now (None when none ships); hashed once per
    version of the file (its size and modification time key the cache)."""
    try:
        path = shipped_demos_path(env_id)
    except FileNotFoundError:
        return None
    st = os.stat(path)
    key = (path, st.st_size, st.st_mtime_ns)
    if key not in _SHIPPED_SHA:
        _SHIPPED_SHA[key] = file_sha256(path)
    return _SHIPPED_SHA[key]


def _git(root: Path, *args: str) -> str | None:
    """stdout of ``git -C root <args>``, stripped; None when git is missing or fails."""
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=20,
                             check=True, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def code_commit(root: Path | None = None, archived: str | None = None) -> str | None:
    """The git commit of the code that runs (40 hex digits), with ``-dirty`` appended when files of
    the package (outside ``wdail_np/results/``) differ from it or are untracked; the archived
    commit for a ``git archive`` copy; None when not known. Never raises."""
    root = Path(REPO_ROOT if root is None else root).resolve()
    top = _git(root, "rev-parse", "--show-toplevel")
    if top and Path(top).resolve() == root:
        head = _git(root, "rev-parse", "--verify", "HEAD")
        if head and _SHA1.match(head):
            package = PACKAGE_DIR.name
            spec = [package] + [f":(exclude){package}/{d}" for d in _IGNORED_CHANGES]
            status = _git(root, "status", "--porcelain", "--untracked-files=all", "--", *spec)
            if status is None:
                return None
            return head + (DIRTY if status else "")
    archived = _ARCHIVED_COMMIT if archived is None else archived
    return archived if _SHA1.match(archived) else None


def source_checkout(package_dir: Path = PACKAGE_DIR) -> bool:
    """True when the package runs from a clone of the repository (``PYTHONPATH`` or an editable
    install): the folder holding it has the ``pyproject.toml`` that names it. An installed package
    (``pip install .``, site-packages) has not, and holds no committed runs."""
    try:
        text = (Path(package_dir).parent / "pyproject.toml").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    return re.search(r'^name\s*=\s*"' + re.escape(Path(package_dir).name) + '"', text, flags=re.M) is not None


def check_report_target(path: str, command: str, flag: str | None, package_dir: Path = PACKAGE_DIR) -> None:
    """Refuse, in one line, to let ``command`` write ``path`` inside an installed package's folder
    (``flag``: the option that names another place, None when there is none). From a clone the
    committed results are the place, and nothing is refused."""
    if source_checkout(package_dir):
        return
    target, package = Path(os.path.abspath(path)), Path(os.path.abspath(package_dir))
    if target != package and package not in target.parents:
        return
    where = f"pass {flag} with a path of your own, or run it" if flag else "run it"
    raise ValueError(f"{command} writes {portable_path(path)}, inside the installed package (the committed "
                     f"results are not installed with it): {where} from a clone of the repository")
