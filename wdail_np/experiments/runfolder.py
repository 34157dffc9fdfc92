"""Run folders: one writer at a time, all-or-nothing setup, nothing left behind.

- **A lock** (``DIR/.wdail_np.lock``: PID, host, start time) keeps a second ``train`` (or
  ``demo``, ``--resume``, ``--overwrite``) out of a folder a live process writes. A lock whose
  process no longer runs (``kill -9``, a power cut) is taken over with a note.
- **New runs are set up aside.** ``new_run`` writes the new run's first files (``config.json``,
  the first checkpoint) into a hidden staging folder inside DIR; only once they are complete
  does ``commit`` move an old run's files into a hidden folder, move the new ones in
  (``config.json`` last) and delete the old ones. A failure before that leaves the old run as it
  was; a process killed during those renames is repaired on the next start (``recover``): with
  the new ``config.json`` in place the old files go, else the old run is put back.
- **A folder holding a run** is refused unless ``overwrite``; ``demo`` replaces an earlier demo
  (its documented behaviour) but refuses any other run, as ``train`` does.
- **Stale temporaries** (``tmp*.tmp[.npz]`` of atomic writes cut short) are removed on the next
  start in the folder.
"""
from __future__ import annotations

import json
import os
import shutil
import socket
import tempfile
import time
from contextlib import contextmanager

from ..rl.files import read_json, remove_stale_temporaries

LOCK = ".wdail_np.lock"
STAGE_PREFIX = ".wdail_np.new-"
ASIDE_PREFIX = ".wdail_np.old-"
OUTPUTS = ("learning_curve.png", "policy.gif")
"""Files a run's command writes besides the run files (the demo's figure and GIF): replaced with it."""


class RunExistsError(RuntimeError):
    """The output folder holds a run, and this command may not replace it."""


class FolderBusy(RuntimeError):
    """Another live process holds the folder's lock."""


# ---------------------------------------------------------------------------------------------
# the lock
# ---------------------------------------------------------------------------------------------
_held: dict[str, int] = {}  # folders this process holds (a lock is re-entrant within a process)


def _process_start(pid: int):
    """The start time of process ``pid`` in clock ticks (Linux), to tell a reused PID apart."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[19])
    except (OSError, IndexError, ValueError):
        return None


def _alive(info: dict) -> bool:
    if info.get("host") != socket.gethostname():
        return True  # cannot tell; the message says how to release it
    pid = info.get("pid")
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    start = info.get("start")
    return start is None or _process_start(pid) in (None, start)


def _read_lock(path: str) -> dict | None:
    try:
        with open(path) as f:
            info = json.load(f)
        return info if isinstance(info, dict) else None
    except (OSError, ValueError):
        return None


def in_use(folder: str) -> dict | None:
    """The lock record of the live process that holds ``folder`` (None: no live holder)."""
    info = _read_lock(os.path.join(folder, LOCK))
    return info if info is not None and _alive(info) else None


@contextmanager
def folder_lock(folder: str, log=print):
    """Hold ``folder``'s lock while the block runs (re-entrant within this process)."""
    key = os.path.realpath(folder)
    if key in _held:
        _held[key] += 1
        try:
            yield
        finally:
            _held[key] -= 1
        return
    path = os.path.join(folder, LOCK)
    me = {"pid": os.getpid(), "host": socket.gethostname(), "start": _process_start(os.getpid()),
          "started": time.strftime("%Y-%m-%d %H:%M:%S")}
    for _ in range(5):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            other = _read_lock(path)
            if other is not None and _alive(other):
                raise FolderBusy(f"output folder {folder!r} is in use by another wdail_np process (PID "
                                 f"{other.get('pid')} on {other.get('host')}, since {other.get('started')}): wait "
                                 f"for it to finish or stop it (if none runs, delete {path})") from None
            who = f"process {other.get('pid')}" if other else "a process"
            log(f"note: {path} was left by {who}, which no longer runs; taking the folder over")
            try:
                os.remove(path)
            except FileNotFoundError:
                pass
            continue
        except OSError as e:
            raise ValueError(f"output folder {folder!r}: cannot write there ({e.strerror})") from None
        with os.fdopen(fd, "w") as f:
            json.dump(me, f)
        break
    else:
        raise FolderBusy(f"output folder {folder!r}: another process keeps taking its lock {path}")
    _held[key] = 1
    try:
        yield
    finally:
        del _held[key]
        if (_read_lock(path) or {}).get("pid") == me["pid"]:
            try:
                os.remove(path)
            except OSError:
                pass


# ---------------------------------------------------------------------------------------------
# what a folder holds
# ---------------------------------------------------------------------------------------------
def held_files(out: str, run_files) -> list[str]:
    """The files of ``run_files`` (and ``OUTPUTS``) that ``out`` holds."""
    return [f for f in (*run_files, *OUTPUTS) if os.path.lexists(os.path.join(out, f))]


def run_kind(out: str) -> str | None:
    """config.json's "command" ('train', 'demo'), None when unreadable."""
    try:
        return read_json(os.path.join(out, "config.json"), "config.json").get("command")
    except (OSError, ValueError):
        return None


def recover(out: str, run_files, log=print) -> None:
    """Repair what a process killed during ``Setup.commit`` (or before it) left in ``out``
    (``run_files``: the names of a run's files there)."""
    try:
        names = sorted(os.listdir(out))
    except OSError:
        return
    for name in names:
        p = os.path.join(out, name)
        if not os.path.isdir(p) or os.path.islink(p):
            continue
        if name.startswith(STAGE_PREFIX):
            shutil.rmtree(p, ignore_errors=True)
            log(f"note: removed {p}, the setup of a run that never started")
        elif name.startswith(ASIDE_PREFIX):
            if os.path.lexists(os.path.join(out, "config.json")):  # the new run was in place
                shutil.rmtree(p, ignore_errors=True)
                log(f"note: removed {p}, the files of a run that was being replaced")
            else:  # cut short before the new run's config.json arrived: the old run comes back
                for f in held_files(out, run_files):
                    _remove(os.path.join(out, f))
                for f in os.listdir(p):
                    os.replace(os.path.join(p, f), os.path.join(out, f))
                shutil.rmtree(p, ignore_errors=True)
                log(f"note: restored the run in {out!r}, whose replacement had been cut short")


def _remove(path: str) -> None:
    if os.path.isdir(path) and not os.path.islink(path):
        shutil.rmtree(path)
    else:
        os.remove(path)


def ensure_folder(out: str, flag: str = "--out") -> bool:
    """Create ``out`` if needed (True if created here); a path that cannot be a folder is refused."""
    if os.path.isdir(out):
        return False
    if os.path.lexists(out):
        raise ValueError(f"{flag} {out!r} is a file, not a folder")
    try:
        os.makedirs(out)
    except OSError as e:
        raise ValueError(f"{flag} {out!r}: cannot create the folder ({e.strerror})") from None
    return True


# ---------------------------------------------------------------------------------------------
# a new run
# ---------------------------------------------------------------------------------------------
class Setup:
    """The staging folder of a new run: write its first files to ``path(name)``, then ``commit``."""

    def __init__(self, out: str, held: list[str], run_files, log):
        self.out, self.held, self.run_files, self.log = out, held, run_files, log
        self.stage = tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=out)
        self.committed = False

    def path(self, name: str) -> str:
        return os.path.join(self.stage, name)

    def commit(self) -> None:
        """Replace the old run (if any) by the staged files; the old files are deleted last."""
        out = self.out
        try:
            aside = tempfile.mkdtemp(prefix=ASIDE_PREFIX, dir=out) if self.held else None
            for f in sorted(self.held, key=lambda n: n != "config.json"):  # config.json first
                os.replace(os.path.join(out, f), os.path.join(aside, f))
            for f in sorted(os.listdir(self.stage), key=lambda n: n == "config.json"):  # config.json last
                os.replace(os.path.join(self.stage, f), os.path.join(out, f))
        except OSError as e:
            recover(out, self.run_files, self.log)
            raise ValueError(f"output folder {out!r}: could not put the new run in place ({e.strerror}); "
                             "the old run is kept") from None
        self.committed = True
        shutil.rmtree(self.stage, ignore_errors=True)
        if aside is not None:
            shutil.rmtree(aside, ignore_errors=True)
        remove_stale_temporaries(out, self.log)

    def discard(self) -> None:
        if not self.committed:
            shutil.rmtree(self.stage, ignore_errors=True)


@contextmanager
def new_run(out: str, run_files, describe, overwrite: bool = False, kind: str = "train", log=print):
    """Hold ``out`` for a new run: create it, lock it, repair leftovers, refuse a run already there
    (unless ``overwrite``, or ``kind`` 'demo' over an earlier demo; ``describe(out)`` says what the
    folder holds), and yield a ``Setup``. Refusals and failures before ``commit`` leave the folder
    as it was (a folder created here is removed); the lock is held until the block ends (the
    whole run). ``run_files``: the names of a run's files."""
    created = ensure_folder(out)
    try:
        with folder_lock(out, log):
            recover(out, run_files, log)
            held = held_files(out, run_files)
            if held and not overwrite and not (kind == "demo" and run_kind(out) == "demo"):
                raise RunExistsError(f"{describe(out)}; pass --overwrite to replace it or choose another --out")
            setup = Setup(out, held, run_files, log)
            try:
                yield setup
            finally:
                setup.discard()
    except BaseException:
        if created:
            try:
                os.rmdir(out)  # only when nothing was written
            except OSError:
                pass
        raise


@contextmanager
def existing_run(out: str, run_files, log=print):
    """Hold the folder of a run to continue (``--resume``): its lock, and leftovers repaired."""
    with folder_lock(out, log):
        recover(out, run_files, log)
        yield
