"""The ranges of the command line's numbers, and the checks every layer shares.

``check_int``, ``check_float`` and ``check_seed`` refuse a value in one line that names the flag
(``--steps must be a positive integer; got 0``). The command line runs them before anything
else (``experiments.validate``); the functions behind the commands (``train_main``,
``train_ppo``, ``expert_main``, ``evaluate_main``) call the same ones, so a rule lives in one
place. The upper limits are far beyond any sensible run: they catch a typo or an unset variable
(``--eval-episodes 1000000000``) before it starts a run that would never end.
"""
from __future__ import annotations

import math

import numpy as np

MAX_SEED = 2**31 - 1
MAX_ENV_STEPS = 10**9        # a billion env steps: weeks of this package on one core
MAX_BC_UPDATES = 10**8
MAX_EPISODES = 1000          # per evaluation, per expert recording
MAX_COUNT = 10**6            # trajectories, subsample
MAX_ITERATIONS = 1000        # bench
MAX_JOBS = 256
MAX_WORKERS = 256            # rollout worker processes (--workers)
MAX_GP_LAMBDA = 1e6


def check_choice(what: str, value, valid) -> str:
    """``value`` if it is one of ``valid`` (the one list of a setting's values); else
    ``ValueError("unknown <what> <value>; valid: [...]")``."""
    if not isinstance(value, str) or value not in valid:
        raise ValueError(f"unknown {what} {value!r}; valid: {list(valid)}")
    return value


def check_int(flag: str, value, lo: int = 1, hi: int | None = None) -> int:
    """``value`` as an int from ``lo`` to ``hi``; else a ValueError naming ``flag``."""
    if isinstance(value, np.integer):
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{flag} must be a whole number; got {value!r}")
    if value < lo:
        if lo == 1:
            raise ValueError(f"{flag} must be a positive integer; got {value}")
        raise ValueError(f"{flag} must be an integer >= {lo}; got {value}")
    if hi is not None and value > hi:
        raise ValueError(f"{flag} must be at most {hi}; got {value}")
    return value


def check_seed(flag: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_SEED:
        raise ValueError(f"{flag} must be a whole number from 0 to {MAX_SEED}; got {value!r}")
    return value


def check_float(flag: str, value, lo: float = 0.0, hi: float | None = None, lo_open: bool = True) -> float:
    """A finite number in (lo, hi] (``lo_open``) or [lo, hi]; else a ValueError naming ``flag``."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value > lo if lo_open else value >= lo) and (hi is None or value <= hi)
    if not ok:
        if hi is None and lo == 0.0 and lo_open:
            raise ValueError(f"{flag} must be a positive finite number; got {value}")
        rng = f"from {lo:g} to {hi:g}" if hi is not None else f"{'>' if lo_open else '>='} {lo:g}"
        raise ValueError(f"{flag} must be a finite number {rng}; got {value}")
    return float(value)
