"""What wraps the PPO training loops of the experts (true reward) and of the imitation runs
(WDAIL, GAIL): one checkpoint mechanism, one way to stop.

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

import os
import signal
import threading
import time
from typing import Callable

import numpy as np

from ..io.checkpoint import save_checkpoint
from .workers import WorkerError

WALL_CLOCK_COLUMNS = ("wall_seconds", "steps_per_second")
"""Columns of a progress row that depend on the machine's speed; every other column is a
function of the command and the seed alone."""


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C / SIGTERM stopped a run; ``str(e)`` says what was saved and the command that resumes.
    ``signum`` is the signal (the CLI exits with 128 + signum)."""

    def __init__(self, message: str, signum: int = signal.SIGINT):
        super().__init__(message)
        self.signum = int(signum)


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


class Hooks:
    """What wraps a run from outside, called by ``train``: ``started(run)`` once the run is built
    (a resumed run's checkpoint is loaded into it here), ``iteration(run, row)`` after each
    iteration (progress.csv, policy.npz, checkpoints, Ctrl-C: ``Checkpoints``).
    ``Hooks(started=f, iteration=g)`` calls the functions given; the others do nothing."""

    def __init__(self, started=None, iteration=None):
        if started is not None:
            self.started = started
        if iteration is not None:
            self.iteration = iteration

    def started(self, run) -> None:
        pass

    def iteration(self, run, row: dict) -> None:
        pass


class Checkpoints(Hooks):
    """The hooks that wrap a run from outside (``started(run)``, ``iteration(run, row)``); ``wrap(loop)`` runs the loop with Ctrl-C / SIGTERM caught.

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
        def last(good: bool = False) -> str:  # good: after a divergence, the checkpoint before it
            if self.last is None:
                return "no checkpoint was written"
            if good:
                return f"the last good checkpoint (iteration {self.last}) is kept in {self.path}"
            return f"the last checkpoint (iteration {self.last}) is {self.path}"

        try:
            with self.stop:
                return loop()
        except TrainingInterrupted:
            raise
        except FloatingPointError as e:
            if self.run is None:
                raise
            raise FloatingPointError(f"{e}; {last(good=True)}") from None
        except WorkerError as e:  # a rollout worker died: the run stops, the checkpoint resumes
            if self.run is None:
                raise
            raise WorkerError(f"{e}; the run stops: {last()}; resume with: {self.resume_command}") from None
        except KeyboardInterrupt:
            done = self.run.iterations_done if self.run is not None else 0
            raise TrainingInterrupted(f"stopped at once ({done} of {self.iterations} iterations done); {last()}; "
                                      f"resume with: {self.resume_command}") from None
