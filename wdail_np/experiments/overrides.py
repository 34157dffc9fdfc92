"""What a run takes in place of the package's functions (``overrides``: name -> function, e.g. a
student's homework through ``train --homework DIR``) and which of them a run of each algorithm
calls: what ``config.json`` and ``summary.json`` list under "homework"."""
from __future__ import annotations

import os
import signal
import threading
from contextlib import contextmanager

from ..imitation.bc import OVERRIDABLE as BC_FUNCTIONS
from ..imitation.critic import OVERRIDABLE as CRITIC_FUNCTIONS
from ..rl.ppo import OVERRIDABLE as PPO_FUNCTIONS

HOMEWORK_FUNCTIONS = PPO_FUNCTIONS + CRITIC_FUNCTIONS + BC_FUNCTIONS
"""The functions a run can be given in place of the package's (``overrides``: name -> function, e.g.
a student's homework through ``train --homework DIR``); passed down explicitly to PPO, the critic
and BC, which look them up by name."""


def homework_used(overrides: dict | None, algo: str, critic_loss: str = "wd", gp_lambda: float = 10.0) -> list[str]:
    """The names of ``overrides`` that a run of ``algo`` calls, sorted: what config.json and
    summary.json list under "homework". The double backprop (``input_gradient``,
    ``input_gradient_backward``, ``gradient_penalty``) is used only when there is a penalty, and
    not at all next to a replaced ``wgan_gp_loss``, which brings its own; a replaced
    ``wgan_gp_loss`` implements Eq. 11 (means for its sums), so it refuses ``critic_loss='tanh_wd'``."""
    overrides = overrides or {}
    unknown = sorted(set(overrides) - set(HOMEWORK_FUNCTIONS))
    if unknown:
        raise ValueError(f"no run can take {', '.join(unknown)} in place of the package's; "
                         f"known: {', '.join(HOMEWORK_FUNCTIONS)}")
    if algo == "bc":
        return sorted(set(BC_FUNCTIONS) & set(overrides))
    used = set(PPO_FUNCTIONS)
    if algo == "wdail" and "wgan_gp_loss" in overrides:
        if critic_loss != "wd":
            raise ValueError(f"the homework's wgan_gp_loss implements the paper's Eq. 11 (critic loss 'wd'), not "
                             f"{critic_loss!r}: drop --critic-loss {critic_loss} or the workspace's wgan_gp_loss")
        used.add("wgan_gp_loss")
    elif gp_lambda > 0:
        used |= set(CRITIC_FUNCTIONS) - {"wgan_gp_loss"}
    return sorted(used & set(overrides))


def homework_suspects(e: BaseException, homework: list[str], kept: str = "") -> Exception:
    """What to raise for ``e``, raised by the package's code in a run that used the ``homework``
    functions: the same message, and which of them may have returned what the package cannot
    use (each passed its grade, on inputs smaller than a run's). A FloatingPointError (a run
    diverging) stays one; anything else becomes a HomeworkFunctionError. ``kept``: what of the
    run is kept."""
    text = str(e).splitlines()[0] if str(e).strip() else type(e).__name__
    message = (f"{type(e).__name__}: {text}, in a run with the homework functions {', '.join(homework)}: one of them "
               "may return something the package cannot use (a wrong shape, NaN) on inputs larger than the grading's"
               + (f"; {kept}" if kept else ""))
    if isinstance(e, FloatingPointError):
        return FloatingPointError(message)
    return HomeworkFunctionError(message, ", ".join(homework))


def log_homework(homework: list[str], log) -> None:
    if homework:
        log(f"homework: {', '.join(homework)} from the workspace, in place of the package's")


class HomeworkFunctionError(RuntimeError):
    """A function given in place of the package's raised, or overran its time limit, in a run.
    ``name`` is the function, ``workspace`` where it came from (None: not from a workspace)."""

    def __init__(self, message: str, name: str, workspace: str | None = None):
        super().__init__(message)
        self.name, self.workspace = name, workspace


class TimeLimitExceeded(BaseException):
    """Raised in the main thread when a ``time_limit`` runs out: a BaseException, so that a
    student's ``except Exception`` does not swallow it (and it is raised again every second
    until the limited code returns, in case a bare ``except`` does)."""


@contextmanager
def time_limit(seconds: float | None):
    """Raise ``TimeLimitExceeded`` in the block after ``seconds`` (SIGALRM, so only in the main
    thread of a POSIX process; elsewhere, inside another limit, or with ``seconds`` None, the
    block runs unlimited). Yields a dict whose "expired" says whether the limit ran out."""
    state = {"expired": False}
    usable = (seconds is not None and hasattr(signal, "setitimer")
              and threading.current_thread() is threading.main_thread()
              and signal.getitimer(signal.ITIMER_REAL)[0] == 0)
    if not usable:
        yield state
        return

    def expire(signum, frame):
        state["expired"] = True
        raise TimeLimitExceeded()

    old = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, max(float(seconds), 1e-3), 1.0)
    try:
        yield state
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


class StudentExit(BaseException):
    """Raised in place of ``os._exit`` by ``exit_raises``, so that the student's line is known."""

    def __init__(self, code=0):
        super().__init__(code)
        self.code = code


@contextmanager
def exit_raises():
    """``os._exit`` raises ``StudentExit`` in the block instead of ending the process."""
    real = os._exit

    def student_exit(code=0):
        raise StudentExit(code)

    os._exit = student_exit
    try:
        yield
    finally:
        os._exit = real


def guarded(overrides: dict | None, seconds: float | None, files: dict | None = None,
            workspace: str | None = None) -> dict | None:
    """``overrides`` with each function wrapped: a call that raises, or that takes more than
    ``seconds`` (``time_limit``), ends the run with a ``HomeworkFunctionError`` naming the
    function (and ``files[name]``, the file it came from). A run's checkpoint is written only
    between iterations, so the last one stays as it was."""
    if not overrides:
        return overrides
    files = files or {}

    def wrap(name, fn):
        where = f" ({files[name]})" if name in files else ""

        def call(*args, **kwargs):
            try:
                with time_limit(seconds) as limit, exit_raises():
                    out = fn(*args, **kwargs)
                if limit["expired"]:  # the student's code swallowed the exception
                    raise TimeLimitExceeded()
                return out
            except TimeLimitExceeded:
                raise HomeworkFunctionError(f"homework function {name}{where} did not return within {seconds:g} s "
                                            "during training: does it loop forever?", name, workspace) from None
            except (KeyboardInterrupt, HomeworkFunctionError):
                raise
            except BaseException as e:  # sys.exit, os._exit or any exception in the student's code
                if isinstance(e, (SystemExit, StudentExit)):
                    what = f"called {'sys.exit' if isinstance(e, SystemExit) else 'os._exit'}({e.code!r})"
                else:
                    text = str(e).splitlines()[0] if str(e).strip() else ""
                    what = f"raised {type(e).__name__}" + (f": {text}" if text else "")
                raise HomeworkFunctionError(f"homework function {name}{where} {what} during training", name,
                                            workspace) from None
        call.__wrapped__ = fn
        call.__name__ = getattr(fn, "__name__", name)
        return call
    return {name: wrap(name, fn) for name, fn in overrides.items()}
