"""``python -m wdail_np bench``: how fast is the whole WDAIL loop next to the bare simulator?

1. raw: the env stepped with uniform-random actions (no policy, no learning), measured before
   and after the rest (the faster of the two is reported, so the ratio is never flattered);
   PPO: plain PPO on the true reward with the authors' settings;
2. WDAIL: full iterations of Algorithm 1 (rollout with the policy, critic updates, reward
   relabelling, GAE, PPO epochs) with the authors' settings, after the critic warm-up (the warm-up
   is a one-off cost of the first 10 iterations, reported separately).

Prints both rates, their ratio and where the loop's time goes.
"""
from __future__ import annotations

import time

import numpy as np

from ..imitation.config import ImitationConfig
from ..imitation.wdail import AdversarialImitation
from ..rl.envs import env_dims, make_env
from ..rl.ppo import PPO, PPOConfig
from ..rl.rollout import Runner


def raw_step_rate(env_id: str, steps: int, seed: int = 0) -> float:
    env = make_env(env_id, seed=seed)
    env.reset(seed=seed)
    t = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    rate = steps / (time.perf_counter() - t)
    env.close()
    return rate


def ppo_step_rate(env_id: str, iterations: int, seed: int = 0) -> float:
    """Env steps/s of plain PPO on the true reward (the authors' settings), rollout + update."""
    cfg = PPOConfig()
    env = make_env(env_id, seed=seed)
    rng = np.random.default_rng(seed)
    agent = PPO(*env_dims(env), cfg, rng, total_iters=iterations + 1)
    runner = Runner(env)
    ro = agent.collect(runner, rng)
    agent.update(ro, ro.env_rewards, rng)
    t = time.perf_counter()
    for _ in range(iterations):
        ro = agent.collect(runner, rng)
        agent.update(ro, ro.env_rewards, rng)
    return iterations * cfg.rollout_steps / (time.perf_counter() - t)


def bench(env_id: str = "Hopper-v5", iterations: int = 5, raw_steps: int = 20_000, seed: int = 0,
          warmup: bool = False) -> dict:
    raw = raw_step_rate(env_id, raw_steps, seed)
    ppo = ppo_step_rate(env_id, iterations, seed)
    cfg = ImitationConfig(env_id=env_id, seed=seed, steps=10**9, eval_every=10**9,
                          warmup_iters=10 if warmup else 0)
    tr = AdversarialImitation(cfg)
    tr.iteration()  # first iteration: imports, allocation
    for k in tr.timing:
        tr.timing[k] = 0.0
    t = time.perf_counter()
    for _ in range(iterations):
        tr.iteration()
    wall = time.perf_counter() - t
    steps = iterations * cfg.ppo.rollout_steps
    loop = steps / wall
    parts = {k: v for k, v in tr.timing.items() if k != "eval"}
    raw_after = raw_step_rate(env_id, raw_steps, seed)  # the machine's load can change: measure twice
    raw = max(raw, raw_after)
    out = {"env": env_id, "raw_env_steps_per_second": raw, "ppo_env_steps_per_second": ppo,
           "wdail_env_steps_per_second": loop,
           "ratio": loop / raw, "iterations": iterations, "steps": steps, "wall_seconds": wall,
           "breakdown_seconds": parts,
           "breakdown_share": {k: v / wall for k, v in parts.items()},
           "us_per_env_step": {k: 1e6 * v / steps for k, v in parts.items()}}
    return out


def bench_main(env_id: str = "Hopper-v5", iterations: int = 5, log=print) -> dict:
    r = bench(env_id, iterations)
    log(f"{env_id}: raw random-action env      {r['raw_env_steps_per_second']:8.0f} steps/s")
    log(f"{env_id}: PPO on the true reward     {r['ppo_env_steps_per_second']:8.0f} steps/s "
        f"(ratio {r['ppo_env_steps_per_second'] / r['raw_env_steps_per_second']:.2f})")
    log(f"{env_id}: WDAIL training loop        {r['wdail_env_steps_per_second']:8.0f} steps/s "
        f"(ratio {r['ratio']:.2f}; target >= 0.5)")
    for k, v in r["breakdown_seconds"].items():
        log(f"  {k:8s} {v:6.2f} s  {100 * r['breakdown_share'][k]:5.1f} %  {r['us_per_env_step'][k]:6.1f} us/step")
    return r
