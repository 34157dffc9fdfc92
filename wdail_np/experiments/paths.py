"""Every path flag of the command line, checked in one place before any work.

``PATH_FLAGS`` lists, per command, each flag that names a path and its role: a file or a folder
to read, to write, or to read and rewrite. ``check_path_arg`` checks one value by its role, and
``check_paths(args)`` every path flag of a parsed command line (``validate.validate_args`` calls it
first). The checks, in order:

- **text**: not empty (an unset shell variable), no control character (a newline or a tab makes
  every message and every suggested command that names the path unpastable), text of the file
  system's encoding (bytes that are not would make the messages themselves fail), and on Windows
  none of the characters its file names cannot hold;
- **a ``~`` no shell expanded** (``--out "~/runs"``): refused, not made into a folder named ``~``;
- **length**: the whole path and each of its names within what the system allows (``limits``),
  with room for the files a command writes inside a folder;
- **kind and existence**: a file where a file belongs and a folder where a folder belongs; what is
  read must exist (``io.files.check_file`` for files: a FIFO or a device is refused unopened);
- **writability**: what is written goes into a folder that exists or can be created, under a
  folder this user may write (a read-only file system included);
- **not the package**: nothing is written into the package's own files (``wdail_np/``, its shipped
  demonstrations in ``wdail_np/data`` included), nor a run folder made of a folder that holds it
  (``train --out .`` in a clone's root), except where the package keeps what commands make:
  ``wdail_np/results/`` (the experiments' sweeps, figures, tables) and, for ``expert --out``,
  ``wdail_np/data/`` (how the shipped demonstrations are recorded).

A refusal is a ValueError of one line that names the flag and says what to do; nothing has been
created or changed by then. The ``grade`` and ``homework`` commands check their own paths
(``teaching.homework``).
"""
from __future__ import annotations

import os
import shlex
import stat
import sys
from typing import NamedTuple

from ..io.files import check_file, not_an_option, PACKAGE_DIR

IN_FILE, IN_FOLDER = "in_file", "in_folder"
OUT_FILE, OUT_FOLDER = "out_file", "out_folder"
UPDATE_FILE, UPDATE_FOLDER = "update_file", "update_folder"
"""Roles: read, write (created if missing), or read and rewrite in place (must exist)."""
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
FOLDER_ROOM = 128
"""Bytes kept free below the path limit for what a command writes inside a folder it is given
(a sweep's ``<env>/<cell>/.wdail_np.new-XXXXXXXX/checkpoint.npz``)."""
FILE_ROOM = 24
"""... and beside a file it writes (the temporary ``tmpXXXXXXXX.tmp.npz`` of an atomic write)."""
NAME_ROOM = 10
"""Bytes a file's name leaves free for a file named after it (``expert``'s ``FILE.ckpt.npz``)."""
WINDOWS_RESERVED = {"con", "prn", "aux", "nul", *(f"com{i}" for i in range(1, 10)), *(f"lpt{i}" for i in range(1, 10))}
"""Names Windows keeps for devices, with any extension (``NUL.png`` is the null device)."""
WINDOWS_FORBIDDEN = '<>:"|?*'
WRITABLE_IN_PACKAGE = ("results",)
"""The package's folders that commands write into (``wdail_np/results``: sweeps, figures, tables)."""
EXPERT_DATA = "data"
"""... and ``expert --out``'s own: the shipped demonstrations are recorded into ``wdail_np/data``."""
MISSING_HINT = {"--homework": "; create it with 'python -m wdail_np homework init --dir {value}'"}


class PathFlag(NamedTuple):
    dest: str
    """argparse's name of the flag (its value: a path, a list of paths, or None)."""
    flag: str
    role: str
    what: str
    """What the path names, as a message says it ("the run's folder", "demo file")."""
    suffixes: tuple = ()


PATH_FLAGS = {
    "train": (PathFlag("out", "--out", OUT_FOLDER, "the run's folder"),
              PathFlag("resume", "--resume", UPDATE_FOLDER, "the run's folder"),
              PathFlag("demos", "--demos", IN_FILE, "demo file"),
              PathFlag("homework", "--homework", IN_FOLDER, "the homework workspace")),
    "evaluate": (PathFlag("policy", "--policy", IN_FILE, "policy file"),
                 PathFlag("gif", "--gif", OUT_FILE, "the GIF to write", (".gif",))),
    "plot": (PathFlag("dirs", "plot", IN_FOLDER, "a run folder (with progress.csv)"),
             PathFlag("out", "--out", OUT_FILE, "the figure to write", FIGURE_SUFFIXES)),
    "demo": (PathFlag("out", "--out", OUT_FOLDER, "the output folder"),),
    "bench": (PathFlag("json", "--json", OUT_FILE, "the JSON file to write"),),
    "sweep": (PathFlag("out", "--out", OUT_FOLDER, "the sweep's folder"),),
    "expert": (PathFlag("out", "--out", OUT_FILE, "the demo file to write (FILE.npz)", (".npz",)),
               PathFlag("from_policy", "--from-policy", IN_FILE, "the expert's file")),
    "report": (PathFlag("figures", "--figures", OUT_FOLDER, "the figures' folder"),
               PathFlag("claims", "--claims", OUT_FILE, "the claims file to write"),
               PathFlag("readme", "--readme", UPDATE_FILE, "the Markdown file to fill")),
    "benchmark": (PathFlag("readme", "--readme", UPDATE_FILE, "the Markdown file to fill"),),
    "horizons": (PathFlag("out", "--out", OUT_FILE, "the CSV to write"),),
}


def check_paths(args) -> None:
    """Every path flag of the parsed command line ``args`` (``PATH_FLAGS[args.command]``)."""
    for p in PATH_FLAGS.get(getattr(args, "command", None), ()):
        value = getattr(args, p.dest, None)
        for v in (value if isinstance(value, list) else [value]):
            check_path_arg(p.flag, v, p.role, p.what, p.suffixes)


def check_path_arg(flag: str, value, role: str, what: str, suffixes: tuple = ()) -> str:
    """``value`` of a path flag checked for its ``role`` (see the module docstring); returns it."""
    if value is None:
        return value
    check_text(flag, value, what)
    check_tilde(flag, value)
    folder = role in (IN_FOLDER, OUT_FOLDER, UPDATE_FOLDER)
    if not folder and value.endswith(("/", os.sep)):
        raise ValueError(f"{flag} {value!r} ends in a path separator, as a folder does: name {what}")
    if suffixes and not value.lower().endswith(suffixes):
        raise ValueError(f"{flag} {value!r} must end in {' or '.join(suffixes)}")
    check_length(flag, value, FOLDER_ROOM if role == OUT_FOLDER else FILE_ROOM if role == OUT_FILE else 0,
                 NAME_ROOM if role == OUT_FILE else 0)
    try:
        st = os.stat(value)
    except FileNotFoundError:
        st = None
    except OSError as e:  # e.g. a name under a file ("Not a directory"), a loop of symbolic links
        _, anc = nearest_existing(value)
        if anc is not None and not os.path.isdir(anc):
            raise ValueError(f"{flag} {value!r}: {not_a_folder(anc)}: name a path under a folder") from None
        raise ValueError(f"{flag} {value!r} cannot be used ({e.strerror or e}): name another path") from None
    if st is not None and stat.S_ISDIR(st.st_mode) and not folder:
        raise ValueError(f"{flag} {value!r} is a folder: name {what}")
    if st is not None and not stat.S_ISDIR(st.st_mode) and folder:
        raise ValueError(f"{flag} {value!r} is a file, not a folder")
    if st is not None and role == OUT_FILE and not stat.S_ISREG(st.st_mode):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode) else "a device" if
                stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "not a regular file")
        raise ValueError(f"{flag} {value!r} is {kind}: writing would replace it; name {what}")
    if st is None and role in (IN_FOLDER, UPDATE_FOLDER):
        raise ValueError(f"{flag} {value!r}: no such folder" + MISSING_HINT.get(flag, "").format(
            value=shlex.quote(not_an_option(value))))
    if role in (IN_FILE, UPDATE_FILE):
        try:
            check_file(value, what)  # missing, a FIFO, a device: refused by stat, never opened
        except (OSError, ValueError) as e:
            raise ValueError(f"{e} (check {flag})") from None
    if role in (OUT_FILE, OUT_FOLDER, UPDATE_FILE, UPDATE_FOLDER):
        check_writable(flag, value, folder and st is not None)
        check_not_the_package(flag, value, folder, what)
    return value


def real(path: str) -> str:
    """``path`` with every symbolic link of the part that exists resolved (the rest as given)."""
    return os.path.normcase(os.path.realpath(os.path.abspath(path)))


def check_not_the_package(flag: str, value: str, folder: bool, what: str, package=None) -> None:
    """``value`` writes neither inside the package (but in ``WRITABLE_IN_PACKAGE``; ``expert --out``
    also in ``EXPERT_DATA``) nor, as a folder, around it: a run folder that holds the package."""
    package = real(os.fspath(PACKAGE_DIR if package is None else package))
    target = real(value)
    allowed = [os.path.join(package, n) for n in WRITABLE_IN_PACKAGE]
    if flag == "--out" and what.startswith("the demo file"):
        allowed.append(os.path.join(package, EXPERT_DATA))
    inside = target == package or target.startswith(package + os.sep)
    if inside and not any(target.startswith(a + os.sep) for a in allowed):
        raise ValueError(f"{flag} {value!r} lies inside the package's own folder {package!r} (its code and shipped "
                         "data): name a path of your own outside it, e.g. runs/NAME (the package's commands write "
                         f"only into {os.path.join('wdail_np', WRITABLE_IN_PACKAGE[0])})")
    if folder and package.startswith(target.rstrip(os.sep) + os.sep):
        raise ValueError(f"{flag} {value!r} holds the package itself ({package!r}): a run there would write its "
                         "files beside the package's code; name a folder of your own, e.g. runs/NAME")


def check_text(flag: str, value: str, what: str) -> None:
    """Not empty, no control character, text the file system can name, no character Windows forbids."""
    if value.strip() == "":
        raise ValueError(f"{flag} is empty ({value!r}; an unset shell variable?): name {what}")
    bad = next((c for c in value if ord(c) < 32 or ord(c) == 127), None)
    if bad is not None:
        name = {"\n": "a newline", "\r": "a carriage return", "\t": "a tab"}.get(bad, f"the control character {bad!r}")
        raise ValueError(f"{flag} {value!r} holds {name}: no command or message could name that path in one line; "
                         "choose a name without it")
    try:
        value.encode(sys.getfilesystemencoding(), "strict")
    except UnicodeEncodeError:
        raise ValueError(f"{flag} {value!r} holds bytes that are not {sys.getfilesystemencoding()} text: "
                         "choose a name of plain characters") from None
    if os.name == "nt":
        drive, rest = os.path.splitdrive(value)
        hit = next((c for c in rest if c in WINDOWS_FORBIDDEN), None)
        if hit is not None:
            raise ValueError(f"{flag} {value!r} holds {hit!r}, which Windows file names cannot hold: choose another name")
        for name in rest.replace("\\", "/").split("/"):
            if name.split(".")[0].strip().lower() in WINDOWS_RESERVED or (name not in ("", ".", "..")
                                                                          and name[-1] in ". "):
                raise ValueError(f"{flag} {value!r}: Windows keeps the name {name!r} for a device or drops its "
                                 "trailing dot or space: choose another name")


def check_tilde(flag: str, value: str) -> None:
    """``'~/runs'`` quoted (or from a config, a script's variable): no shell expanded the ``~``, so the
    command would make a folder named ``~`` in the current one. Refused unless that folder exists."""
    first = value.replace("\\", "/").split("/")[0]
    if first.startswith("~") and not os.path.lexists(first):
        home = os.path.expanduser(first)
        rest = value[len(first):]
        hint = (f"{home + rest!r} (or {value} without quotes)" if home != first else
                f"the folder's full path (this system has no user {first[1:]!r})")
        raise ValueError(f"{flag} {value!r} starts with {first!r}, which only a shell expands, and only unquoted: "
                         f"write {hint}")


def limits(existing: str) -> tuple[int, int]:
    """(longest name, longest path) in bytes where ``existing`` (a folder that exists) lies:
    ``os.pathconf`` where the system has it, else Windows' 255 and 32767."""
    name_max, path_max = 255, 32767
    if hasattr(os, "pathconf"):
        for key, default in (("PC_NAME_MAX", name_max), ("PC_PATH_MAX", path_max)):
            try:
                v = os.pathconf(existing, key)
            except (OSError, ValueError):
                v = -1
            if key == "PC_NAME_MAX":
                name_max = v if v > 0 else default
            else:
                path_max = v if v > 0 else 4096
    return name_max, path_max


def check_length(flag: str, value: str, room: int, name_room: int = 0) -> None:
    """The whole path (absolute, plus ``room``) and each name (the last plus ``name_room``) within
    the system's limits."""
    full = os.path.abspath(value)
    _, anc = nearest_existing(full)
    name_max, path_max = limits(anc or os.sep)
    names = [len(os.fsencode(n)) for n in full.replace("\\", "/").split("/")]
    names[-1] += name_room
    longest = max(names, default=0)
    if longest > name_max:
        raise ValueError(f"{flag} {value!r} holds a name of {longest - (name_room if longest == names[-1] else 0)} "
                         f"bytes; this system allows {name_max}"
                         + (f" (less {name_room} for the files written beside it)" if name_room else "")
                         + ": choose shorter names")
    if len(os.fsencode(full)) + room >= path_max:
        raise ValueError(f"{flag}: the path is {len(os.fsencode(full))} bytes long; this system allows {path_max} "
                         f"(less {room} for what is written inside): choose a shorter path")


def nearest_existing(path: str) -> tuple[list[str], str | None]:
    """(the missing folders from the top down, the nearest ancestor that exists (None: none))."""
    missing, p = [], os.path.abspath(path)
    while not os.path.lexists(p):
        missing.insert(0, p)
        parent = os.path.dirname(p)
        if parent == p:
            return missing, None
        p = parent
    return missing, p


def not_a_folder(path: str) -> str:
    """What ``path``, which exists (``lexists``) but is no folder, is, in a few words."""
    if os.path.islink(path) and not os.path.exists(path):
        return f"{path!r} is a symbolic link that leads nowhere (a loop, or its target is missing)"
    return f"{path!r} is a file, not a folder"


def check_writable(flag: str, value: str, exists_as_folder: bool) -> None:
    """What ``value`` writes lands in a folder that exists or can be made, and this user may write it."""
    where = os.path.abspath(value) if exists_as_folder else os.path.dirname(os.path.abspath(value))
    _, anc = nearest_existing(where)
    if anc is None:
        raise ValueError(f"{flag} {value!r}: no folder of that path exists: name a path under an existing folder")
    if not os.path.isdir(anc):
        raise ValueError(f"{flag} {value!r}: {not_a_folder(anc)}: name a path under a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {value!r}: this user cannot write in {anc!r} (or it is on a read-only file system): "
                         "choose a folder you can write")
