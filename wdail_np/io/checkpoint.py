"""The training checkpoint file: one npz (no pickles) with every array of a run's ``state_dict``,
its progress rows and its settings, written atomically and only when every number is finite, and
read back with errors that name the problem."""
from __future__ import annotations

import json

import numpy as np

from .. import __version__
from .files import read_npz, save_npz_atomic

CHECKPOINT_FORMAT = "wdail_np.checkpoint"


def _json(obj) -> str:
    return json.dumps(obj, default=lambda o: o.item() if isinstance(o, np.generic) else str(o))


def save_checkpoint(path: str, trainer, rows: list[dict], wall_seconds: float, config: dict) -> str:
    """Write ``trainer.state_dict()``, the rows so far and ``config`` atomically to ``path``;
    refuse (FloatingPointError) if any number is not finite."""
    arrays = trainer.state_dict()
    bad = [k for k, v in arrays.items() if v.dtype.kind in "fc" and not np.all(np.isfinite(v))]
    if bad:
        raise FloatingPointError(f"non-finite values in {', '.join(bad[:4])} at iteration {trainer.iterations_done}; "
                                 "not writing a checkpoint")
    meta = {"format": CHECKPOINT_FORMAT, "version": __version__, "iteration": trainer.iterations_done,
            "env_steps": trainer.env_steps, "wall_seconds": float(wall_seconds), "config": config}
    arrays["checkpoint/meta"] = np.array(_json(meta))
    arrays["checkpoint/rows"] = np.array(_json(rows))
    save_npz_atomic(path, arrays)
    return path


def load_checkpoint(path: str) -> tuple[dict, dict, list[dict]]:
    """(arrays, meta, rows) of a checkpoint, with errors that name the problem: the file (no
    FIFO, folder or device; an npz without pickles), its meta (format, iteration, env_steps,
    wall_seconds, config), its rows (one JSON object with ``env_steps`` per iteration done) and
    its numbers (all finite: a checkpoint with a NaN or inf is never written, so one that holds
    any is damaged). ``restore`` then checks the arrays against the trainer they are loaded into."""
    state = read_npz(path, "checkpoint")
    try:
        meta = json.loads(str(state["checkpoint/meta"]))
        rows = json.loads(str(state["checkpoint/rows"]))
        if not isinstance(meta, dict):
            raise ValueError("its meta is not a JSON object")
        if meta.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"format {meta.get('format')!r}")
    except (KeyError, ValueError, AttributeError) as e:
        raise ValueError(f"checkpoint {path!r} is not a wdail_np training checkpoint ({e})") from None
    problem = _meta_problem(meta) or _rows_problem(rows, meta["iteration"])
    if problem:
        raise ValueError(f"checkpoint {path!r} is damaged ({problem}); start the run again")
    bad = [k for k, v in state.items() if v.dtype.kind in "fc" and not np.all(np.isfinite(v))]
    if bad:
        raise ValueError(f"checkpoint {path!r} holds NaN or inf values ({', '.join(bad[:3])}); checkpoints are "
                         "never written so: the file is damaged, start the run again")
    return state, meta, rows


def _whole(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _meta_problem(meta: dict) -> str | None:
    if not _whole(meta.get("iteration")):
        return f"iteration {meta.get('iteration')!r} is not a whole number"
    if not _whole(meta.get("env_steps")):
        return f"env_steps {meta.get('env_steps')!r} is not a whole number"
    w = meta.get("wall_seconds")
    if isinstance(w, bool) or not isinstance(w, (int, float)) or not np.isfinite(w) or w < 0:
        return f"wall_seconds {w!r} is not a time"
    if not isinstance(meta.get("config"), dict):
        return "its config is not a JSON object"
    return None


def _rows_problem(rows, iterations: int) -> str | None:
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        return "its progress rows are not a list of JSON objects"
    if len(rows) != iterations:
        return f"{len(rows)} progress rows for {iterations} iterations"
    for i, r in enumerate(rows):
        v = r.get("env_steps")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            return f"progress row {i + 1} has no env_steps"
    return None
