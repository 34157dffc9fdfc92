"""The grading child's process, started, killed and swept for, on every platform.

``start`` runs ``python -I -S -B -c BOOT``: isolated (no PYTHON* variable, no user site, no
script folder on the path), no ``site`` (so no ``.pth`` file of any site-packages folder is ever
executed: one that a workspace planted there cannot reach the next), no bytecode written. The
path is set by BOOT to the grader's own package folder first, then the folders where numpy and
threadpoolctl were found by the parent, so that nothing in the workspace (a ``numpy.py``, say)
is imported as a grader's module. The child leads a new process session on POSIX
(``start_new_session``) and a new process group on Windows, and carries ``TOKEN_VARIABLE`` in its
environment.

``kill`` ends the child's process group (``os.killpg`` where there is one; ``taskkill /T`` on
Windows) and ``sweep`` looks for processes that escaped it (a double fork, a new session) by
the token in their environment or their working folder inside the workspace's copy
(``/proc`` on Linux, ``ps`` elsewhere), kills them and says which. On Linux the grading process
is also made the reaper of its descendants' orphans (``PR_SET_CHILD_SUBREAPER``), so that a
daemon that cleared its environment and left the folder is still found: a process whose parent
is the grader, started after the workspace's child, and no grading child itself.
"""
from __future__ import annotations

import ctypes
import importlib.util
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

import wdail_np

TOKEN_VARIABLE = "WDAIL_GRADE_TOKEN"
LIVE: set[int] = set()
"""The grading children running now (a sweep never takes one for a survivor)."""
ORPHAN = " (orphan born at "
"""How ``_proc_candidates`` marks a process found only as an orphan re-parented to the grader."""
_STARTING = threading.Lock()
"""Held while a child is started and while a sweep looks: a child being started (forked, not
yet in LIVE) is never taken for another workspace's survivor when workspaces run side by side."""
_REAPER = []
KEPT_VARIABLES = ("PATH", "SYSTEMROOT", "WINDIR", "COMSPEC", "LANG", "LC_ALL", "TZ")
"""The parent's environment variables a child gets (the rest are dropped)."""


def _import_paths() -> list[str]:
    paths = [str(Path(wdail_np.__file__).resolve().parent.parent), str(Path(np.__file__).resolve().parent.parent)]
    spec = importlib.util.find_spec("threadpoolctl")  # optional: where it is, without importing it
    if spec is not None and spec.origin:
        paths.append(str(Path(spec.origin).resolve().parent))
    return list(dict.fromkeys(paths))


def boot_code() -> str:
    """What the child interpreter runs: the grader's own package, imported by its path."""
    return (f"import sys; sys.path[:0] = {json.dumps(_import_paths())}; "
            "from wdail_np.teaching.homework.child import main; main()")


def _become_reaper() -> None:
    """Once, on Linux: orphans of this process's descendants are re-parented to it."""
    if _REAPER or not sys.platform.startswith("linux"):
        return
    _REAPER.append(True)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0)  # PR_SET_CHILD_SUBREAPER
    except (OSError, AttributeError):
        pass


def start(cwd: Path, home: Path, tmp: Path, token: str) -> subprocess.Popen:
    """The child process, in ``cwd`` with ``home`` as its home and ``tmp`` as its temporary folder."""
    _become_reaper()
    env = {k: os.environ[k] for k in KEPT_VARIABLES if k in os.environ}
    env.update({"HOME": str(home), "USERPROFILE": str(home), "TMPDIR": str(tmp), "TEMP": str(tmp), "TMP": str(tmp),
                TOKEN_VARIABLE: token, "WDAIL_BLAS_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
                "MKL_NUM_THREADS": "1", "PYTHONIOENCODING": "utf-8"})
    if os.name == "posix":
        own = {"start_new_session": True}
    else:
        own = {"creationflags": getattr(subprocess, "CREATE_NEW_PROCESS_GROUP", 0)}
    with _STARTING:
        p = subprocess.Popen([sys.executable, "-I", "-S", "-B", "-c", boot_code()], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=str(cwd), env=env, **own)
        LIVE.add(p.pid)
    return p


def kill(p: subprocess.Popen) -> None:
    """End ``p`` and every process of its group."""
    if hasattr(os, "killpg"):
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError, OSError):
            pass
    elif os.name == "nt":
        subprocess.run(["taskkill", "/F", "/T", "/PID", str(p.pid)], capture_output=True, check=False)
    try:
        p.kill()
    except OSError:
        pass
    try:
        p.wait(10.0)
    except subprocess.TimeoutExpired:
        pass
    LIVE.discard(p.pid)


def _proc_candidates(token: bytes, folder: str, since: float):
    me = os.getpid()
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit() or int(entry.name) == me or int(entry.name) in LIVE:
            continue
        try:
            with open(f"/proc/{entry.name}/stat", "rb") as f:
                stat = f.read().rsplit(b")", 1)[1].split()
            if stat[0] in (b"Z", b"X"):
                continue  # dead already (an orphan of ours is reaped below)
            orphan = int(stat[1]) == me and int(stat[19]) >= since and int(stat[2]) != os.getpgrp()
            with open(f"/proc/{entry.name}/environ", "rb") as f:
                marked = token in f.read()
            inside = os.path.realpath(f"/proc/{entry.name}/cwd").startswith(folder)
            if marked or inside or orphan:
                with open(f"/proc/{entry.name}/cmdline", "rb") as f:
                    cmd = f.read().replace(b"\0", b" ").decode(errors="replace").strip()
                yield int(entry.name), cmd + ("" if marked or inside else f"{ORPHAN}{int(stat[19])}")
        except OSError:
            continue


def _reap_orphans(since: float) -> None:
    """Reap the dead orphans re-parented to this process (``_become_reaper``) since ``since``:
    those outside this process's own group (a process it started itself is in it, unless it
    started it in a session of its own, as it starts the grading children: those are ``LIVE``)."""
    if not _REAPER or not os.path.isdir("/proc"):
        return
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit() or int(entry.name) in LIVE:
            continue
        try:
            with open(f"/proc/{entry.name}/stat", "rb") as f:
                stat = f.read().rsplit(b")", 1)[1].split()
            if (stat[0] == b"Z" and int(stat[1]) == os.getpid() and int(stat[19]) >= since
                    and int(stat[2]) != os.getpgrp() and int(entry.name) not in _popen_pids()):
                os.waitpid(int(entry.name), os.WNOHANG)
        except (OSError, IndexError, ValueError, ChildProcessError):
            continue


def _popen_pids() -> set[int]:
    """Children this process started with subprocess and will wait for itself."""
    return {p.pid for p in getattr(subprocess, "_active", None) or []}


def _ps_candidates(token: str):
    try:
        out = subprocess.run(["ps", "eww", "-axo", "pid=,command="], capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return
    for line in out.splitlines():
        pid, _, rest = line.strip().partition(" ")
        if token in rest and pid.isdigit() and int(pid) != os.getpid():
            yield int(pid), rest.split(f" {TOKEN_VARIABLE}=")[0].split(" ")[0]


def started_at(pid: int) -> float:
    """When ``pid`` started, in clock ticks since boot (Linux; 0 elsewhere): what ``sweep`` compares."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return float(f.read().rsplit(b")", 1)[1].split()[19])
    except (OSError, IndexError, ValueError):
        return 0.0


def sweep(token: str, folder: str, since: float = float("inf")) -> list[tuple[str, float | None]]:
    """Kill the processes left behind by one workspace's grading (whose first child started at
    ``since``, ``started_at``): ('pid N (command)', None) of each, or (..., when it started) for
    one found only as an orphan while other workspaces were graded alongside (it may be theirs)."""
    if os.name == "nt":
        return []  # taskkill /T has ended the tree; Windows has no fork to escape it with
    with _STARTING:
        found = list(_proc_candidates(token.encode(), os.path.realpath(folder), since) if os.path.isdir("/proc")
                     else _ps_candidates(token))
        for pid, _ in found:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
    _reap_orphans(since)
    deadline = time.monotonic() + 2.0
    for pid, _ in found:  # reap the ones that are ours (a child of this process)
        while time.monotonic() < deadline:
            try:
                if os.waitpid(pid, os.WNOHANG)[0]:
                    break
            except ChildProcessError:
                break
            time.sleep(0.01)
    alongside = bool(LIVE)  # other workspaces are being graded now (-j): an orphan may be theirs
    out = []
    for pid, cmd in found:
        text = f"pid {pid} ({os.path.basename(cmd.split()[0]) if cmd.split() else '?'})"
        born = float(cmd.rsplit(ORPHAN, 1)[1]) if ORPHAN in cmd and alongside else None
        out.append((text, born))
    return out


def now() -> float:
    """Clock ticks since boot (Linux; 0 elsewhere), the unit of ``started_at``."""
    try:
        with open("/proc/uptime") as f:
            return float(f.read().split()[0]) * os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, AttributeError):
        return 0.0
