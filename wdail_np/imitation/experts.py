"""Expert training: PPO on the true reward, then deterministic demonstrations.

``python -m wdail_np expert --env ENV --steps N --seed S --out FILE.npz [--episodes 50]``

- trains PPO (settings: ``EXPERT_PRESETS[env]``, else the authors' defaults), printing a line
  per iteration (env steps, return, steps/s) and evaluating the deterministic policy every
  ``eval_every`` steps; the best evaluated policy is kept;
- writes the learning curve to ``FILE_curve.csv``;
- records ``--episodes`` deterministic episodes of the best policy and as many uniform-random
  ones, and writes the demo file (format in ``wdail_np.demos``).

Long runs are resumable: a checkpoint ``FILE.ckpt.npz`` is written atomically every few
iterations; running the same command again continues from it (with a freshly seeded env: the
simulator state itself is not saved), and a finished ``FILE.npz`` is not retrained.
"""
from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from .. import __version__
from ..rl.envs import env_dims, make_env
from ..rl.evaluation import evaluate_policy, run_episodes
from ..rl.files import fmt_line, rng_state, set_rng_state, write_csv
from ..rl.policy import read_npz, save_npz_atomic
from ..rl.ppo import PPO, PPOConfig
from ..rl.rollout import Runner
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


def train_ppo(env_id: str, steps: int, seed: int, cfg: PPOConfig, ckpt_path: str | None = None,
              eval_every: int = 50_000, eval_episodes: int = 5, checkpoint_every: int = 20, log=print):
    """PPO on the environment's reward. Returns (agent, best_arrays, rows, info)."""
    if steps <= 0:
        raise ValueError(f"--steps must be positive, got {steps}")
    rng = np.random.default_rng(seed)
    env = make_env(env_id, seed=seed)
    od, ad = env_dims(env)
    iters = max(steps // cfg.rollout_steps, 1)
    agent = PPO(od, ad, cfg, rng, iters)
    rows, best, best_ret, wall0 = [], None, -np.inf, 0.0
    if ckpt_path and os.path.exists(ckpt_path):
        st = read_npz(ckpt_path, "checkpoint")
        agent.load_state_dict(st)
        set_rng_state(rng, st["rng"])
        rows = json.loads(str(st["rows"]))
        best_ret = float(st["best_return"])
        best = {k[len("best/"):]: v for k, v in st.items() if k.startswith("best/")} or None
        wall0 = float(st["wall_seconds"])
        env = make_env(env_id, seed=seed + 1 + agent.iteration)  # the simulator state is not saved
        log(f"resuming {env_id} from iteration {agent.iteration}/{iters} ({ckpt_path})")
    runner = Runner(env)
    t0 = time.time() - wall0
    next_eval = ((agent.iteration * cfg.rollout_steps) // eval_every + 1) * eval_every
    recent: list[float] = []
    while agent.iteration < iters:
        ro = agent.collect(runner, rng)
        m = agent.update(ro, ro.env_rewards, rng)
        env_steps = agent.iteration * cfg.rollout_steps
        recent = (recent + ro.episode_returns)[-10:]
        row = {"iteration": agent.iteration, "env_steps": env_steps, "wall_seconds": time.time() - t0,
               "train_return": float(np.mean(recent)) if recent else float("nan"), "eval_return": float("nan")}
        if env_steps >= next_eval or agent.iteration == iters:
            next_eval += eval_every
            ev = evaluate_policy(env_id, agent.policy, eval_episodes, seed=seed + 10_000)
            row["eval_return"] = ev["mean_return"]
            if ev["mean_return"] >= best_ret:
                best_ret, best = ev["mean_return"], agent.policy.state_dict()
        row.update(m)
        row["steps_per_second"] = env_steps / max(row["wall_seconds"], 1e-9)
        rows.append(row)
        log(fmt_line({"it": agent.iteration, "steps": env_steps, "return": row["train_return"],
                      "eval": row["eval_return"], "kl": m["approx_kl"], "clip": m["clip_frac"],
                      "ev": m["explained_variance"], "steps/s": round(row["steps_per_second"])}))
        if ckpt_path and (agent.iteration % checkpoint_every == 0 or agent.iteration == iters):
            st = agent.state_dict()
            st.update({"rng": rng_state(rng), "rows": np.array(json.dumps(rows)), "best_return": np.array(best_ret),
                       "wall_seconds": np.array(row["wall_seconds"])})
            if best is not None:
                st.update({f"best/{k}": v for k, v in best.items()})
            save_npz_atomic(ckpt_path, st)
    env.close()
    return agent, best, rows, {"best_eval_return": best_ret, "iterations": iters,
                               "wall_seconds": time.time() - t0}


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
    if os.path.exists(out):
        log(f"{out} exists: expert already trained (delete it to retrain)")
        return 0
    if episodes <= 0:
        raise ValueError(f"--episodes must be positive, got {episodes}")
    cfg = expert_config(env_id, **overrides)
    base = out[:-4] if out.endswith(".npz") else out
    ckpt = base + ".ckpt.npz"
    agent, best, rows, info = train_ppo(env_id, steps, seed, cfg, ckpt_path=ckpt, log=log)
    write_csv(base + "_curve.csv", rows)
    if best is not None:
        agent.policy.load_state_dict(best)
    trajs, rand = record_demos(env_id, agent.policy, episodes, seed=seed + RECORD_SEED_OFFSET)
    rets = np.array([t["rewards"].sum() for t in trajs])
    meta = {"format": "wdail_np.demos", "version": __version__, "env_id": env_id,
            "obs_dim": agent.policy.obs_dim, "act_dim": agent.policy.act_dim, "seed": seed, "steps": steps,
            "record_seed": seed + RECORD_SEED_OFFSET,
            "episodes": episodes, "ppo_config": cfg.to_dict(), "train_wall_seconds": info["wall_seconds"],
            "train_steps_per_second": rows[-1]["steps_per_second"],
            "command": f"python -m wdail_np expert --env {env_id} --steps {steps} --seed {seed} --out {out} "
                       f"--episodes {episodes}"}
    pol_arrays = agent.policy.state_dict()
    pol_arrays["meta"] = np.array(json.dumps(agent.policy.metadata(env_id)))
    save_demos(out, trajs, rand, meta, pol_arrays)
    log(f"wrote {out}: expert {rets.mean():.1f} ± {rets.std():.1f} over {episodes} episodes "
        f"(random {np.mean(rand):.1f} ± {np.std(rand):.1f}); training {info['wall_seconds']:.0f} s, "
        f"{rows[-1]['steps_per_second']:.0f} steps/s")
    if os.path.exists(ckpt):
        os.remove(ckpt)
    return 0
