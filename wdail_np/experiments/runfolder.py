"""Run folders: one writer at a time, all-or-nothing setup, nothing left behind.

- **A lock** (``DIR/.wdail_np.lock``: PID, host, start time; ``locks``) keeps a second ``train``
  (or ``demo``, ``--resume``, ``--overwrite``) out of a folder a live process writes. A lock whose
  process no longer runs (``kill -9``, a power cut) is taken over with a note.
- **New runs are set up aside, and swapped in or not at all.** ``new_run`` writes the new run's
  first files (``config.json``, the first checkpoint) into a hidden staging folder inside DIR;
  only once they are complete does ``commit`` swap the runs: it writes the plan (``SWAP_PLAN``:
  the old run's files and the new one's) into a hidden folder, moves the old run's files into
  that folder (``config.json`` first), then the new ones in (``config.json`` last), and deletes
  the old ones. Every step is a rename, and the files on disk with the plan say how far a swap
  got (``settle``): the old run's files all set aside and the new ones all in place is a finished
  swap; anything short of that is undone (the new files moved out first, then the old ones put
  back), whether a rename failed (a file that cannot be moved, a full disk: the error names the
  file) or the process was killed (repaired on the next start, ``recover``). The old run comes
  back byte for byte; files that are not the run's (a sweep's ``train.log``, notes) never move.
- **A folder holding a run** is refused unless ``overwrite``; ``demo`` replaces an earlier demo
  (its documented behaviour) but refuses any other run, as ``train`` does.
- **Stale temporaries** (``tmp*.tmp[.npz]`` of atomic writes cut short) are removed on the next
  start in the folder.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager

from ..io.files import read_json, remove_stale_temporaries, write_json
from .locks import alive, read_lock, release, try_lock

LOCK = ".wdail_np.lock"
STAGE_PREFIX = ".wdail_np.new-"
ASIDE_PREFIX = ".wdail_np.old-"
DONE_PREFIX = ".wdail_np.done-"
"""An aside folder renamed so once its swap finished: deleting it can never be mistaken for a swap cut short."""
SWAP_PLAN = ".swap.json"
"""In the aside folder: {"old": the old run's files, "new": the new run's, "stage": the staging folder}."""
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


def in_use(folder: str) -> dict | None:
    """The lock record of the live process that holds ``folder`` (None: no live holder)."""
    info = read_lock(os.path.join(folder, LOCK))
    return info if info is not None and alive(info) else None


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
    try:
        other = try_lock(path, log)
    except OSError as e:
        raise ValueError(f"output folder {folder!r}: cannot write there ({e.strerror or e})") from None
    if other is not None:
        raise FolderBusy(f"output folder {folder!r} is in use by another wdail_np process (PID "
                         f"{other.get('pid')} on {other.get('host')}, since {other.get('started')}): wait "
                         f"for it to finish or stop it (if none runs, delete {path})")
    _held[key] = 1
    try:
        yield
    finally:
        del _held[key]
        release(path)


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
    (``run_files``: the names of a run's files there): a swap cut short is finished or undone
    (``settle``), staging folders of runs that never started are removed."""
    try:
        names = sorted(os.listdir(out))
    except OSError:
        return
    keep = set()  # staging folders an unsettled swap still needs
    for name in names:
        p = os.path.join(out, name)
        if not os.path.isdir(p) or os.path.islink(p):
            continue
        if name.startswith(ASIDE_PREFIX):
            try:
                finished = settle(out, p, run_files)
            except OSError as e:
                plan = _read_plan(p)
                keep.add((plan or {}).get("stage"))
                log(f"note: could not settle the replacement of the run in {out!r} ({e}); "
                    f"the old run's files are in {p}")
                continue
            log(f"note: removed {p}, the files of a run that was being replaced" if finished else
                f"note: restored the run in {out!r}, whose replacement had been cut short")
        elif name.startswith(DONE_PREFIX):
            shutil.rmtree(p, ignore_errors=True)
    for name in sorted(os.listdir(out)):  # again: undoing a swap may have moved files back into its stage
        p = os.path.join(out, name)
        if name.startswith(STAGE_PREFIX) and name not in keep and os.path.isdir(p) and not os.path.islink(p):
            shutil.rmtree(p, ignore_errors=True)
            log(f"note: removed {p}, the setup of a run that never started")


def _read_plan(aside: str) -> dict | None:
    try:
        plan = read_json(os.path.join(aside, SWAP_PLAN), "swap plan")
    except (OSError, ValueError):
        return None
    names = (plan.get("old"), plan.get("new"))
    ok = (all(isinstance(n, list) for n in names) and isinstance(plan.get("stage"), str)
          and plan["stage"].startswith(STAGE_PREFIX)
          and all(isinstance(f, str) and f not in ("", ".", "..") and os.sep not in f
                  for f in [*names[0], *names[1], plan["stage"]]))
    return plan if ok else None


def settle(out: str, aside: str, run_files) -> bool:
    """Finish or undo the swap whose aside folder is ``aside``, from what is on disk; True if the
    new run was in place (the old files are deleted), False if the old run was put back.

    ``commit`` moves every old file into ``aside`` before it moves any new one in, and moves new
    files out before it puts any old one back, so the disk says where a swap stands: with every
    old file aside, the new files found in ``out`` are the new run's; with one missing, no new
    file is in ``out`` but old ones. An aside folder without a readable plan (its plan not yet
    written, or made by a version without plans) is settled by ``config.json``: in ``out``, the
    swap had finished (it moves first out and last in); else the run's files it holds go back."""
    plan = _read_plan(aside)
    if plan is None:
        if os.path.lexists(os.path.join(out, "config.json")):
            _drop(aside)  # the new run's config.json (it comes last), or the old one, never set aside
            return True
        for f in [f for f in os.listdir(aside) if f in (*run_files, *OUTPUTS)]:
            os.replace(os.path.join(aside, f), os.path.join(out, f))
        _drop(aside)
        return False
    old, new = plan["old"], plan["new"]
    aside_all = all(os.path.lexists(os.path.join(aside, f)) for f in old)
    moved_in = [f for f in new if os.path.lexists(os.path.join(out, f))] if aside_all else []
    if aside_all and len(moved_in) == len(new):
        _drop(aside)
        return True
    stage = os.path.join(out, plan["stage"])
    for f in moved_in:  # the new run's files out first: what stays in ``out`` is then the old run's
        os.makedirs(stage, exist_ok=True)
        os.replace(os.path.join(out, f), os.path.join(stage, f))
    for f in old:
        if os.path.lexists(os.path.join(aside, f)):
            os.replace(os.path.join(aside, f), os.path.join(out, f))
    _drop(aside)
    return False


def _drop(aside: str, log=None) -> None:
    """Delete a settled aside folder: first renamed (one step), so that deleting it half way can
    never look like a swap cut short; a file that cannot be deleted is left in the renamed folder
    (said through ``log``, and tried again on the next start)."""
    done = os.path.join(os.path.dirname(aside), DONE_PREFIX + os.path.basename(aside)[len(ASIDE_PREFIX):])
    try:
        os.replace(aside, done)
    except OSError:
        try:  # without its plan the folder is settled by config.json, which says the same
            os.remove(os.path.join(aside, SWAP_PLAN))
        except FileNotFoundError:
            pass
        except OSError:
            return  # left as it is: the next start settles it again
        done = aside
    shutil.rmtree(done, ignore_errors=True)
    if log is not None and os.path.lexists(done):
        log(f"note: could not delete every file of the replaced run in {done}; delete it by hand")


def _remove(path: str) -> None:
    if os.path.isdir(path) and not os.path.islink(path):
        shutil.rmtree(path)
    else:
        os.remove(path)


def ensure_folder(out: str, flag: str = "--out") -> list[str]:
    """Create ``out`` and its missing parents; returns the folders created here, the top one first
    (``remove_created`` takes them away again). A path that cannot be a folder is refused, and a
    creation that fails half way leaves no folder behind."""
    if os.path.isdir(out):
        return []
    if os.path.lexists(out):
        raise ValueError(f"{flag} {out!r} is a file, not a folder")
    missing, p = [], os.path.abspath(out)
    while not os.path.lexists(p) and os.path.dirname(p) != p:
        missing.insert(0, p)
        p = os.path.dirname(p)
    created = []
    try:
        for folder in missing:
            os.mkdir(folder)
            created.append(folder)
    except OSError as e:
        remove_created(created)
        raise ValueError(f"{flag} {out!r}: cannot create the folder ({e.strerror or e})") from None
    return created


def remove_created(created: list[str]) -> None:
    """Remove the folders ``ensure_folder`` created, deepest first, as long as they are empty."""
    for folder in reversed(created):
        try:
            os.rmdir(folder)
        except OSError:
            return


# ---------------------------------------------------------------------------------------------
# a new run
# ---------------------------------------------------------------------------------------------
class Setup:
    """The staging folder of a new run: write its first files to ``path(name)``, then ``commit``."""

    def __init__(self, out: str, held: list[str], run_files, log):
        self.out, self.held, self.run_files, self.log = out, held, run_files, log
        self.stage = tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=out)
        self.committed = self.keep_stage = False

    def path(self, name: str) -> str:
        return os.path.join(self.stage, name)

    def commit(self) -> None:
        """Swap the staged files in for the old run (if any), all or nothing: a failed step puts
        the old run back as it was (``settle``) and the error names the file."""
        out, aside, step = self.out, None, "setting the old run aside"
        new = sorted(os.listdir(self.stage), key=lambda n: n == "config.json")  # config.json last
        try:
            if self.held:
                aside = tempfile.mkdtemp(prefix=ASIDE_PREFIX, dir=out)
                write_json(os.path.join(aside, SWAP_PLAN), {"old": sorted(self.held), "new": new,
                                                            "stage": os.path.basename(self.stage)})
                for f in sorted(self.held, key=lambda n: n != "config.json"):  # config.json first
                    step = f"moving {os.path.join(out, f)!r} aside"
                    os.replace(os.path.join(out, f), os.path.join(aside, f))
            for f in new:
                step = f"moving the new {f} into {out!r}"
                os.replace(os.path.join(self.stage, f), os.path.join(out, f))
        except OSError as e:
            failed = f"{step}: {e.strerror or e}"
            if aside is not None:
                try:
                    settle(out, aside, self.run_files)
                except OSError as e2:
                    self.keep_stage = True
                    raise ValueError(f"output folder {out!r}: could not put the new run in place ({failed}), nor "
                                     f"the old run back ({e2.strerror or e2}): its files are in {aside!r}; the next "
                                     "start in the folder tries again") from None
            raise ValueError(f"output folder {out!r}: could not put the new run in place ({failed}); "
                             "the old run is kept as it was") from None
        except BaseException:  # Ctrl-C half way: the old run back, as a failed step would have it
            if aside is not None:
                try:
                    settle(out, aside, self.run_files)
                except OSError:
                    self.keep_stage = True  # the next start settles it
            raise
        self.committed = True
        shutil.rmtree(self.stage, ignore_errors=True)
        if aside is not None:
            _drop(aside, self.log)
        remove_stale_temporaries(out, self.log)

    def discard(self) -> None:
        if not self.committed and not self.keep_stage:
            shutil.rmtree(self.stage, ignore_errors=True)


@contextmanager
def new_run(out: str, run_files, describe, overwrite: bool = False, kind: str = "train", log=print):
    """Hold ``out`` for a new run: create it, lock it, repair leftovers, refuse a run already there
    (unless ``overwrite``, or ``kind`` 'demo' over an earlier demo; ``describe(out)`` says what the
    folder holds), and yield a ``Setup``. Refusals and failures before ``commit`` leave the folder
    as it was (the folders created here are removed); the lock is held until the block ends (the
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
        remove_created(created)  # only the folders still empty: nothing written is removed
        raise


@contextmanager
def existing_run(out: str, run_files, log=print):
    """Hold the folder of a run to continue (``--resume``): its lock, and leftovers repaired."""
    with folder_lock(out, log):
        recover(out, run_files, log)
        yield
