"""Small helpers shared by the training commands: CSV progress files, JSON, RNG state, timing, and
paths as records name them (``portable_path``).

Every file this package reads goes through ``check_file`` first: by ``stat``, before anything is
opened, a missing path, a folder, a FIFO (whose ``open`` would block forever) or a device is
refused with one line naming the file. ``read_json`` and ``read_csv`` name the file in every
error too. Temporaries of ``atomic_file`` are ``tmp<8 characters>.tmp[.npz]`` beside their
target; ``stale_temporaries`` finds those a killed process left.
"""
from __future__ import annotations

import csv
import errno
import io
import json
import math
import os
import re
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

PACKAGE_DIR = Path(__file__).resolve().parents[1]
REPO_ROOT = PACKAGE_DIR.parent  # the folder holding the package (site-packages when installed)


def portable_path(path, root=None) -> str:
    """``path`` as a record names it: relative to the repository root (POSIX separators) when it lies
    inside it, else by its file name alone (its folder exists only on that machine). Never absolute."""
    root = Path(REPO_ROOT if root is None else root).resolve()
    p = Path(os.path.abspath(os.fspath(path))).resolve()
    try:
        return p.relative_to(root).as_posix()
    except ValueError:
        return p.name


def not_an_option(path) -> str:
    """``path`` as a command names it: one that starts with ``-`` (``--out=-runs``) gets ``./`` in front,
    so that a command line, ours or one a message suggests, never takes it for an option."""
    path = os.fspath(path)
    return os.path.join(os.curdir, path) if path.startswith("-") else path


_WHAT_TO_DO = {
    errno.EEXIST: "exists already (a file where a folder belongs?): name another path",
    errno.EISDIR: "is a folder where a file belongs: name a file",
    errno.ENOTDIR: "runs through a file where a folder belongs: name a path under a folder",
    errno.EACCES: "cannot be written by this user: choose a place you can write, or change its permissions",
    errno.EPERM: "may not be changed (permissions, or an immutable file): choose another place",
    errno.EROFS: "is on a read-only file system: choose a place you can write",
    errno.ENOSPC: "cannot be written: the disk is full; free some space and run the command again",
    errno.ENAMETOOLONG: "is longer than this system allows: choose a shorter path",
    errno.ELOOP: "runs through a loop of symbolic links: name a real folder",
    errno.ENOENT: "does not exist: check the path",
}


def os_error_text(e: OSError) -> str:
    """An OSError in one line a user can act on: the path(s) it names and what to do, never the
    bare ``[Errno N] ...`` of ``str(e)`` (an error raised with a message of ours is that message)."""
    if e.errno is None or not e.strerror:
        return str(e)
    paths = " / ".join(repr(os.fspath(f)) for f in (e.filename, e.filename2) if f is not None) or "a file"
    return f"{paths} {_WHAT_TO_DO.get(e.errno, f'cannot be used ({e.strerror})')}"


def distinct_paths(paths) -> tuple[list[str], list[tuple[str, str]]]:
    """(each path once, in the order given; [(a name left out, the name kept for the same file or
    folder)]): ``RUN``, ``RUN/``, ``./RUN`` and a symbolic link to it name one folder."""
    kept, repeated, first = [], [], {}
    for f in paths:
        key = os.path.normcase(os.path.realpath(f))
        if key in first:
            repeated.append((f, first[key]))
        else:
            first[key] = f
            kept.append(f)
    return kept, repeated


def check_file(path, what: str = "file") -> str:
    """``path`` if it names an existing regular file; else a one-line error naming it: missing
    (FileNotFoundError), empty, a folder, a FIFO, a device or a socket (ValueError). Decided by
    ``stat``, so a FIFO is never opened (that would block until something writes to it)."""
    path = os.fspath(path)
    if path == "":
        raise ValueError(f"{what} is empty (''): name the file")
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} {path!r} does not exist") from None
    except OSError as e:
        raise ValueError(f"{what} {path!r} cannot be read ({e.strerror})") from None
    if stat.S_ISDIR(st.st_mode):
        raise ValueError(f"{what} {path!r} is a folder, not a file: name the file itself")
    if not stat.S_ISREG(st.st_mode):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode) else "a device" if
                stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                else "not a regular file")
        raise ValueError(f"{what} {path!r} is {kind}, not a regular file: name the file itself")
    return path


def read_json(path, what: str = "JSON file", kind: type | None = dict):
    """The JSON in ``path`` (checked by ``check_file``), of type ``kind`` (None: any); every
    problem is one line naming the file."""
    check_file(path, what)
    try:
        with open(path, encoding="utf-8") as f:
            obj = json.load(f)
    except UnicodeDecodeError:
        raise ValueError(f"{what} {os.fspath(path)!r} is not UTF-8 text") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{what} {os.fspath(path)!r} is not valid JSON ({e.msg} at line {e.lineno}, column "
                         f"{e.colno}); restore it or start again") from None
    except RecursionError:
        raise ValueError(f"{what} {os.fspath(path)!r} is nested too deeply to be a record") from None
    if kind is not None and not isinstance(obj, kind):
        want = {dict: "an object", list: "a list"}.get(kind, kind.__name__)
        raise ValueError(f"{what} {os.fspath(path)!r} holds a JSON {type(obj).__name__}, not {want}")
    return obj


_TEMPORARY = re.compile(r"tmp[a-z0-9_]{8}\.tmp(\.npz)?")


def stale_temporaries(folder) -> list[str]:
    """The temporaries of ``atomic_file`` in ``folder`` (file names): what a process killed during
    a write leaves behind. Only call it while no other process writes there (a run folder's lock)."""
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    return sorted(n for n in names if _TEMPORARY.fullmatch(n) and os.path.isfile(os.path.join(folder, n))
                  and not os.path.islink(os.path.join(folder, n)))


def remove_stale_temporaries(folder, log=None) -> list[str]:
    """Remove ``stale_temporaries(folder)``; with ``log``, say so in one line."""
    gone = []
    for n in stale_temporaries(folder):
        try:
            os.remove(os.path.join(folder, n))
            gone.append(n)
        except OSError:
            pass
    if gone and log is not None:
        log(f"note: removed {len(gone)} temporary file(s) left in {os.fspath(folder)} by an interrupted write "
            f"({', '.join(gone)})")
    return gone


@contextmanager
def atomic_file(path: str, mode: str = "w", suffix: str = ".tmp"):
    """Open a temporary file beside ``path`` for writing; on success rename it over ``path``.
    A crash or an exception never leaves a half-written file under ``path``."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=suffix)
    try:
        with os.fdopen(fd, mode) as f:
            yield f
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file normal permissions
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def write_text_atomic(path: str, text: str) -> None:
    with atomic_file(path, "w") as f:
        f.write(text)


def write_json(path: str, obj) -> None:
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def write_csv(path: str, rows: list[dict]) -> None:
    """All rows, columns in first-seen order; missing values are left empty."""
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _fmt(v) for k, v in r.items()})
    write_text_atomic(path, buf.getvalue())


def read_csv(path: str, what: str = "CSV file") -> list[dict]:
    """Rows of a CSV file written by ``write_csv`` (numbers parsed, empty cells NaN); a file that
    is not text, or has rows longer than its header, is refused in one line naming it."""
    check_file(path, what)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except UnicodeDecodeError:
        raise ValueError(f"{what} {path!r} is not UTF-8 text") from None
    except csv.Error as e:
        raise ValueError(f"{what} {path!r} is not a valid CSV file ({e})") from None
    for i, r in enumerate(rows):
        if None in r:
            raise ValueError(f"{what} {path!r}: line {i + 2} has more cells than the header")
    return [{k: _parse(v) for k, v in r.items()} for r in rows]


def _fmt(v):
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return v


def _parse(v: str | None):
    if v is None or v == "":  # None: a row shorter than the header
        return float("nan")
    try:
        return int(v)
    except ValueError:
        try:
            return float(v)
        except ValueError:
            return v


def rng_state(rng: np.random.Generator) -> np.ndarray:
    """The Generator's full state as a JSON string array (storable in npz without pickle)."""
    return np.array(json.dumps(rng.bit_generator.state))


def set_rng_state(rng: np.random.Generator, state: np.ndarray) -> None:
    rng.bit_generator.state = json.loads(str(state))


def fmt_line(items: dict) -> str:
    """'key value' pairs for a one-line progress report."""
    parts = []
    for k, v in items.items():
        if isinstance(v, float):
            parts.append(f"{k} {v:.4g}" if not math.isnan(v) else f"{k} -")
        else:
            parts.append(f"{k} {v}")
    return " | ".join(parts)


def save_npz_atomic(path: str, arrays: dict, compress: bool = False) -> None:
    """np.savez to a temporary file in the same folder, then rename: a crash never leaves a
    half-written file under ``path``."""
    with atomic_file(path, "wb", suffix=".tmp.npz") as f:
        (np.savez_compressed if compress else np.savez)(f, **arrays)


def read_npz(path: str, what: str = "file") -> dict[str, np.ndarray]:
    """Load every array of an npz without pickle, with errors that name the problem (a missing
    path, a folder, a FIFO or a device is refused by ``check_file`` before anything is opened)."""
    check_file(path, what)
    with open(path, "rb") as f:
        magic = f.read(4)
    if magic != b"PK\x03\x04":
        raise ValueError(f"{what} {path!r} is not a valid npz file (it does not start like a zip archive)")
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except ValueError as e:
        if "pickle" in str(e).lower():
            raise ValueError(f"{what} {path!r} contains pickled objects; refusing to load it "
                             "(only plain numeric/string arrays are allowed)") from None
        raise ValueError(f"{what} {path!r} is not a valid npz file: {e}") from None
    except (OSError, EOFError) as e:
        raise ValueError(f"{what} {path!r} is not a valid npz file ({type(e).__name__}: {e})") from None
    except Exception as e:  # zipfile.BadZipFile and friends
        raise ValueError(f"{what} {path!r} is not a valid npz file ({type(e).__name__}: {e})") from None
