"""Expert training: PPO on the true reward, then deterministic demonstrations.

``python -m wdail_np expert --env ENV --steps N --seed S --out FILE.npz [--episodes 50]``

- trains PPO (settings: ``EXPERT_PRESETS[env]``, else the authors' defaults), printing a line
  per iteration (env steps, return, steps/s) and evaluating the deterministic policy every
  ``eval_every`` steps; the best evaluated policy is kept;
- writes the learning curve to ``FILE_curve.csv``;
- records ``--episodes`` deterministic episodes of the best policy and as many uniform-random
  ones, and writes the demo file (format in ``wdail_np.demos``).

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
from ..rl.evaluation import run_episodes
from ..rl.files import portable_path, write_csv
from ..rl.limits import check_int, check_seed, MAX_EPISODES
from ..rl.policy import read_npz
from ..rl.ppo import PPOConfig
from .demos import save_demos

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


def record_demos(env_id: str, policy, episodes: int, seed: int):
    """``episodes`` deterministic expert episodes and as many uniform-random ones."""
    env = make_env(env_id, seed=seed)
    _, _, trajs = run_episodes(env, policy, episodes, deterministic=True, record=True)
    env.close()
    env = make_env(env_id, seed=seed + 1)
    rand, _ = run_episodes(env, None, episodes)
    env.close()
    return trajs, rand


def expert_main(env_id: str, steps: int, seed: int, out: str, episodes: int = 50, log=print, **overrides) -> int:
    check_int("--episodes", episodes, 1, MAX_EPISODES)
    check_seed("--seed", seed)
    if os.path.lexists(out):
        _check_existing(out, env_id, steps, seed)
        log(f"{out} exists: expert already trained (delete it to retrain)")
        return 0
    cfg = expert_config(env_id, **overrides)
    base = out[:-4] if out.endswith(".npz") else out
    ckpt = base + ".ckpt.npz"
    for p in (ckpt, base + "_curve.csv"):  # what the run writes besides --out
        if os.path.isdir(p) or (os.path.lexists(p) and not os.path.isfile(p)):
            raise ValueError(f"--out {out!r}: {p!r} (where the run writes its checkpoint or learning curve) is not a "
                             "file: move it away or choose another --out")
    command = (f"python -m wdail_np expert --env {shlex.quote(env_id)} --steps {steps} --seed {seed} "
               f"--out {shlex.quote(out)} --episodes {episodes}")
    agent, best, rows, info = train_ppo(env_id, steps, seed, cfg, ckpt_path=ckpt, log=log, resume_command=command)
    write_csv(base + "_curve.csv", rows)
    if best is not None:
        agent.policy.load_state_dict(best)
    trajs, rand = record_demos(env_id, agent.policy, episodes, seed=seed + RECORD_SEED_OFFSET)
    rets = np.array([t["rewards"].sum() for t in trajs])
    meta = {"format": "wdail_np.demos", "version": __version__, "env_id": env_id,
            "obs_dim": agent.policy.obs_dim, "act_dim": agent.policy.act_dim, "seed": seed, "steps": steps,
            "steps_used": info["iterations"] * cfg.rollout_steps,
            "record_seed": seed + RECORD_SEED_OFFSET,
            "episodes": episodes, "ppo_config": cfg.to_dict(), "train_wall_seconds": info["wall_seconds"],
            "train_steps_per_second": rows[-1]["steps_per_second"],
            "command": f"python -m wdail_np expert --env {env_id} --steps {steps} --seed {seed} "
                       f"--out {portable_path(out)} --episodes {episodes}"}  # no machine path in a record
    pol_arrays = agent.policy.state_dict()
    pol_arrays["meta"] = np.array(json.dumps(agent.policy.metadata(env_id)))
    save_demos(out, trajs, rand, meta, pol_arrays)
    log(f"wrote {out}: expert {rets.mean():.1f} ± {rets.std():.1f} over {episodes} episodes "
        f"(random {np.mean(rand):.1f} ± {np.std(rand):.1f}); training {info['wall_seconds']:.0f} s, "
        f"{rows[-1]['steps_per_second']:.0f} steps/s")
    if os.path.exists(ckpt):
        os.remove(ckpt)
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
