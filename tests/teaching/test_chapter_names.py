"""Every ``wdail_np`` name the notes, the chapters and their solutions mention exists: dotted names
(``wdail_np.imitation.rewards.reward_input``, and a module's short name with an attribute such as
``probes.auc`` or ``imitation.demos.leave_out_weak``), ``from wdail_np.x import a, b`` and the commands of
``python -m wdail_np CMD`` / ``python -m wdail_np.x.y``, and the package files named as paths."""
from __future__ import annotations

import importlib
import json
import pkgutil
import re
from pathlib import Path

import pytest

import wdail_np
from wdail_np.cli import build_parser

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = ROOT / "notebooks"
TEXTS = sorted([NOTEBOOKS / "00_notes_on_the_paper.md", *NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"),
                *(NOTEBOOKS / "solutions").glob("*.md")])


def _text(path: Path) -> str:
    if path.suffix == ".ipynb":
        return "\n".join("".join(c["source"]) for c in json.loads(path.read_text(encoding="utf-8"))["cells"])
    return path.read_text(encoding="utf-8")


def _modules() -> dict[str, list[str]]:
    """short name (the last one or two parts) -> the full names of the package's modules."""
    out: dict[str, list[str]] = {}
    for m in pkgutil.walk_packages(wdail_np.__path__, "wdail_np."):
        parts = m.name.split(".")
        for k in (1, 2):
            if len(parts) > k:
                out.setdefault(".".join(parts[-k:]), []).append(m.name)
    return out


MODULES = _modules()


def resolve(dotted: str) -> bool:
    """Does ``wdail_np.a.b.c`` name a module or an attribute of one (attributes of attributes too)?"""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def _short(token: str) -> list[str]:
    """The full names a short ``module.attr`` may stand for ([] if its first part names no module)."""
    parts = token.split(".")
    for k in (2, 1):
        head = ".".join(parts[:k])
        if head in MODULES and len(parts) > k:
            return [f"{m}.{'.'.join(parts[k:])}" for m in MODULES[head]]
    return []


FILE_TYPES = ("py", "md", "json", "npz", "csv", "png", "gif", "ipynb", "txt", "pt")
STALE = ("analysis", "runlog")
"""Short names the course once used for modules that no longer exist: a mention of one fails."""


def unknown_names(text: str) -> list[str]:
    bad = []
    for dotted in set(re.findall(r"\bwdail_np(?:\.\w+)+", text)):
        if not resolve(dotted.rstrip(".")):
            bad.append(dotted)
    imports = re.findall(r"from (wdail_np(?:\.\w+)*) import \(([^)]*)\)", text)
    imports += re.findall(r"from (wdail_np(?:\.\w+)*) import ([\w, ]+)$", text, re.M)
    for module, names in imports:
        for name in (n.split(" as ")[0].strip() for n in names.replace("\n", " ").split(",")):
            if name and not resolve(f"{module}.{name}"):
                bad.append(f"from {module} import {name}")
    variables = set(re.findall(r"^\s*(\w+)(?:\s*,\s*\w+)*\s*=[^=]", text, re.M)) | set(re.findall(r"\bfor (\w+) in", text))
    for token in set(re.findall(r"`([a-z_][\w]*(?:\.\w+)+)(?:\([^`]*\))?`", text)):
        if token.split(".")[0] in STALE:
            bad.append(token)
            continue
        if token.split(".")[0] in variables or token.rsplit(".", 1)[-1] in FILE_TYPES:
            continue  # a variable of the chapter's code, or a file name
        full = _short(token)
        if full and not any(resolve(f) for f in full):
            bad.append(token)
    commands = set(build_parser()._subparsers._group_actions[0].choices)
    for cmd in re.findall(r"python -m wdail_np (\w[\w-]*)", text):
        if cmd not in commands:
            bad.append(f"python -m wdail_np {cmd}")
    for module in re.findall(r"python -m (wdail_np\.[\w.]+)", text):
        if not resolve(module):
            bad.append(f"python -m {module}")
    for path in set(re.findall(r"\bwdail_np/[\w/]+\.(?:py|md|json|npz)\b", text)):
        if not (ROOT / path).exists():
            bad.append(path)
    return sorted(bad)


@pytest.mark.parametrize("path", TEXTS, ids=[p.name for p in TEXTS])
def test_every_wdail_np_name_in_the_course_exists(path):
    assert not unknown_names(_text(path)), f"{path.name} names what does not exist: {unknown_names(_text(path))}"


def test_the_check_catches_a_stale_name():
    assert unknown_names("see `analysis.nearest_distances` and `runlog.read_csv`") == [
        "analysis.nearest_distances", "runlog.read_csv"]
    assert unknown_names("`probes.no_such_thing`, wdail_np.io.files.nope, python -m wdail_np fly") == [
        "probes.no_such_thing", "python -m wdail_np fly", "wdail_np.io.files.nope"]
    assert unknown_names("from wdail_np.teaching.probes import auc, nearest\n") == ["from wdail_np.teaching.probes import nearest"]
    assert not unknown_names("`probes.auc`, wdail_np.io.files.read_csv, `imitation.demos.leave_out_weak`, "
                             "python -m wdail_np grade, python -m wdail_np.teaching.chapter_times")


CHAPTERS = [NOTEBOOKS / "00_notes_on_the_paper.md", *sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"))]


@pytest.mark.parametrize("path", CHAPTERS, ids=[p.name for p in CHAPTERS])
def test_no_dates_in_the_chapters(path):
    """History (what changed when) belongs in the results documentation, not in a chapter."""
    dates = re.findall(r"\b20\d\d-\d\d-\d\d\b|\buntil 20\d\d\b", _text(path))
    assert not dates, f"{path.name} holds dates: {dates}"
