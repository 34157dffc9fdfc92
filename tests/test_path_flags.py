"""Every path flag of every command (``experiments.paths.PATH_FLAGS``), given a path of each hostile
kind: a newline or a tab in it, a name or a whole path longer than the system allows, a folder
under a file, a loop of symbolic links, bytes that are not text, a file where a folder belongs
and the reverse, a missing input, a folder this user cannot write, a file name ending in a
separator, a device or a FIFO to be written over, a name Windows keeps for a device.

Each is refused before any work: exit code 2, one line ``error: ...`` that names the flag and the
reason, no traceback and no bare ``[Errno N]``, and nothing created or changed under the test's
folder (empty folders included). Each command's argv also carries a later refusal (``--steps 0``,
a ``--readme`` without blocks), so a path that slipped through is refused for another reason and
the test fails fast instead of training."""
import os
import sys
from pathlib import Path

import pytest

from wdail_np import cli
from wdail_np.experiments.paths import (IN_FILE, IN_FOLDER, OUT_FILE, OUT_FOLDER, PATH_FLAGS, UPDATE_FILE,
                                        UPDATE_FOLDER)

ENV = "InvertedPendulum-v5"
FORBIDDEN = ("Traceback", "[Errno", "[WinError")
FOLDER_ROLES = (IN_FOLDER, OUT_FOLDER, UPDATE_FOLDER)
GRADER = ("grade", "homework")  # their paths are checked by teaching.homework


def base_argv(command, t: Path) -> list[str]:
    """A command line of ``command`` whose paths are fine and which is refused after the path checks."""
    return {
        "train": ["train", "--algo", "bc", "--env", ENV, "--steps", "0", "--out", str(t / "run")],
        "evaluate": ["evaluate", "--policy", str(t / "policy.npz"), "--episodes", "0"],
        "plot": ["plot", str(t / "runA"), "--out", str(t / "fig.png")],
        "demo": ["demo", "--out", str(t / "demo"), "--steps", "0"],
        "bench": ["bench", "--iterations", "0"],
        "sweep": ["sweep", "--envs", ENV, "--steps", "0", "--out", str(t / "sweep")],
        "expert": ["expert", "--env", ENV, "--steps", "0", "--out", str(t / "demos.npz")],
        "report": ["report", "--figures", str(t / "figs"), "--claims", str(t / "claims.md"),
                   "--readme", str(t / "plain.md")],
        "benchmark": ["benchmark", "--readme", str(t / "plain.md")],
        "horizons": ["horizons", "--out", str(t / "h.csv")],
    }[command]


def with_path(argv: list[str], p, value: str) -> list[str]:
    if p.dest == "dirs":  # plot's positional run folders
        return [argv[0], value, *argv[2:]]
    argv = list(argv)
    flag = p.flag
    if flag in argv:
        argv[argv.index(flag) + 1] = value
        return argv
    if p.dest == "resume":  # --resume DIR alone: the run's settings come from DIR
        return ["train", "--resume", value]
    return argv + [flag, value]


def hostile(kind: str, p, t: Path):
    """(the value, a word the refusal must say), or None when the kind does not apply here."""
    suffix = p.suffixes[0] if p.suffixes else ""
    folder = p.role in FOLDER_ROLES
    reading = p.role in (IN_FILE, IN_FOLDER, UPDATE_FILE, UPDATE_FOLDER)
    if kind == "newline":
        return str(t / f"a\nb{suffix}"), "newline"
    if kind == "tab":
        return str(t / f"a\tb{suffix}"), "tab"
    if kind == "name_too_long":
        return str(t / ("x" * 300 + suffix)), "bytes"
    if kind == "path_too_long":
        return str(t / "/".join(["y" * 200] * 25)) + suffix, "bytes long"
    if kind == "under_a_file":
        return str(t / "afile" / f"x{suffix}"), "not a folder"
    if kind == "symlink_loop":
        if os.name == "nt":
            return None
        return str(t / "loop1" / f"x{suffix}"), "symbolic link"
    if kind == "not_text":
        if os.name == "nt" or sys.platform == "darwin":
            return None  # their file systems take only text: such a name never reaches a command
        return str(t / f"a\udcffb{suffix}"), "not utf-8 text"
    if kind == "wrong_kind":
        return (str(t / "afile"), "is a file, not a folder") if folder else (str(t / f"adir{suffix}"), "is a folder")
    if kind == "missing":
        if not reading:
            return None
        return str(t / f"nowhere{suffix}"), "no such folder" if folder else "does not exist"
    if kind == "unwritable":
        if reading and p.role not in (UPDATE_FILE, UPDATE_FOLDER):
            return None
        if p.role == UPDATE_FOLDER:
            return str(t / "locked" / "inner"), "cannot write"
        if p.role == UPDATE_FILE:
            return str(t / "locked" / "plain.md"), "cannot write"
        return str(t / "locked" / f"new{suffix}"), "cannot write"
    if kind == "ends_in_separator":
        return (None if folder else (str(t / f"new{suffix}") + os.sep, "path separator"))
    if kind == "device":
        if p.role != OUT_FILE or os.name == "nt" or not os.path.exists("/dev/null"):
            return None
        if suffix:  # a FIFO with the flag's suffix stands for a special file there
            return str(t / f"pipe{suffix}"), "FIFO"
        return "/dev/null", "device"
    if kind == "windows_reserved":
        if os.name != "nt":
            return None
        return str(t / f"NUL{suffix}"), "Windows keeps the name"
    raise AssertionError(kind)


KINDS = ("newline", "tab", "name_too_long", "path_too_long", "under_a_file", "symlink_loop", "not_text",
         "wrong_kind", "missing", "unwritable", "ends_in_separator", "device", "windows_reserved")
CASES = [(c, p) for c, flags in PATH_FLAGS.items() for p in flags]


def setup_folder(t: Path) -> None:
    (t / "policy.npz").write_bytes(b"not read: the refusal comes first")
    (t / "runA").mkdir()
    (t / "plain.md").write_text("no marked blocks\n")
    (t / "afile").write_text("a file")
    for p in {p.suffixes[0] if p.suffixes else "" for _, p in CASES}:
        (t / f"adir{p}").mkdir(exist_ok=True)
    if os.name != "nt":
        for suffix in {p.suffixes[0] for _, p in CASES if p.suffixes}:
            os.mkfifo(t / f"pipe{suffix}")
        os.symlink(t / "loop2", t / "loop1")
        os.symlink(t / "loop1", t / "loop2")
    locked = t / "locked"
    (locked / "inner").mkdir(parents=True)
    (locked / "plain.md").write_text("<!-- benchmark:start -->\n<!-- benchmark:end -->\n")
    locked.chmod(0o555)
    (locked / "inner").chmod(0o555)


def tree(t: Path) -> dict:
    """Every file and folder under ``t`` (links not followed): bytes and mtimes of files, folders by name."""
    out = {}
    for root, dirs, files in os.walk(t):
        for d in dirs:
            out[os.path.relpath(os.path.join(root, d), t)] = "folder"
        for f in files:
            p = os.path.join(root, f)
            st = os.lstat(p)
            out[os.path.relpath(p, t)] = (st.st_size, st.st_mtime_ns)
    return out


@pytest.fixture
def folder(tmp_path):
    setup_folder(tmp_path)
    yield tmp_path
    (tmp_path / "locked").chmod(0o755)
    (tmp_path / "locked" / "inner").chmod(0o755)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("command, p", CASES, ids=[f"{c}{p.flag if p.flag != c else ''}" for c, p in CASES])
def test_a_hostile_path_is_refused_before_any_work(folder, capsys, monkeypatch, command, p, kind):
    case = hostile(kind, p, folder)
    if case is None:
        pytest.skip(f"{kind} does not apply to {p.flag} ({p.role}) here")
    value, reason = case
    if kind == "unwritable" and (os.name == "nt" or os.geteuid() == 0):
        # root writes everywhere and Windows has no such mode bits: the system's answer is emulated
        real, locked = os.access, str(folder / "locked")
        monkeypatch.setattr(os, "access", lambda path, mode, **kw: False if mode & os.W_OK and
                            os.fspath(path).startswith(locked) else real(path, mode, **kw))
    argv = with_path(base_argv(command, folder), p, value)
    before = tree(folder)
    capsys.readouterr()
    try:
        code = cli.main(argv)
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: "), (code, err)
    assert p.flag in lines[0] and reason in lines[0], lines[0]
    assert not any(f in lines[0] for f in FORBIDDEN), lines[0]
    assert tree(folder) == before


def test_every_path_flag_of_the_command_line_is_checked():
    """A flag whose help or metavar speaks of a file or a folder is in ``PATH_FLAGS`` (``grade`` and
    ``homework`` check theirs in teaching.homework): a new path flag cannot be left out unseen."""
    not_paths = {("benchmark", "candidate")}  # a name of a folder under wdail_np/results, from a list
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    missed = []
    for command, sp in sub.choices.items():
        if command in GRADER:
            continue
        listed = {p.dest for p in PATH_FLAGS.get(command, ())}
        for a in sp._actions:
            if a.nargs == 0 or a.dest == "help" or a.choices or a.type not in (None, str):
                continue
            words = f"{a.help or ''} {a.metavar or ''} {a.dest}".lower()
            if any(w in words for w in ("file", "folder", "dir", "png", "json", "csv", ".md")):
                if a.dest not in listed and (command, a.dest) not in not_paths:
                    missed.append(f"{command} {a.dest}")
    assert not missed, f"path flags not in PATH_FLAGS: {missed}"


def test_a_folder_whose_creation_fails_half_way_leaves_none_of_its_parents(tmp_path):
    """The check of lengths comes first on the command line; below it, ``ensure_folder`` itself
    takes away the parents it made when a deeper name cannot be made (it left 20 empty folders)."""
    from wdail_np.experiments.runfolder import ensure_folder
    deep = tmp_path / "a" / "b" / ("x" * 300) / "c"
    with pytest.raises(ValueError, match="cannot create the folder"):
        ensure_folder(str(deep))
    assert sorted(os.listdir(tmp_path)) == []
    made = ensure_folder(str(tmp_path / "p" / "q"))
    assert made == [str(tmp_path / "p"), str(tmp_path / "p" / "q")] and (tmp_path / "p" / "q").is_dir()
