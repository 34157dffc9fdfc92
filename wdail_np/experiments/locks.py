"""Lock files: one holder at a time, across processes, on Linux, macOS and Windows.

A lock is a small JSON file (PID, host, the process's start time, when) created with
``O_CREAT | O_EXCL``, which the file system grants to exactly one process. ``try_lock`` takes a
lock or returns the record of its live holder; ``locked`` waits for a lock, for records that
several processes update (a sweep's ``sweep_commands.json``). A lock whose process no longer
runs (``kill -9``, a power cut) is taken over: under a second lock (``<lock>.takeover``), so that
two processes finding the same dead holder never both take it, and only if the record is still
the dead one's. Whether a process runs is asked the system's way: ``os.kill(pid, 0)`` on POSIX,
``OpenProcess`` on Windows (where ``os.kill`` would end the process). The start time (Linux:
``/proc``) tells a reused PID apart; elsewhere the PID alone decides.
"""
from __future__ import annotations

import ctypes
import json
import os
import socket
import time
from contextlib import contextmanager

TAKEOVER_AGE = 30.0
"""Seconds after which a takeover lock left by a killed process is itself stale."""
UNWRITTEN_AGE = 5.0
"""Seconds after which a lock file without a readable record (its writer killed between creating
and writing it) counts as left by a dead process."""


def process_start(pid: int):
    """The start time of process ``pid`` in clock ticks (Linux), to tell a reused PID apart; None elsewhere."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[19])
    except (OSError, IndexError, ValueError):
        return None


def pid_running(pid: int) -> bool:
    """Whether a process ``pid`` runs on this machine (a process of another user counts)."""
    if os.name == "nt":
        kernel32 = ctypes.WinDLL("kernel32", use_last_error=True)
        handle = kernel32.OpenProcess(0x1000, False, pid)  # PROCESS_QUERY_LIMITED_INFORMATION
        if not handle:
            return ctypes.get_last_error() == 5  # ERROR_ACCESS_DENIED: it runs, as another user
        code = ctypes.c_ulong()
        try:
            ok = kernel32.GetExitCodeProcess(handle, ctypes.byref(code))
        finally:
            kernel32.CloseHandle(handle)
        return bool(ok) and code.value == 259  # STILL_ACTIVE
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


def alive(info: dict) -> bool:
    """Whether the holder a lock record names still runs (another host's: assumed so)."""
    if info.get("host") != socket.gethostname():
        return True  # cannot tell; the messages say how to release it
    pid = info.get("pid")
    if not isinstance(pid, int) or isinstance(pid, bool) or pid <= 0:
        return False
    if not pid_running(pid):
        return False
    start = info.get("start")
    return start is None or process_start(pid) in (None, start)


def read_lock(path: str) -> dict | None:
    try:
        with open(path, encoding="utf-8") as f:
            info = json.load(f)
        return info if isinstance(info, dict) else None
    except (OSError, ValueError):
        return None


def my_record() -> dict:
    return {"pid": os.getpid(), "host": socket.gethostname(), "start": process_start(os.getpid()),
            "started": time.strftime("%Y-%m-%d %H:%M:%S")}


def _age(path: str) -> float:
    try:
        return time.time() - os.path.getmtime(path)
    except OSError:
        return 0.0


def _create(path: str, record: dict) -> bool:
    """Create the lock file ``path`` holding ``record``; False if it exists."""
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        return False
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        json.dump(record, f)
    return True


def _take_over(path: str, dead: dict | None, log) -> bool:
    """Replace the lock ``path`` of a dead holder (``dead``: its record as read) by ours; False when
    another process is doing the same, or took it meanwhile."""
    guard = path + ".takeover"
    if not _create(guard, my_record()):
        try:
            if _age(guard) > TAKEOVER_AGE:
                os.remove(guard)  # left by a process killed during a takeover
        except OSError:
            pass
        return False
    try:
        if read_lock(path) != dead:  # another process took it (or released it) in between
            return False
        try:
            os.remove(path)
        except FileNotFoundError:
            pass
        who = f"process {dead.get('pid')}" if dead else "a process"
        if log is not None:
            log(f"note: {path} was left by {who}, which no longer runs; taking the folder over")
        return _create(path, my_record())
    finally:
        try:
            os.remove(guard)
        except OSError:
            pass


def try_lock(path: str, log=None) -> dict | None:
    """Take the lock file ``path`` (None) or return the record of the live process holding it. A
    dead holder's lock is taken over (said through ``log``). OSError: the folder cannot be written."""
    for _ in range(20):
        if _create(path, my_record()):
            return None
        other = read_lock(path)
        if other is None and _age(path) < UNWRITTEN_AGE:
            time.sleep(0.05)  # just created, its record not yet written
            continue
        if other is not None and alive(other):
            return other
        if not os.path.lexists(path):
            continue  # released meanwhile
        if _take_over(path, other, log):
            return None
        time.sleep(0.05)
    other = read_lock(path)
    return other if other is not None else {"pid": None, "host": None, "started": None}


def release(path: str) -> None:
    """Remove the lock file ``path`` if this process holds it."""
    if (read_lock(path) or {}).get("pid") == os.getpid():
        try:
            os.remove(path)
        except OSError:
            pass


@contextmanager
def locked(path: str, what: str, timeout: float = 60.0):
    """Hold the lock file ``path`` while the block runs, waiting up to ``timeout`` seconds for a
    live holder to let go (``what`` names the guarded thing in the message if it never does)."""
    t_end = time.time() + timeout
    while True:
        holder = try_lock(path)
        if holder is None:
            break
        if time.time() > t_end:
            raise RuntimeError(f"{what} is held by process {holder.get('pid')} on {holder.get('host')} since "
                               f"{holder.get('started')} and was not released within {timeout:g} s: wait for it, "
                               f"or delete {path} if no such process runs")
        time.sleep(0.05)
    try:
        yield
    finally:
        release(path)
