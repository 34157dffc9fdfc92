"""``python -m wdail_np train``: one run of WDAIL, GAIL or BC, with its output folder.

DIR receives ``config.json`` (at the start), ``progress.csv`` (a row per iteration, rewritten
atomically as the run goes), ``policy.npz`` (at every evaluation and at the end),
``summary.json`` (at the end) and, for WDAIL and GAIL, ``checkpoint.npz``. ``config.json`` holds the
run's settings and where it came from, without machine paths: ``demos`` (the demo file relative to
the repository, or its name alone when outside it), ``demos_sha256`` and ``code_commit``
(``experiments.provenance``).

Reliability rules:

- **validate, then touch DIR.** ``imitation.wdail.train`` builds the run (env, demo file, every
  setting) first; only then (its ``started`` hook, ``rl.training.Checkpoints``) is DIR checked and written. A folder that already holds a run is refused unless
  ``overwrite=True`` (its files are removed only once the new run's inputs have passed) or the
  run is continued with ``resume.resume_run``.
- **checkpoints.** ``checkpoint.npz`` is written atomically (temporary file, then rename) at
  iteration 0, every ``checkpoint_every`` iterations, on Ctrl-C and at the end. It holds the
  whole run's state (``AdversarialImitation.state_dict``: networks, optimisers, normalisers,
  Generators, simulator and env RNG states, the episode in progress, the expert pairs) and the
  progress rows so far. ``resume.resume_run`` (``train --resume DIR``) continues from it with
  ``config.json``'s settings and gives, on the same machine, bit for bit the parameters, ``progress.csv`` (apart from
  the wall-clock columns) and ``policy.npz`` of an uninterrupted run. A checkpoint with a
  non-finite number is never written.
- **Ctrl-C** (SIGINT, and SIGTERM) during training finishes the current iteration, saves a
  checkpoint and raises ``TrainingInterrupted``, whose message is the command that resumes; a
  second Ctrl-C stops at once (the last checkpoint stays valid).
- **divergence**: a non-finite loss, gradient or parameter stops the run with a
  ``FloatingPointError`` naming the critic, policy or value net and the iteration; the last
  good checkpoint is kept.
- BC has no checkpoints (a run takes about a minute); ``--resume`` on an unfinished BC run starts
  it again from the start with its saved settings, which gives the same result.
"""
from __future__ import annotations

import dataclasses
import os
import shlex
import time
from contextlib import ExitStack
from types import SimpleNamespace

import numpy as np

from ..imitation.bc import BCConfig, train_bc
from ..imitation.demos import LEAVE_OUT_WEAK, leave_out_weak, load_demos, shipped_demos_path, with_random_return
from ..imitation.rewards import SHAPES
from ..imitation.config import ALGOS, check_leave_out_weak, default_subsample, imitation_ppo, ImitationConfig
from ..imitation.wdail import train
from ..imitation.demos import demos_from_state
from ..rl.envs import env_dims, make_env
from ..rl.evaluation import EVAL_SEED_OFFSET, evaluate_policy, normalized_score
from ..io.files import fmt_line, write_csv, write_json
from ..io.files import not_an_option, remove_stale_temporaries
from ..io.limits import check_choice
from ..rl.training import Checkpoints, TrainingInterrupted, restore, rounded_steps_note
from ..io.checkpoint import save_checkpoint
from ..rl.config import PPOConfig
from .overrides import HomeworkFunctionError, homework_suspects, homework_used, log_homework
from .provenance import run_origin
from .run_files import (BEST_POLICY, CHECKPOINT, demo_summary, describe_existing, is_new_best, log_demo_notes,
                        progress_line, resume_command, RUN_FILES, write_summary)
from .runfolder import existing_run, new_run
from .validate import check_train

DEFAULT_CHECKPOINT_EVERY = 10
# ---------------------------------------------------------------------------------------------
# WDAIL / GAIL
# ---------------------------------------------------------------------------------------------
def train_adversarial(cfg: ImitationConfig, out: str, overwrite: bool = False, log=print,
                      checkpoint_every: int = DEFAULT_CHECKPOINT_EVERY, resume: tuple | None = None,
                      overrides: dict | None = None, command: str = "train") -> dict:
    """WDAIL or GAIL into ``out``; returns the summary dict. ``resume`` = ``load_checkpoint(...)``
    continues that run (``resume.resume_run`` checks it first). ``overrides``: see ``overrides.HOMEWORK_FUNCTIONS``.
    ``command`` ('train', 'demo') is recorded in config.json (``runfolder.new_run``'s rule for
    replacing a run). The folder is held (``runfolder``) until the run ends."""
    with ExitStack() as hold:
        return _train_adversarial(cfg, out, overwrite, log, checkpoint_every, resume, overrides, command, hold)


def _train_adversarial(cfg, out, overwrite, log, checkpoint_every, resume, overrides, command, hold) -> dict:
    homework = homework_used(overrides, cfg.algo, cfg.critic_loss, cfg.gp_lambda)
    if int(checkpoint_every) < 0:
        raise ValueError(f"--checkpoint-every must be >= 0 (0: only at the start, on Ctrl-C and at the end); "
                         f"got {checkpoint_every}")
    checkpoint_every = int(checkpoint_every)
    config = cfg.to_dict()  # the settings as config.json and the checkpoints record them
    ckpt = os.path.join(out, CHECKPOINT)
    if resume is None:
        rows, wall0, demos = [], 0.0, None

        def started(run):  # the run is built (env, demos, every setting checked): only now is DIR touched
            origin = run_origin(cfg.demos, cfg.env_id)
            config["demos"] = origin.pop("demos")
            setup = hold.enter_context(new_run(out, RUN_FILES, describe_existing, overwrite, command, log))
            steps_used = cfg.iterations * cfg.ppo.rollout_steps  # whole iterations: said once, both recorded
            write_json(setup.path("config.json"),
                       {"command": command, "homework": homework, **config, "steps_used": steps_used,
                        "num_expert_pairs": len(run.demos), **origin, "checkpoint_every": checkpoint_every})
            log(f"{cfg.algo} on {cfg.env_id}: shape {cfg.reward_shape} of the {cfg.reward_input} D, {cfg.num_trajs} "
                f"trajectories ({len(run.demos)} pairs, {_every(cfg.subsample)}), {cfg.steps} steps, {cfg.num_envs} "
                f"rollout stream{'s' if cfg.num_envs != 1 else ''} -> {out}")
            log(f"every setting: {os.path.join(out, 'config.json')}")
            log_demo_notes(run.demos, log)
            if rounded_steps_note(cfg.steps, cfg.ppo.rollout_steps, cfg.iterations):
                log(rounded_steps_note(cfg.steps, cfg.ppo.rollout_steps, cfg.iterations))
            save_checkpoint(setup.path(CHECKPOINT), run, rows, 0.0, config)
            setup.commit()
            log_homework(homework, log)
    else:  # cfg comes from config.json: its demos is the recorded name already
        state, meta, rows = resume
        hold.enter_context(existing_run(out, RUN_FILES, log))
        try:
            demos = _restored_demos(state, cfg, ckpt)
        except (KeyError, TypeError, IndexError) as e:
            raise ValueError(f"checkpoint {ckpt!r} does not fit this run ({type(e).__name__}: {e})") from None
        wall0 = float(meta["wall_seconds"])

        def started(run):
            restore(run, resume, ckpt)
            remove_stale_temporaries(out, log)
            write_csv(os.path.join(out, "progress.csv"), rows)  # drop rows written after the checkpoint
            log(f"resuming {cfg.algo} on {cfg.env_id} in {out} from iteration {run.iterations_done}/{cfg.iterations} "
                f"({run.env_steps} env steps); every setting: {os.path.join(out, 'config.json')}")
            log_homework(homework, log)

    def on_row(row):  # progress.csv after every iteration, policy.npz (and policy_best.npz) after evaluations
        write_csv(os.path.join(out, "progress.csv"), rows)
        if np.isfinite(row["eval_return"]):
            policy = hooks.run.agent.policy
            policy.save(os.path.join(out, "policy.npz"), env_id=cfg.env_id, algo=cfg.algo)
            if is_new_best(rows):
                policy.save(os.path.join(out, BEST_POLICY), env_id=cfg.env_id, algo=cfg.algo,
                            env_steps=int(row["env_steps"]))

    hooks = Checkpoints(ckpt, config, cfg.iterations, checkpoint_every, resume_command(out), rows, wall0,
                        on_started=started, on_row=on_row,
                        line=lambda row: progress_line(row, cfg.iterations * cfg.ppo.rollout_steps), log=log)
    try:
        run = hooks.wrap(lambda: train(cfg, demos, overrides, hooks))
    except HomeworkFunctionError as e:  # a student's function raised or hung: the checkpoint is between iterations
        again = f"{resume_command(out)}" + (f" --homework {shlex.quote(not_an_option(e.workspace))}" if e.workspace else "")
        raise HomeworkFunctionError(f"{e}; the run stops, its last checkpoint is kept in "
                                    f"{ckpt}: fix the function, then resume with: {again}",
                                    e.name, e.workspace) from None
    except (KeyError, ValueError, TypeError) as e:
        if resume is not None and hooks.run is None:  # the recorded settings no longer build a run
            raise ValueError(f"--resume {out!r}: the run config.json describes cannot be rebuilt "
                             f"({type(e).__name__}: {e}); start it again with --overwrite") from None
        if not homework or hooks.run is None:
            raise
        raise homework_suspects(e, homework, f"the last checkpoint is kept in {ckpt}") from None
    except (FloatingPointError, IndexError, AttributeError) as e:
        if not homework or hooks.run is None:
            raise
        raise homework_suspects(e, homework, f"the last checkpoint is kept in {ckpt}") from None
    return write_summary(out, rows, cfg.algo, cfg.env_id, cfg.reward_shape, cfg.num_trajs, cfg.seed,
                   {"homework": homework, **{f"time_{k}": v for k, v in run.timing.items()}, "subsample": cfg.subsample,
                    "fixed_horizon": cfg.fixed_horizon, "critic_loss": cfg.critic_loss,
                    "reward_input": cfg.reward_input, **demo_summary(run.demos)}, log)


def _restored_demos(state: dict, cfg: ImitationConfig, path: str):
    """The expert pairs a checkpoint stores, checked against the run's env (their widths) first."""
    d = demos_from_state(state)
    env = make_env(cfg.env_id)
    od, ad = env_dims(env)
    env.close()
    m = d.obs.shape[0] if d.obs.ndim == 2 else -1
    if (d.obs.ndim, d.actions.shape, d.traj_ids.shape) != (2, (m, ad), (m,)) or d.obs.shape[1] != od or m < 1:
        raise ValueError(f"checkpoint {path!r} does not fit this run (its expert pairs have shapes {d.obs.shape}, "
                         f"{d.actions.shape}; {cfg.env_id} has obs_dim={od}, act_dim={ad})")
    return d


# ---------------------------------------------------------------------------------------------
# BC
# ---------------------------------------------------------------------------------------------
def train_behavioral_cloning(env_id: str, num_trajs: int, subsample: int, seed: int, out: str, demos: str | None = None,
                             cfg: BCConfig | None = None, eval_episodes: int = ImitationConfig.eval_episodes,
                             eval_every: int | None = None, overwrite: bool = False, log=print,
                             overrides: dict | None = None, leave_out: float = LEAVE_OUT_WEAK) -> dict:
    """BC into ``out`` (``env_steps`` counts evaluation steps only: BC never trains on the env).
    ``overrides``: see ``overrides.HOMEWORK_FUNCTIONS``; ``leave_out``: ``ImitationConfig.leave_out_weak``.
    The folder is held (``runfolder``) until the run ends."""
    with ExitStack() as hold:
        return _train_behavioral_cloning(env_id, num_trajs, subsample, seed, out, demos, cfg, eval_episodes,
                                         eval_every, overwrite, log, overrides, leave_out, hold)


def _train_behavioral_cloning(env_id, num_trajs, subsample, seed, out, demos, cfg, eval_episodes, eval_every,
                              overwrite, log, overrides, leave_out, hold) -> dict:
    homework = homework_used(overrides, "bc")
    cfg = cfg or BCConfig()
    check_leave_out_weak(leave_out)
    rng = np.random.default_rng(seed)
    path = demos or shipped_demos_path(env_id)
    d = leave_out_weak(with_random_return(load_demos(path, num_trajs, subsample, rng, env_id=env_id), env_id),
                       leave_out)  # before DIR is touched
    origin = run_origin(path, env_id)
    setup = hold.enter_context(new_run(out, RUN_FILES, describe_existing, overwrite, "train", log))
    write_json(setup.path("config.json"), {"command": "train", "homework": homework, "algo": "bc", "env_id": env_id,
                                                  "num_trajs": num_trajs, "subsample": subsample, "seed": seed,
                                                  "leave_out_weak": leave_out,
                                                  **origin, "bc": cfg.to_dict(), "num_expert_pairs": len(d),
                                                  "eval_episodes": eval_episodes})
    setup.commit()
    t0 = time.time()
    eval_every = eval_every or max(cfg.updates // 4, 1)

    def on_log(u, policy):
        row = {"env_steps": 0, "wall_seconds": time.time() - t0, "steps_per_second": 0.0}
        if u % eval_every == 0 or u == cfg.updates:
            ev = evaluate_policy(env_id, policy, eval_episodes, seed=seed + EVAL_SEED_OFFSET)
            row.update(eval_return=ev["mean_return"],
                       normalized_score=normalized_score(ev["mean_return"], d.random_return, d.expert_return)
                       if d.random_return is not None else float("nan"))
        log(fmt_line({"updates": u, "eval": row.get("eval_return", float("nan")),
                      "score": row.get("normalized_score", float("nan"))}))
        return row

    log(f"bc on {env_id}: {num_trajs} trajectories ({len(d)} pairs), {cfg.updates} updates -> {out}")
    log_demo_notes(d, log)
    try:
        with np.errstate(all="ignore"):  # a non-finite loss is reported by train_bc in one line
            policy, rows = train_bc(d, cfg, rng, on_log, overrides)
    except (FloatingPointError, ValueError, TypeError, IndexError, KeyError, AttributeError) as e:
        if not homework:
            raise
        raise homework_suspects(e, homework) from None
    except KeyboardInterrupt:
        raise TrainingInterrupted(f"interrupted; bc keeps no checkpoint (a run is short): start it again, with "
                                  f"the same settings and the same result, with: {resume_command(out)}") from None
    ev = evaluate_policy(env_id, policy, eval_episodes, seed=seed + EVAL_SEED_OFFSET)  # the kept (best-val) policy
    final = {"updates": cfg.updates, "env_steps": 0, "wall_seconds": time.time() - t0, "steps_per_second": 0.0,
             "eval_return": ev["mean_return"], "train_loss": float("nan"), "val_loss": float("nan"),
             "normalized_score": normalized_score(ev["mean_return"], d.random_return, d.expert_return)
             if d.random_return is not None else float("nan")}
    rows.append(final)
    write_csv(os.path.join(out, "progress.csv"), rows)
    policy.save(os.path.join(out, "policy.npz"), env_id=env_id, algo="bc")
    return write_summary(out, rows, "bc", env_id, None, num_trajs, seed,
                   {"homework": homework, "subsample": subsample, "updates": cfg.updates, **demo_summary(d)}, log)


# ---------------------------------------------------------------------------------------------
# entry points
# ---------------------------------------------------------------------------------------------
def _every(k: int) -> str:
    """'every pair', 'every 2nd pair', 'every 20th pair'."""
    if k == 1:
        return "every pair"
    suffix = "th" if 11 <= k % 100 <= 13 else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"every {k}{suffix} pair"


def train_main(algo: str, env_id: str, out: str, reward_shape: str = "exp", num_trajs: int = 4,
               subsample: int | None = None, steps: int | None = None, seed: int = 0, demos: str | None = None,
               overwrite: bool = False, log=print, checkpoint_every: int | None = None,
               lr: float | None = None, overrides: dict | None = None, command: str = "train", **kw) -> dict:
    """What ``python -m wdail_np train`` runs; checks the arguments first with the command line's own
    checks (``experiments.validate``, with the flags' names; ``reward_shape`` is read by wdail only). ``overrides`` ({name: function}, e.g. a student's homework) replace the
    package's functions (``overrides.HOMEWORK_FUNCTIONS``); ``command`` is recorded (``demo`` passes 'demo').

    ``checkpoint_every``: None for the default (``DEFAULT_CHECKPOINT_EVERY``; BC, which writes no
    checkpoint, refuses any other). ``lr``: the policy's learning rate (PPO's Adam, or BC's); ``obs_norm``: ``config.OBS_NORMS``
    (wdail, gail); other keywords go to
    ``ImitationConfig`` (e.g. ``critic_lr``, ``eval_episodes``, ``ppo=PPOConfig(...)``)."""
    check_choice("algo", algo, ALGOS)
    check_choice("reward shape", reward_shape, SHAPES)
    check_train(SimpleNamespace(  # the command line's checks (experiments.validate), with the flags' names
        algo=algo, env=env_id, out=out, resume=None, demos=demos, reward_shape=None, steps=steps,
        num_trajs=num_trajs, subsample=subsample, seed=seed, checkpoint_every=checkpoint_every, lr=lr,
        **{k: kw.get(k) for k in ("critic_loss", "reward_input", "eval_every", "eval_episodes", "critic_lr",
                                  "gp_lambda", "critic_epochs", "leave_out_weak", "num_envs", "workers")}))
    subsample = default_subsample(env_id) if subsample is None else subsample
    if algo == "bc":
        eval_episodes = kw.pop("eval_episodes", None)
        eval_episodes = ImitationConfig.eval_episodes if eval_episodes is None else eval_episodes
        leave_out = kw.pop("leave_out_weak", None)
        leave_out = LEAVE_OUT_WEAK if leave_out is None else leave_out
        other = sorted(k for k, v in {**kw, "checkpoint_every": checkpoint_every}.items() if v is not None and v is not False)
        if other:  # refused rather than silently ignored
            raise ValueError(f"bc has no {', '.join('--' + k.replace('_', '-') for k in other)}: "
                             "those settings belong to wdail and gail")
        cfg = BCConfig(**({"updates": steps} if steps is not None else {}), **({"lr": lr} if lr is not None else {}))
        return train_behavioral_cloning(env_id, num_trajs, subsample, seed, out, demos, cfg, eval_episodes,
                                        overwrite=overwrite, log=log, overrides=overrides, leave_out=leave_out)
    if kw.get("obs_norm") is None:
        kw.pop("obs_norm", None)
    if lr is not None:
        ppo = kw.pop("ppo", None) or imitation_ppo()
        ppo = PPOConfig(**ppo) if isinstance(ppo, dict) else ppo
        kw["ppo"] = dataclasses.replace(ppo, lr=lr)
    cfg = ImitationConfig(algo=algo, env_id=env_id, reward_shape=reward_shape, num_trajs=num_trajs,
                          subsample=subsample, steps=steps if steps is not None else 1_000_000, seed=seed, demos=demos,
                          **kw)
    every = DEFAULT_CHECKPOINT_EVERY if checkpoint_every is None else checkpoint_every
    return train_adversarial(cfg, out, overwrite=overwrite, log=log, checkpoint_every=every,
                             overrides=overrides, command=command)
