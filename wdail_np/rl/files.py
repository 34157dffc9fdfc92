"""Small helpers shared by the training commands: CSV progress files, JSON, RNG state, timing, and
paths as records name them (``portable_path``)."""
from __future__ import annotations

import csv
import io
import json
import math
import os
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


def read_csv(path: str) -> list[dict]:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return [{k: _parse(v) for k, v in r.items()} for r in rows]


def _fmt(v):
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return v


def _parse(v: str):
    if v == "":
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
