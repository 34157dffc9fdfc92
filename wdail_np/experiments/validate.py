"""The command line's flags, checked before anything on disk is touched.

``validate_args(args)`` runs first for every command (``cli.main``): every path flag by
``paths.check_paths`` (its text, length, kind, existence and writability), then each flag's type,
range and finiteness, env ids, reward shapes and settings that belong to another algorithm.
A refusal is a ValueError whose message is one line that names the flag and says what to do;
the CLI prints it as ``error: ...`` and exits with code 2. The same functions check the Python
API's arguments (``train_main``, ``sweep_main``, ``evaluate_main``), so a rule lives in one place.

What needs a file's content is checked next to the format's reader: demo files in
``imitation.demos.load_demos``, policies in ``rl.policy.policy_from_arrays``, checkpoints in
``io.checkpoint.load_checkpoint`` / ``restore``, records in ``io.files.read_json`` / ``read_csv``;
run folders (locks, another run inside, all-or-nothing replacement) in ``experiments.runfolder``.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import fields, is_dataclass, MISSING

from ..imitation.bc import BCConfig
from ..imitation.demos import shipped_demos_path
from ..imitation.rewards import SHAPES
from ..imitation.config import ALGOS, check_leave_out_weak, ImitationConfig
from ..rl.envs import check_env_id
from .provenance import check_report_target
from .paths import check_path_arg, check_paths, FIGURE_SUFFIXES, IN_FILE, OUT_FILE, OUT_FOLDER  # noqa: F401
from ..io.limits import (check_choice, check_float, check_int, check_seed, MAX_BC_UPDATES, MAX_COUNT, MAX_ENV_STEPS, MAX_EPISODES,
                         MAX_GP_LAMBDA, MAX_ITERATIONS, MAX_JOBS, MAX_WORKERS)

def check_path(flag: str, value, what: str = "a file", suffixes: tuple = (), folder_ok: bool = False) -> str:
    """A path flag naming a file to write (``folder_ok``: a file or folder to read): ``paths.check_path_arg``."""
    return check_path_arg(flag, value, IN_FILE if folder_ok else OUT_FILE, what, suffixes)


def check_out_folder(flag: str, value) -> str:
    """An output folder: ``paths.check_path_arg`` with the role ``OUT_FOLDER``."""
    return check_path_arg(flag, value, OUT_FOLDER, "the output folder")


def check_env(flag: str, env_id) -> str:
    if env_id is not None:
        if env_id.strip() == "":
            raise ValueError(f"{flag} is empty ({env_id!r}): name a gymnasium id, e.g. Hopper-v5")
        check_env_id(env_id)
    return env_id


def check_unique(flag: str, values) -> list:
    seen = set()
    for v in values:
        if v in seen:
            raise ValueError(f"{flag} lists {v} twice: each value once")
        seen.add(v)
    return values


# ---------------------------------------------------------------------------------------------
# per command (argparse's namespace; dest names)
# ---------------------------------------------------------------------------------------------
def check_train(a) -> None:
    """``train``'s flags (argparse's names; ``train_main`` passes its arguments under them too)."""
    for flag, v in (("--out", a.out), ("--resume", a.resume)):
        if v is not None and v.strip() == "":
            raise ValueError(f"{flag} is empty ({v!r}; an unset shell variable?): name the run's folder")
    if a.resume is None:
        check_out_folder("--out", a.out)
    check_env("--env", a.env)
    if a.demos is not None and a.demos.strip() == "":
        raise ValueError(f"--demos is empty ({a.demos!r}): name a demo file, or leave --demos out to use the "
                         "file shipped for --env")
    if a.reward_shape is not None:
        check_choice("reward shape", a.reward_shape, SHAPES)
    if a.algo in ("gail", "bc"):
        other = [f for f, v in (("--reward-shape", a.reward_shape), ("--critic-loss", a.critic_loss),
                                ("--reward-input", getattr(a, "reward_input", None))) if v is not None]
        if other and a.algo == "gail":
            raise ValueError(f"gail has no {', '.join(other)}: its reward is -log(1 - D) of its discriminator; "
                             "those settings belong to wdail")
        if "--reward-shape" in other:
            raise ValueError("bc has no --reward-shape: that setting belongs to wdail")
    if a.steps is not None:
        check_int("--steps", a.steps, 1, MAX_BC_UPDATES if a.algo == "bc" else MAX_ENV_STEPS)
    for flag, v, hi in (("--num-trajs", a.num_trajs, MAX_COUNT), ("--subsample", a.subsample, MAX_COUNT),
                        ("--eval-every", a.eval_every, MAX_ENV_STEPS), ("--eval-episodes", a.eval_episodes, MAX_EPISODES)):
        if v is not None:
            check_int(flag, v, 1, hi)
    if a.seed is not None:
        check_seed("--seed", a.seed)
    if a.checkpoint_every is not None and not (isinstance(a.checkpoint_every, int) and a.checkpoint_every >= 0):
        raise ValueError(f"--checkpoint-every must be >= 0 (0: only at the start, on Ctrl-C and at the end); "
                         f"got {a.checkpoint_every}")
    for flag, v in (("--lr", a.lr), ("--critic-lr", a.critic_lr)):
        if v is not None:
            check_float(flag, v)
    if a.gp_lambda is not None:
        check_float("--gp-lambda", a.gp_lambda, 0.0, MAX_GP_LAMBDA, lo_open=False)
    if getattr(a, "critic_epochs", None) is not None:
        check_int("--critic-epochs", a.critic_epochs, 0, MAX_COUNT)
    if getattr(a, "leave_out_weak", None) is not None:
        check_leave_out_weak(a.leave_out_weak, "--leave-out-weak")
    if getattr(a, "num_envs", None) is not None:
        check_int("--num-envs", a.num_envs, 1, MAX_COUNT)
    check_workers(a)


def check_workers(a) -> None:
    """--workers, where the command has it: a whole number from 1 to ``MAX_WORKERS``."""
    if getattr(a, "workers", None) is not None:
        check_int("--workers", a.workers, 1, MAX_WORKERS)


def _evaluate(a) -> None:
    check_int("--episodes", a.episodes, 1, MAX_EPISODES)
    check_seed("--seed", a.seed)
    check_env("--env", a.env)
    if a.gif is not None:
        parent = os.path.dirname(os.path.abspath(a.gif))
        if not os.path.isdir(parent):
            raise ValueError(f"--gif {a.gif!r}: the folder {parent!r} does not exist")


def _demo(a) -> None:
    check_int("--steps", a.steps, 1, MAX_ENV_STEPS)
    check_seed("--seed", a.seed)
    check_workers(a)


def _bench(a) -> None:
    check_env("--env", a.env)
    check_int("--iterations", a.iterations, 1, MAX_ITERATIONS)
    check_workers(a)


def _sweep(a) -> None:
    if a.summarize and not os.path.isdir(a.out):
        raise ValueError(f"sweep --out {a.out!r}: no such folder (nothing to summarise)")
    check_grid(a.envs, a.algos, a.shapes, a.num_trajs, a.seeds, a.steps, a.subsample, a.jobs,
               getattr(a, "critic_epochs", None))
    check_workers(a)
    if getattr(a, "num_envs", None) is not None:
        check_int("--num-envs", a.num_envs, 1, MAX_COUNT)


def check_grid(envs, algos, shapes, num_trajs, seeds, steps, subsample, jobs, critic_epochs=None) -> None:
    """A sweep's grid, before any run starts: every env known and with shipped demonstrations
    (sweep passes no --demos), every algo and shape known, numbers in range, no value twice."""
    bad = [a for a in algos if a not in ALGOS]
    if bad:
        raise ValueError(f"--algos: unknown algo(s) {bad}; valid: {list(ALGOS)}")
    bad = [s for s in shapes if s not in SHAPES]
    if bad:
        raise ValueError(f"--shapes: unknown reward shape(s) {bad}; valid: {list(SHAPES)}")
    for flag, values in (("--envs", envs), ("--algos", algos), ("--shapes", shapes), ("--num-trajs", num_trajs),
                         ("--seeds", seeds)):
        check_unique(flag, values)
    for env in envs:
        if env.strip() == "":
            raise ValueError("--envs lists an empty env id")
        check_env("--envs", env)
        shipped_demos_path(env)
    for n in num_trajs:
        check_int("--num-trajs", n, 1, MAX_COUNT)
    for s in seeds:
        check_seed("--seeds", s)
    check_int("--steps", steps, 1, MAX_ENV_STEPS)
    if subsample is not None:
        check_int("--subsample", subsample, 1, MAX_COUNT)
    if critic_epochs is not None:
        check_int("--critic-epochs", critic_epochs, 0, MAX_COUNT)
    check_int("--jobs", jobs, 1, MAX_JOBS)


def _expert(a) -> None:
    check_env("--env", a.env)
    if a.steps is not None:
        check_int("--steps", a.steps, 1, MAX_ENV_STEPS)
    check_seed("--seed", a.seed)
    check_int("--episodes", a.episodes, 1, MAX_EPISODES)


def _gradcheck(a) -> None:
    check_seed("--seed", a.seed)


CHECKS = {"train": check_train, "evaluate": _evaluate, "demo": _demo, "bench": _bench, "sweep": _sweep,
          "expert": _expert, "gradcheck": _gradcheck}


def report_targets(a) -> None:
    """``report``, ``benchmark``, ``horizons``: no path they are given lies inside an installed package
    (``provenance.check_report_target``)."""
    for dest, flag in (("figures", "--figures"), ("claims", "--claims"), ("readme", "--readme"), ("out", "--out")):
        value = getattr(a, dest, None)
        for v in (value if isinstance(value, list) else [value]):
            if isinstance(v, str) and v.strip():
                check_report_target(v, a.command, flag)


def validate_args(args) -> None:
    """Check the parsed flags of ``args.command`` (ValueError: one line naming the flag)."""
    if getattr(args, "command", None) in ("report", "benchmark", "horizons"):
        report_targets(args)  # the first thing to say of a path inside an installed package
    check_paths(args)  # every path flag: its text, length, kind, existence and writability
    check = CHECKS.get(getattr(args, "command", None))
    if check is not None:
        check(args)


# ---------------------------------------------------------------------------------------------
# a run's record (config.json), before a resume reads it
# ---------------------------------------------------------------------------------------------
def _kind_ok(default, annotation: str, v) -> str | None:
    """None if ``v`` has the JSON type a setting with this default and annotation takes, else
    what it should be."""
    if v is None and "None" in annotation:
        return None
    if isinstance(default, bool) or annotation.startswith("bool"):
        return None if isinstance(v, bool) else "true or false"
    if isinstance(default, int) or annotation.startswith("int"):
        return None if isinstance(v, int) and not isinstance(v, bool) else "a whole number"
    if isinstance(default, float) or annotation.startswith("float"):
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        return None if ok else "a finite number"
    if isinstance(default, str) or annotation.startswith("str"):
        return None if isinstance(v, str) else "a string"
    if isinstance(default, (tuple, list)):
        ok = isinstance(v, list) and all(isinstance(h, int) and not isinstance(h, bool) and 1 <= h <= MAX_COUNT
                                         for h in v)
        return None if ok else "a list of layer widths"
    return None


def check_settings(cls, record, where: str, path: str) -> None:
    """Every field of dataclass ``cls`` present in ``record`` has its type (nested dataclasses,
    e.g. ``ppo``, recursively); fields absent take their default (or ``LEGACY``) later."""
    if not isinstance(record, dict):
        raise ValueError(f"{path!r}: {where.rstrip('.') or 'the record'} is not a JSON object; restore the file or "
                         "start the run again with --overwrite")
    for f in fields(cls):
        if f.name not in record:
            continue
        default = f.default if f.default is not MISSING else (
            f.default_factory() if f.default_factory is not MISSING else None)
        v = record[f.name]
        if is_dataclass(default):
            check_settings(type(default), v, f"{where}{f.name}.", path)
            continue
        want = _kind_ok(default, str(f.type), v)
        if want:
            raise edited(path, f"{where}{f.name} must be {want}; got {json_repr(v)}")


def edited(path: str, what: str) -> ValueError:
    """The refusal of a run record that was edited by hand: the file, what is wrong, what to do."""
    return ValueError(f"{path!r}: {what} (the file was edited): restore it, or start the run again with --overwrite")


def json_repr(v) -> str:
    s = json.dumps(v)
    return s if len(s) <= 60 else s[:57] + "..."


def check_run_record(saved: dict, path: str) -> None:
    """A run's config.json as ``--resume`` reads it: a known algo and env, each setting of the
    type it takes (``check_settings``), and BC's own block."""
    algo = saved.get("algo")
    if algo not in ALGOS:
        raise edited(path, f"algo must be one of {list(ALGOS)}; got {json_repr(algo)}")
    if not isinstance(saved.get("env_id"), str):
        raise ValueError(f"{path!r}: env_id must be a gymnasium id; got {json_repr(saved.get('env_id'))}")
    try:
        check_env("--env", saved["env_id"])
    except ValueError as e:
        raise ValueError(f"{path!r}: {e}") from None
    every = saved.get("checkpoint_every", 0)
    if isinstance(every, bool) or not isinstance(every, int) or every < 0:
        raise ValueError(f"{path!r}: checkpoint_every must be a whole number >= 0; got {json_repr(every)} (the file "
                         "was edited): restore it, or pass --checkpoint-every N")
    if "seed" in saved:  # of the right type but out of range (-1) would reach the Generator unnamed
        try:
            check_seed("seed", saved["seed"])
        except ValueError as e:
            raise edited(path, str(e)) from None
    if algo == "bc":
        for k in ("num_trajs", "subsample", "seed", "bc"):
            if k not in saved:
                raise edited(path, f"a bc run's record needs {k!r}")
        check_settings(ImitationConfig, {k: saved[k] for k in ("num_trajs", "subsample", "seed", "eval_episodes",
                                                               "leave_out_weak") if k in saved}, "", path)
        check_settings(BCConfig, saved["bc"], "bc.", path)
        missing = [f.name for f in fields(BCConfig) if f.name not in saved["bc"]]
        if missing:  # every bc record names all of them; resuming with defaults would be another run
            raise edited(path, f"a bc run's record needs {', '.join('bc.' + m for m in missing)}")
        # of the right type but out of range (subsample 0, lr 0, val_fraction 1e300) would reach
        # the demos or BCConfig unnamed
        try:
            for k in ("num_trajs", "subsample", "eval_episodes"):
                if k in saved:
                    check_int(k, saved[k])
            if "leave_out_weak" in saved:
                check_leave_out_weak(saved["leave_out_weak"])
            BCConfig(**saved["bc"])
        except (TypeError, ValueError) as e:
            raise edited(path, str(e)) from None
    else:
        check_settings(ImitationConfig, saved, "", path)
