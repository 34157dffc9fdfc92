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
(``/proc`` on Linux, ``ps`` elsewhere), kills them and says which.
"""
from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import wdail_np

TOKEN_VARIABLE = "WDAIL_GRADE_TOKEN"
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


def start(cwd: Path, home: Path, tmp: Path, token: str) -> subprocess.Popen:
    """The child process, in ``cwd`` with ``home`` as its home and ``tmp`` as its temporary folder."""
    env = {k: os.environ[k] for k in KEPT_VARIABLES if k in os.environ}
    env.update({"HOME": str(home), "USERPROFILE": str(home), "TMPDIR": str(tmp), "TEMP": str(tmp), "TMP": str(tmp),
                TOKEN_VARIABLE: token, "WDAIL_BLAS_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
                "MKL_NUM_THREADS": "1", "PYTHONIOENCODING": "utf-8"})
    if os.name == "posix":
        own = {"start_new_session": True}
    else:
        own = {"creationflags": getattr(subprocess, "CREATE_NEW_PROCESS_GROUP", 0)}
    return subprocess.Popen([sys.executable, "-I", "-S", "-B", "-c", boot_code()], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=str(cwd), env=env, **own)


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


def _proc_candidates(token: bytes, folder: str):
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            with open(f"/proc/{entry.name}/environ", "rb") as f:
                marked = token in f.read()
            inside = os.path.realpath(f"/proc/{entry.name}/cwd").startswith(folder)
            if marked or inside:
                with open(f"/proc/{entry.name}/cmdline", "rb") as f:
                    yield int(entry.name), f.read().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            continue


def _ps_candidates(token: str):
    try:
        out = subprocess.run(["ps", "eww", "-axo", "pid=,command="], capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return
    for line in out.splitlines():
        pid, _, rest = line.strip().partition(" ")
        if token in rest and pid.isdigit() and int(pid) != os.getpid():
            yield int(pid), rest.split(f" {TOKEN_VARIABLE}=")[0].split(" ")[0]


def sweep(token: str, folder: str) -> list[str]:
    """Kill the processes left behind by one workspace's grading; '<pid> <command>' of each."""
    if os.name == "nt":
        return []  # taskkill /T has ended the tree; Windows has no fork to escape it with
    found = list(_proc_candidates(token.encode(), os.path.realpath(folder)) if os.path.isdir("/proc")
                 else _ps_candidates(token))
    for pid, _ in found:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    deadline = time.monotonic() + 2.0
    for pid, _ in found:  # reap the ones that are ours (a child of this process)
        while time.monotonic() < deadline:
            try:
                if os.waitpid(pid, os.WNOHANG)[0]:
                    break
            except ChildProcessError:
                break
            time.sleep(0.01)
    return [f"pid {pid} ({os.path.basename(cmd.split()[0]) if cmd.split() else '?'})" for pid, cmd in found]
