"""Expert training: PPO on the true reward, then deterministic demonstrations.

``python -m wdail_np expert --env ENV --steps N --seed S --out FILE.npz [--episodes 50]``

- trains PPO (settings: ``EXPERT_PRESETS[env]``, else the authors' defaults), printing a line
  per iteration (env steps, return, steps/s) and evaluating the deterministic policy every
  ``eval_every`` steps; the best evaluated policy is kept;
- writes the learning curve to ``FILE_curve.csv``;
- measures the best policy over 100 deterministic episodes (return min / median / max, failure
  rate: fell, or below 0.9 x the median), ships the first ``--episodes`` of them whose return is
  at least 0.9 x the mean of the kept ones (``consistent_episodes``; the rule, the number
  rejected and their returns go into the file's ``meta["quality"]``), records as many
  uniform-random episodes, and writes the demo file (format in ``wdail_np.demos``);
- ``--from-policy FILE`` skips training and records from an expert already made (a demo file's,
  whose training record is kept, or a ``policy.npz``).

Long runs are resumable: a checkpoint ``FILE.ckpt.npz`` is written atomically every 20
iterations, at the end and on Ctrl-C (the training loop and checkpoint of ``rl.training``, as
for the imitation runs); running the same command again continues from it exactly (the
simulator state included), and a finished ``FILE.npz`` is not retrained.
"""
from __future__ import annotations

import json
import os
import shlex

import numpy as np

from .. import __version__
from ..rl.env_reward import train_ppo
from ..rl.envs import make_env
from ..rl.evaluation import random_returns, run_episodes
from ..io.files import portable_path, write_csv
from ..io.limits import check_int, check_seed, MAX_EPISODES
from ..rl.policy import policy_from_arrays
from ..io.files import read_npz
from ..rl.config import PPOConfig
from ..imitation.demo_file import save_demos

# rl-baselines3-zoo's tuned PPO settings for the MuJoCo tasks (256-256 ReLU, fan-in init,
# log-std −2, 512-step rollouts, observation and reward normalisation, constant lr).
_ZOO = dict(hidden=(256, 256), activation="relu", init="uniform", log_std_init=-2.0, rollout_steps=512,
            norm_reward=True, anneal_lr=False, clip_value_loss=False, norm_adv="minibatch")
# The authors' PPO (64-64 tanh, 2048-step rollouts, annealed lr) plus reward normalisation, as
# CleanRL's ppo_continuous_action. On Hopper the zoo settings stood still at return ~1000 for
# 250k steps in our first run (seed 0), so Hopper uses this one.
_AUTHORS_NORM = dict(norm_reward=True)
EXPERT_PRESETS: dict[str, dict] = {
    "InvertedPendulum-v5": dict(),
    "Hopper-v5": dict(_AUTHORS_NORM),
    "Walker2d-v5": dict(_AUTHORS_NORM),
    "HalfCheetah-v5": dict(_ZOO, minibatch_size=64, epochs=20, lr=2.0633e-05, ent_coef=0.000401762, clip=0.1,
                           gamma=0.98, gae_lambda=0.92, max_grad_norm=0.8, vf_coef=0.58096),
}


# The demonstrations are recorded on an env seeded with seed + RECORD_SEED_OFFSET (and the
# random-policy baseline on seed + RECORD_SEED_OFFSET + 1); meta["record_seed"] stores it.
RECORD_SEED_OFFSET = 20_000


def expert_config(env_id: str, **overrides) -> PPOConfig:
    return PPOConfig(**{**EXPERT_PRESETS.get(env_id, {}), **overrides})


QUALITY_FRAC = 0.9       # every shipped episode's return is at least this share of the shipped mean
CHECK_EPISODES = 100     # the expert's quality (min / median / max, failure rate) is measured over this many


def consistent_episodes(returns: np.ndarray, frac: float = QUALITY_FRAC) -> np.ndarray:
    """Mask of the episodes kept: those with return ≥ frac × the mean return of the kept ones,
    iterated from 'all' to a fixed point (each pass drops episodes below the bar, which raises
    the mean; it stops when nothing changes). An episode of a HalfCheetah expert that flipped
    onto its back or of a Walker2d expert that fell is dropped (the results book's "The shipped
    experts")."""
    r = np.asarray(returns, dtype=np.float64)
    keep = np.ones(r.size, dtype=bool)
    while True:
        new = r >= frac * r[keep].mean()
        if (new == keep).all():
            return keep
        keep = new


def expert_quality(returns: np.ndarray, fell: np.ndarray, frac: float = QUALITY_FRAC) -> dict:
    """Min / median / max of the returns and the failure rate: the share of episodes that ended
    by termination (the robot fell) or scored below frac × the median."""
    r = np.asarray(returns, dtype=np.float64)
    failed = np.asarray(fell, dtype=bool) | (r < frac * np.median(r))
    return {"episodes_checked": int(r.size), "return_min": float(r.min()), "return_median": float(np.median(r)),
            "return_max": float(r.max()), "failure_rate": float(failed.mean()), "terminated_early": int(np.sum(fell))}


def record_consistent(env_id: str, policy, episodes: int, seed: int, check: int = CHECK_EPISODES,
                      frac: float = QUALITY_FRAC, log=print):
    """Record deterministic expert episodes on an env seeded ``seed``: at least ``check`` of
    them (more, ``check`` at a time, up to 10x, until ``episodes`` pass ``consistent_episodes``);
    returns (the first ``episodes`` consistent trajectories, quality dict). The quality dict
    holds ``expert_quality`` of the first ``check`` episodes, the rule, how many episodes
    before the last one shipped were rejected, and their returns."""
    env = make_env(env_id, seed=seed)
    trajs: list[dict] = []
    try:
        while True:
            trajs += run_episodes(env, policy, max(check, episodes) if not trajs else check, deterministic=True,
                                  record=True)[2]
            rets = np.array([float(t["rewards"].sum()) for t in trajs])
            kept = np.flatnonzero(consistent_episodes(rets, frac))
            if kept.size >= episodes or len(trajs) >= 10 * max(check, episodes):
                break
    finally:
        env.close()
    if kept.size < episodes:
        raise ValueError(f"only {kept.size} of {len(trajs)} expert episodes reach {frac} x the mean return of the "
                         f"consistent ones; the expert is too uneven to ship {episodes} episodes")
    shipped = kept[:episodes]
    fell = np.array([bool(t["terminated"][-1]) for t in trajs[:check]])
    rejected = [i for i in range(int(shipped[-1]) + 1) if i not in set(shipped.tolist())]
    q = expert_quality(rets[:check], fell, frac)
    q.update({"rule": f"ship the first {episodes} recorded episodes whose return is at least {frac} x the mean "
                      "return of the episodes kept (iterated to a fixed point over all recorded episodes)",
              "episodes_recorded": len(trajs), "rejected": len(rejected),
              "rejected_returns": [float(rets[i]) for i in rejected], "shipped_episodes": shipped.tolist()})
    log(f"expert over {q['episodes_checked']} episodes: return min {q['return_min']:.1f} / median "
        f"{q['return_median']:.1f} / max {q['return_max']:.1f}, failure rate {100 * q['failure_rate']:.0f} % "
        f"({q['terminated_early']} fell); shipping {episodes} episodes, {len(rejected)} rejected "
        f"({', '.join(f'{r:.0f}' for r in q['rejected_returns']) or 'none'})")
    return [trajs[i] for i in shipped], q


def expert_main(env_id: str, steps: int | None, seed: int, out: str, episodes: int = 50, log=print,
                from_policy: str | None = None, **overrides) -> int:
    """``python -m wdail_np expert``: train (or, with ``from_policy``, take) an expert, then record
    its consistent demonstrations (``record_consistent``) and as many random episodes into ``out``.

    ``from_policy`` (a demo file, whose stored expert and training record are kept, or a
    ``policy.npz``) skips training: how the shipped files were re-recorded. It may name ``out``
    itself (the file is read whole before it is replaced, atomically)."""
    check_int("--episodes", episodes, 1, MAX_EPISODES)
    check_seed("--seed", seed)
    in_place = from_policy is not None and os.path.abspath(from_policy) == os.path.abspath(out)
    if os.path.lexists(out) and not in_place:
        if from_policy is not None:
            raise ValueError(f"--out {out!r} already exists; choose another file (or the --from-policy file itself)")
        _check_existing(out, env_id, steps, seed)
        log(f"{out} exists: expert already trained (delete it to retrain)")
        return 0
    base = out[:-4] if out.endswith(".npz") else out
    for p in (base + ".ckpt.npz", base + "_curve.csv"):  # what the run writes besides --out
        if os.path.isdir(p) or (os.path.lexists(p) and not os.path.isfile(p)):
            raise ValueError(f"--out {out!r}: {p!r} (where the run writes its checkpoint or learning curve) is not a "
                             "file: move it away or choose another --out")
    if from_policy is None and steps is None:
        raise ValueError("expert needs --steps (PPO environment steps), or --from-policy FILE to skip training")
    command = (f"python -m wdail_np expert --env {shlex.quote(env_id)}" + (f" --steps {steps}" if steps else "") +
               f" --seed {seed} --out {shlex.quote(portable_path(out))} --episodes {episodes}")
    if from_policy is None:
        policy, meta = _train_expert(env_id, steps, seed, out, episodes, command, log, **overrides)
    else:
        policy, meta = _expert_from(from_policy, env_id, seed)
        meta["recorded_with"] = command + f" --from-policy {shlex.quote(portable_path(from_policy))}"
    trajs, quality = record_consistent(env_id, policy, episodes, meta["record_seed"], log=log)
    rand = random_returns(env_id, episodes, meta["record_seed"] + 1)
    meta.update({"episodes": episodes, "quality": quality})
    pol_arrays = policy.state_dict()
    pol_arrays["meta"] = np.array(json.dumps(policy.metadata(env_id)))
    save_demos(out, trajs, rand, meta, pol_arrays)
    rets = np.array([t["rewards"].sum() for t in trajs])
    log(f"wrote {out}: expert {rets.mean():.1f} ± {rets.std():.1f} over {episodes} episodes (min {rets.min():.1f}; "
        f"random {np.mean(rand):.1f} ± {np.std(rand):.1f})")
    return 0


def _check_existing(out: str, env_id: str, steps, seed: int) -> None:
    """An existing ``--out`` counts as 'already trained' only if it is a demo file this command
    made (same env, steps and seed); anything else is refused and left as it is."""
    try:
        meta = json.loads(str(read_npz(out, "--out file")["meta"]))
        if not isinstance(meta, dict) or meta.get("format") != "wdail_np.demos":
            raise ValueError
    except (KeyError, ValueError):
        raise ValueError(f"--out {out!r} exists and is not a demo file (it is left as it is): choose another "
                         "--out") from None
    diffs = [f"--{k.replace('_id', '')}: {meta.get(k)} in the file, {v} here"
             for k, v in (("env_id", env_id), ("steps", steps), ("seed", seed))
             if v is not None and meta.get(k) is not None and meta.get(k) != v]
    if diffs:
        raise ValueError(f"--out {out!r} holds demonstrations made with other settings ({', '.join(diffs)}): choose "
                         "another --out, or delete it to train this expert")


def _train_expert(env_id, steps, seed, out, episodes, command, log, **overrides):
    """PPO on the true reward (resumable through ``<out>.ckpt.npz``); the best evaluated policy and
    the demo file's meta."""
    cfg = expert_config(env_id, **overrides)
    base = out[:-4] if out.endswith(".npz") else out
    ckpt = base + ".ckpt.npz"
    agent, best, rows, info = train_ppo(env_id, steps, seed, cfg, ckpt_path=ckpt, log=log, resume_command=command)
    write_csv(base + "_curve.csv", rows)
    if best is not None:
        agent.policy.load_state_dict(best)
    if os.path.exists(ckpt):
        os.remove(ckpt)
    log(f"training {info['wall_seconds']:.0f} s, {rows[-1]['steps_per_second']:.0f} steps/s")
    meta = {"format": "wdail_np.demos", "version": __version__, "env_id": env_id,
            "obs_dim": agent.policy.obs_dim, "act_dim": agent.policy.act_dim, "seed": seed, "steps": steps,
            "steps_used": info["iterations"] * cfg.rollout_steps,
            "record_seed": seed + RECORD_SEED_OFFSET, "ppo_config": cfg.to_dict(),
            "train_wall_seconds": info["wall_seconds"], "train_steps_per_second": rows[-1]["steps_per_second"],
            "command": command}  # no machine path in a record
    return agent.policy, meta


def _expert_from(path: str, env_id: str, seed: int):
    """The expert policy of a demo file (prefix ``expert/``, keeping its training record) or of a
    ``policy.npz``, and the meta for the new file."""
    arrays = read_npz(path, "--from-policy file")
    if any(k.startswith("expert/") for k in arrays):
        policy, _ = policy_from_arrays(arrays, "expert/", what=f"the expert in {path!r}")
        meta = json.loads(str(arrays["meta"])) if "meta" in arrays else {}
        meta.pop("quality", None)
    else:
        policy, _ = policy_from_arrays(arrays, what=f"policy file {path!r}")
        meta = {"format": "wdail_np.demos", "version": __version__, "seed": seed}
    if meta.get("env_id", env_id) != env_id:
        raise ValueError(f"--from-policy {path!r} holds an expert of {meta['env_id']}, not {env_id}")
    meta.update({"env_id": env_id, "obs_dim": policy.obs_dim, "act_dim": policy.act_dim})
    meta.setdefault("record_seed", int(meta.get("seed", seed)) + RECORD_SEED_OFFSET)
    return policy, meta
