"""``python -m wdail_np train --resume DIR``: continue a run from its folder.

``resume_run`` reads ``config.json`` (checked field by field, ``validate.check_run_record``),
refuses settings passed again that contradict it (``saved_setting`` reads a CLI option off a saved
record; ``sweep`` uses it too) and homework functions other than the run's, then continues a WDAIL
or GAIL run from ``checkpoint.npz`` (bit for bit the uninterrupted run) or runs BC again from the
start with its saved settings (it keeps no checkpoint).
"""
from __future__ import annotations

import dataclasses
import os

from ..imitation.bc import BCConfig
from ..imitation.config import ImitationConfig
from ..io.files import read_json
from ..io.checkpoint import load_checkpoint
from .provenance import file_sha256, recorded_demo_file
from .records import config_from_record, LEGACY, legacy_streams, recorded_obs_norm
from .runfolder import existing_run, RunExistsError
from .overrides import homework_used
from .run_files import CHECKPOINT, RUN_FILES
from .train import (DEFAULT_CHECKPOINT_EVERY, train_adversarial,
                    train_behavioral_cloning)
from .validate import check_run_record


def _saved_demo_file(out: str, saved: dict, given: str | None) -> str | None:
    """The demo file to read again for the run saved in ``out`` (BC restarts from it): ``given``
    (--demos, checked against the record by ``resume_run``), else the file the record names."""
    if given is not None:
        return given
    if "demos_sha256" not in saved:  # written before the sha256 was recorded: an absolute path
        return saved.get("demos_file") if saved.get("demos") else None
    if not isinstance(saved.get("demos"), str) or not isinstance(saved["demos_sha256"], str):
        raise ValueError(f"--resume {out!r}: config.json's 'demos' and 'demos_sha256' must be text (the file was "
                         "edited); restore them, or pass --demos FILE with the file the run used")
    path = recorded_demo_file(saved["demos"], saved["demos_sha256"])
    if path is None:
        raise FileNotFoundError(f"--resume {out!r}: the run's demo file {saved['demos']!r} (sha256 "
                                f"{saved['demos_sha256'][:12]}…) is not at hand: it lies outside the repository or "
                                "has changed since; pass --demos FILE with the file the run used")
    return path


# CLI option -> how to read it from a saved config.json (None: the run did not record it)
def saved_setting(saved: dict, option: str):
    bc = saved.get("algo") == "bc"
    ppo, bcc = saved.get("ppo") or {}, saved.get("bc") or {}

    def get(k):  # a field added since the run was saved has its default
        if bc:
            return saved.get(k, _CONFIG_DEFAULTS[k]) if k == "eval_episodes" else None
        return saved.get(k, _CONFIG_DEFAULTS.get(k))

    return {"algo": saved.get("algo"), "env": saved.get("env_id"), "reward_shape": get("reward_shape"),
            "num_trajs": saved.get("num_trajs"), "subsample": saved.get("subsample"), "seed": saved.get("seed"),
            "steps": bcc.get("updates") if bc else saved.get("steps"),
            "demos": saved.get("demos_sha256", saved.get("demos_file")), "eval_every": get("eval_every"), "eval_episodes": get("eval_episodes"),
            "fixed_horizon": get("fixed_horizon"), "critic_lr": get("critic_lr"), "critic_loss": get("critic_loss"),
            "reward_input": None if bc else saved.get("reward_input", LEGACY["reward_input"]),
            "gp_lambda": get("gp_lambda"), "critic_epochs": get("critic_epochs"),
            "leave_out_weak": saved.get("leave_out_weak", LEGACY["leave_out_weak"]),
            "obs_norm": None if bc else recorded_obs_norm(saved),
            "lr": bcc.get("lr") if bc else ppo.get("lr"), "workers": get("workers"),
            "num_envs": None if bc else saved.get("num_envs", legacy_streams(saved))}.get(option)


_CONFIG_DEFAULTS = {f.name: f.default for f in dataclasses.fields(ImitationConfig)
                    if f.default is not dataclasses.MISSING}


def resume_run(out: str, log=print, checkpoint_every: int | None = None, overrides: dict | None = None,
               **given) -> dict:
    """``train --resume DIR``: continue the run in ``out`` from ``out/checkpoint.npz`` with the
    settings of ``out/config.json``. ``given`` holds settings the user passed as well (CLI
    names, e.g. ``steps=...``); any that contradicts the saved run is refused. Only
    ``checkpoint_every`` may change (it does not affect the results). The folder is held (its
    lock, ``runfolder.existing_run``) from the first check to the end of the run; config.json
    (``validate.check_run_record``) and the checkpoint (``load_checkpoint``, ``restore``) are
    checked before anything is written."""
    if not os.path.isdir(out):
        raise FileNotFoundError(f"--resume {out!r}: no such folder")
    with existing_run(out, RUN_FILES, log):
        return _resume_run(out, log, checkpoint_every, overrides, given)


def _resume_run(out: str, log, checkpoint_every, overrides, given: dict) -> dict:
    cfg_path = os.path.join(out, "config.json")
    if not os.path.lexists(cfg_path):
        raise FileNotFoundError(f"--resume {out!r}: the folder holds no run (no config.json)")
    saved = read_json(cfg_path, "config.json")
    check_run_record(saved, cfg_path)
    _check_given(out, saved, given)
    _check_homework(out, saved, overrides)
    if os.path.exists(os.path.join(out, "summary.json")):
        raise RunExistsError(f"the run in {out!r} is already finished (summary.json); nothing to resume")
    if saved.get("algo") == "bc":
        bc = dict(saved["bc"])
        bc["hidden"] = tuple(bc["hidden"])
        log(f"bc keeps no checkpoint: running {out!r} again from the start with its saved settings")
        demos = _saved_demo_file(out, saved, given.get("demos"))
        return train_behavioral_cloning(saved["env_id"], saved["num_trajs"], saved["subsample"], saved["seed"], out,
                                        demos, BCConfig(**bc), eval_episodes=saved.get("eval_episodes", _CONFIG_DEFAULTS["eval_episodes"]),
                                        overwrite=True, log=log, overrides=overrides,
                                        leave_out=saved_setting(saved, "leave_out_weak"))
    ckpt_path = os.path.join(out, CHECKPOINT)
    if not os.path.exists(ckpt_path):
        raise FileNotFoundError(f"--resume {out!r}: there is no {CHECKPOINT} to resume from (the run was made "
                                "before checkpoints existed, or was stopped before its first one); start it again "
                                "with --overwrite")
    state, meta, rows = load_checkpoint(ckpt_path)
    try:
        cfg = config_from_record(saved)
        # through config_from_record too, so a field added since the checkpoint matches
        ckpt_cfg = config_from_record(dict(meta.get("config") or {}))
    except (TypeError, ValueError) as e:
        raise ValueError(f"--resume {out!r}: config.json or {CHECKPOINT} does not describe a WDAIL/GAIL run "
                         f"({e})") from None
    if {**cfg.to_dict(), "workers": 1} != {**ckpt_cfg.to_dict(), "workers": 1}:
        raise ValueError(f"--resume {out!r}: {CHECKPOINT} and config.json belong to different runs")
    if given.get("workers") is not None:  # execution only: the same numbers with any number of workers
        cfg = dataclasses.replace(cfg, workers=int(given["workers"]))
    every = saved.get("checkpoint_every", DEFAULT_CHECKPOINT_EVERY) if checkpoint_every is None else checkpoint_every
    return train_adversarial(cfg, out, log=log, checkpoint_every=every, resume=(state, meta, rows),
                             overrides=overrides)


def _check_given(out: str, saved: dict, given: dict) -> None:
    """Refuse settings passed with --resume that contradict the saved run."""
    clashes = []
    for option, value in given.items():
        if value is None:
            continue
        have = saved_setting(saved, option)
        if option == "demos" and "demos_sha256" in saved:  # the same file: the same bytes
            if not (os.path.isfile(value) and file_sha256(value) == have):
                clashes.append(f"--demos {value} (the run used {saved['demos']}, sha256 {have[:12]}…)")
            continue
        if option == "demos":  # recorded before the sha256 was: by its absolute path
            value = os.path.abspath(value)
        if (option == "fixed_horizon" and not value) or option == "workers":  # workers: execution only
            continue
        if have != value:
            clashes.append(f"--{option.replace('_', '-')} {value} (the run has {have})")
    if clashes:
        raise ValueError(f"--resume {out!r}: these settings contradict the saved run: {'; '.join(clashes)}; "
                         "drop them to continue the run as it was, or start a new run with another --out")


def _check_homework(out: str, saved: dict, overrides: dict | None) -> None:
    """The resume uses the homework functions the run used, no more, no fewer."""
    had = saved.get("homework", [])
    if not (isinstance(had, list) and all(isinstance(name, str) for name in had)):
        raise ValueError(f"--resume {out!r}: config.json's homework is {had!r}, not a list of function names")
    now = homework_used(overrides, saved.get("algo"), saved.get("critic_loss", "wd"), saved.get("gp_lambda", 10.0))
    if had != now:
        raise ValueError(f"--resume {out!r}: the run used the homework functions {', '.join(had) or 'none'}, "
                         f"this resume {', '.join(now) or 'none'}; pass --homework with the workspace the run used")
