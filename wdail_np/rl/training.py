"""The one PPO training loop, shared by the experts (true reward) and the imitation runs (WDAIL,
GAIL), and its one checkpoint mechanism.

A *run* is an object with ``iterations_done``, ``env_steps``, and ``state_dict() -> {name: array}``
/ ``load_state_dict(state)``: everything the next iteration reads (networks, optimisers,
normalisers, the Generators, the rollout streams with the simulator state and the episodes in
progress), so that a resumed run continues exactly (bit for bit on the same machine).

The loop itself belongs to the algorithm (``imitation.wdail.train``, ``env_reward.train_ppo``);
``Checkpoints`` is the hooks it calls: wall-clock columns, the caller's per-row hook
(progress.csv, policy.npz), a checkpoint every ``checkpoint_every`` iterations and at the end, and
Ctrl-C / SIGTERM, which finish the current iteration, save a checkpoint and raise
``TrainingInterrupted`` (a second Ctrl-C stops at once; the last checkpoint stays valid). A
checkpoint with a non-finite number is never written. Checkpoints are one npz (no pickles),
written atomically (temporary file, then rename).
"""
from __future__ import annotations

import json
import os
import signal
import threading
import time
from typing import Callable

import numpy as np

from .. import __version__
from .policy import read_npz, save_npz_atomic
from .workers import WorkerError

CHECKPOINT_FORMAT = "wdail_np.checkpoint"
WALL_CLOCK_COLUMNS = ("wall_seconds", "steps_per_second")
"""Columns of a progress row that depend on the machine's speed; every other column is a
function of the command and the seed alone."""


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C / SIGTERM stopped a run; ``str(e)`` says what was saved and the command that resumes.
    ``signum`` is the signal (the CLI exits with 128 + signum)."""

    def __init__(self, message: str, signum: int = signal.SIGINT):
        super().__init__(message)
        self.signum = int(signum)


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


def rounded_steps_note(steps: int, rollout_steps: int, iterations: int) -> str | None:
    """The line said once when ``--steps`` is not a whole number of rollouts: a run does
    ``iterations = max(steps // rollout_steps, 1)`` whole iterations (the records keep both numbers)."""
    used = iterations * rollout_steps
    if used == steps:
        return None
    return (f"note: --steps {steps} is not a multiple of the rollout length {rollout_steps}: the run does "
            f"{iterations} iteration{'s' if iterations != 1 else ''} = {used} env steps")


VARIABLE_SHAPE = ("trainer/recent", "demos/")
"""State arrays whose shape depends on the run (the last returns kept, the expert pairs picked)."""


def restore(trainer, loaded: tuple, path: str) -> None:
    """Load ``loaded`` (``load_checkpoint(path)``) into ``trainer``, a fresh run built from the
    run's settings: every array the trainer has must be in the checkpoint with its dtype kind and
    shape (``best/…`` those of the policy) and values that its dtype holds (no float64 beyond
    float32's range, which would load as inf), and the restored trainer must be at the checkpoint's
    iteration. Any mismatch is a ValueError naming the file and the array."""
    state, meta, _ = loaded
    ref = trainer.state_dict()
    for k, v in state.items():
        if k.startswith("best/") and k[5:] in ref:
            ref.setdefault(k, ref[k[5:]])
    for k, want in ref.items():
        if k not in state:
            raise ValueError(f"checkpoint {path!r} does not fit this run ({k!r} is missing)")
        got = state[k]
        if got.dtype.kind != want.dtype.kind and not {got.dtype.kind, want.dtype.kind} <= {"i", "u"}:
            raise ValueError(f"checkpoint {path!r} does not fit this run ({k!r} holds {got.dtype}, "
                             f"expected {want.dtype})")
        if got.shape != want.shape and not k.startswith(VARIABLE_SHAPE):
            raise ValueError(f"checkpoint {path!r} does not fit this run ({k!r} has shape {got.shape}, "
                             f"expected {want.shape})")
        if (want.dtype.kind == "f" and got.dtype.kind == "f" and got.size
                and float(np.max(np.abs(got))) > float(np.finfo(want.dtype).max)):
            raise ValueError(f"checkpoint {path!r} does not fit this run ({k!r} holds values beyond the range of "
                             f"{want.dtype}, e.g. {float(got.flat[np.argmax(np.abs(got))]):.3g}); the file is "
                             "damaged, start the run again")
    try:
        trainer.load_state_dict(state)
    except (KeyError, ValueError, TypeError, IndexError, AttributeError) as e:
        raise ValueError(f"checkpoint {path!r} does not fit this run ({type(e).__name__}: {e})") from None
    if trainer.iterations_done != meta["iteration"]:
        raise ValueError(f"checkpoint {path!r} is damaged (its state is at iteration {trainer.iterations_done}, "
                         f"its record at {meta['iteration']}); start the run again")


class StopOnSignal:
    """While active (main thread only): the first SIGINT or SIGTERM asks the loop to stop after
    the current iteration; a second SIGINT raises KeyboardInterrupt at once."""

    def __init__(self):
        self.signum = None
        self._old = {}

    def _handler(self, signum, frame):
        if self.signum is not None:
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            return
        self.signum = signum
        try:  # os.write is safe inside a signal handler (print is not)
            os.write(2, b"\nstopping: finishing the current iteration, then saving a checkpoint "
                        b"(Ctrl-C again to stop at once)\n")
        except OSError:
            pass

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                if signal.getsignal(s) is signal.SIG_IGN:  # e.g. a background job of a script: keep ignoring
                    continue
                try:
                    self._old[s] = signal.signal(s, self._handler)
                except (ValueError, OSError):
                    pass
        return self

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)
        return False


class Checkpoints:
    """The hooks that wrap a run from outside (``imitation.wdail.Hooks``' interface: ``started(run)``,
    ``iteration(run, row)``); ``wrap(loop)`` runs the loop with Ctrl-C / SIGTERM caught.

    ``started`` calls ``on_started(run)`` (the caller sets up the run folder, or restores a
    checkpoint into the run). ``iteration`` adds the wall-clock columns, appends the row to ``rows``,
    calls ``on_row(row)`` (progress.csv, policy.npz), saves the run to ``path`` (with ``config``;
    None: never) every ``checkpoint_every`` iterations (0: never on the way), at the end
    (``iterations``) and on a stop signal, and logs ``line(row)``. The first Ctrl-C or SIGTERM
    finishes the current iteration, saves and raises ``TrainingInterrupted``; a second Ctrl-C stops
    at once (the last checkpoint stays valid). ``resume_command`` is what the messages tell the user
    to run. None of it changes a number of the run."""

    def __init__(self, path: str | None, config: dict, iterations: int, checkpoint_every: int,
                 resume_command: str, rows: list[dict] | None = None, wall0: float = 0.0,
                 on_started: Callable | None = None, on_row: Callable[[dict], None] = lambda row: None,
                 line: Callable[[dict], str] = str, log=print):
        self.path, self.config, self.iterations = path, config, int(iterations)
        self.checkpoint_every, self.resume_command = int(checkpoint_every), resume_command
        self.rows = [] if rows is None else rows
        self.wall0, self.on_started, self.on_row, self.line, self.log = wall0, on_started, on_row, line, log
        self.run, self.last = None, None  # the run once built; the iteration of the last checkpoint
        self.stop = StopOnSignal()

    def started(self, run) -> None:
        self.run = run
        if self.on_started is not None:
            self.on_started(run)
        self.last = run.iterations_done
        self.t0 = time.time() - self.wall0

    def save(self, row: dict) -> None:
        if self.path is not None:
            save_checkpoint(self.path, self.run, self.rows, row["wall_seconds"], self.config)
            self.last = self.run.iterations_done

    def iteration(self, run, row: dict) -> None:
        row["wall_seconds"] = time.time() - self.t0
        row["steps_per_second"] = row["env_steps"] / max(row["wall_seconds"], 1e-9)
        self.rows.append(row)
        self.on_row(row)
        it, stop = run.iterations_done, self.stop
        done = it >= self.iterations
        if done or stop.signum is not None or (self.checkpoint_every and it % self.checkpoint_every == 0):
            self.save(row)
        self.log(self.line(row))
        if stop.signum is not None and not done:
            if self.last != it:  # the signal came after the checkpoint decision (e.g. during log)
                self.save(row)
            raise TrainingInterrupted(f"interrupted after iteration {it}/{self.iterations} ({run.env_steps} env "
                                      f"steps); checkpoint saved to {self.path}; resume with: {self.resume_command}",
                                      stop.signum)

    def wrap(self, loop: Callable[[], object]):
        """``loop()`` (e.g. ``lambda: train(cfg, hooks=self)``) with the stop signals caught; a
        non-finite number, a lost rollout worker or a second Ctrl-C becomes one message naming the
        last checkpoint and the command that resumes."""
        def kept() -> str:
            if self.last is None:
                return "no checkpoint was written"
            return f"the last good checkpoint (iteration {self.last}) is kept in {self.path}"

        try:
            with self.stop:
                return loop()
        except TrainingInterrupted:
            raise
        except FloatingPointError as e:
            if self.run is None:
                raise
            raise FloatingPointError(f"{e}; {kept()}") from None
        except WorkerError as e:  # a rollout worker died: the run stops, the checkpoint resumes
            if self.run is None:
                raise
            raise WorkerError(f"{e}; the run stops: the last checkpoint (iteration {self.last}) is {self.path}; "
                              f"resume with: {self.resume_command}") from None
        except KeyboardInterrupt:
            done = self.run.iterations_done if self.run is not None else 0
            where = (f"the last checkpoint (iteration {self.last}) is {self.path}" if self.last is not None
                     else "no checkpoint was written")
            raise TrainingInterrupted(f"stopped at once ({done} of {self.iterations} iterations done); {where}; "
                                      f"resume with: {self.resume_command}") from None
