"""``python -m wdail_np bench``: how fast is the whole WDAIL loop next to the bare simulator?

1. raw: the env stepped with uniform-random actions (no policy, no learning), measured before
   and after the rest (the faster of the two is reported, so the ratio is never flattered);
   PPO: plain PPO on the true reward with the authors' settings;
2. WDAIL: full iterations of Algorithm 1 (rollout with the policy, critic updates, reward
   relabelling, GAE, PPO epochs) with the authors' settings, after the critic warm-up (the warm-up
   is a one-off cost of the first 10 iterations, reported separately), with 1, 2, ... N rollout
   worker processes (``--workers N``, default the machine's cores, at most the run's rollout
   streams ``num_envs``; ``rl.workers``): the same run, stepped by more processes.

3. precision: PPO's learning step with the policy and value nets in float64 (how they train) and in
   float32, per env step, next to the whole loop's cost per env step.

Prints every rate, its ratio to the raw rate measured in the same run, where the loop's time
goes, and the machine's load average before and after.
"""
from __future__ import annotations

import os
import time

import numpy as np

from ..imitation.config import imitation_ppo, ImitationConfig
from ..imitation.wdail import train
from ..rl.training import Hooks
from ..rl.envs import env_dims, make_env
from ..rl.ppo import PPO
from ..rl.config import PPOConfig
from ..nn.optim import Adam
from ..rl.rollout import Rollout, Streams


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
    env.close()
    runner = Streams(env_id, 1, seed, cfg.rollout_steps)
    ro = agent.collect(runner)
    agent.update(ro, ro.env_rewards, rng)
    t = time.perf_counter()
    for _ in range(iterations):
        ro = agent.collect(runner)
        agent.update(ro, ro.env_rewards, rng)
    runner.close()
    return iterations * cfg.rollout_steps / (time.perf_counter() - t)


def ppo_update_cost(env_id: str, dtype: str, repeats: int = 3, seed: int = 0) -> float:
    """Microseconds per env step of PPO's learning step (``PPO.optimise``: K epochs of minibatch
    Adam steps on one rollout of the authors' size) with the policy and value nets, their Adam
    and the rollout in ``dtype``: the measurement behind training the policy in float64."""
    cfg = imitation_ppo()
    env = make_env(env_id, seed=seed)
    obs_dim, act_dim = env_dims(env)
    env.close()
    rng = np.random.default_rng(seed)
    agent = PPO(obs_dim, act_dim, cfg, rng, total_iters=repeats + 1)
    for params in (agent.policy.params, agent.vparams):
        for k in params:
            params[k] = params[k].astype(dtype)
    agent.opt = Adam(agent.all_params(), lr=cfg.lr, eps=cfg.adam_eps)
    T = cfg.rollout_steps
    obs = rng.standard_normal((T, obs_dim)).astype(dtype)
    ro = Rollout(obs, obs, rng.standard_normal((T, act_dim)).astype(dtype), np.zeros(T), np.zeros(T, bool),
                 np.zeros(T, bool), obs_n=obs, next_obs_n=obs)
    old = agent.theta_old(ro)
    adv, returns = rng.standard_normal(T).astype(dtype), rng.standard_normal(T).astype(dtype)
    agent.optimise(ro, old, adv, returns, rng)  # left out, as the loop's first iteration is: first-call costs
    t = time.perf_counter()
    for _ in range(repeats):
        agent.optimise(ro, old, adv, returns, rng)
    return 1e6 * (time.perf_counter() - t) / (repeats * T)


class _Marks(Hooks):
    """The time at the end of every iteration; the run's timing totals restart after the first."""

    def __init__(self):
        self.marks = []

    def iteration(self, run, row):
        if not self.marks:
            run.timing = dict.fromkeys(run.timing, 0.0)
        self.marks.append(time.perf_counter())


def wdail_step_rate(env_id: str, iterations: int, seed: int = 0, warmup: bool = False, workers: int = 1) -> dict:
    """Env steps/s of full WDAIL iterations (the authors' settings) with ``workers`` rollout
    processes, after one iteration left out (imports, allocation, the workers' start), and
    where the time goes."""
    T = imitation_ppo().rollout_steps
    cfg = ImitationConfig(env_id=env_id, seed=seed, steps=(iterations + 1) * T, eval_every=10**9, eval_episodes=1,
                          warmup_iters=10 if warmup else 0, workers=workers)
    marks = _Marks()
    run = train(cfg, hooks=marks)
    parts = {k: v for k, v in run.timing.items() if k != "eval"}
    wall = marks.marks[-1] - marks.marks[0] - run.timing["eval"]  # the end's evaluation left out
    steps = iterations * cfg.ppo.rollout_steps
    return {"workers": workers, "num_envs": cfg.num_envs, "env_steps_per_second": steps / wall, "wall_seconds": wall,
            "steps": steps,
            "breakdown_seconds": parts, "breakdown_share": {k: v / wall for k, v in parts.items()},
            "us_per_env_step": {k: 1e6 * v / steps for k, v in parts.items()}}


def load_average() -> list[float] | None:
    """The machine's 1, 5 and 15 minute load averages (None where the OS has none): other work
    on the machine slows every rate, so each measurement records it."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def bench(env_id: str = "Hopper-v5", iterations: int = 5, raw_steps: int = 20_000, seed: int = 0,
          warmup: bool = False, workers: int | None = 1) -> dict:
    """The raw env rate, PPO's and the WDAIL loop's with 1 ... ``workers`` rollout processes
    (None: ``os.cpu_count()``), each also as a ratio to the raw rate of the same run."""
    workers = min((os.cpu_count() or 1) if workers is None else int(workers), ImitationConfig.num_envs)
    load_before = load_average()
    raw = raw_step_rate(env_id, raw_steps, seed)
    ppo = ppo_step_rate(env_id, iterations, seed)
    loops = [wdail_step_rate(env_id, iterations, seed, warmup, n) for n in range(1, workers + 1)]
    precision = {dtype: ppo_update_cost(env_id, dtype) for dtype in ("float64", "float32")}
    raw_after = raw_step_rate(env_id, raw_steps, seed)  # the machine's load can change: measure twice
    raw = max(raw, raw_after)
    for r in loops:
        r["ratio"] = r["env_steps_per_second"] / raw
    one = loops[0]
    out = {"env": env_id, "raw_env_steps_per_second": raw, "ppo_env_steps_per_second": ppo,
           "ppo_ratio": ppo / raw, "wdail_env_steps_per_second": one["env_steps_per_second"],
           "ratio": one["ratio"], "iterations": iterations, "steps": one["steps"], "wall_seconds": one["wall_seconds"],
           "breakdown_seconds": one["breakdown_seconds"], "breakdown_share": one["breakdown_share"],
           "us_per_env_step": one["us_per_env_step"], "by_workers": loops,
           "ppo_update_us_per_env_step": precision, "cpu_count": os.cpu_count(),
           "load_average_before": load_before, "load_average_after": load_average()}
    return out


def bench_main(env_id: str = "Hopper-v5", iterations: int = 5, log=print, workers: int | None = None) -> dict:
    r = bench(env_id, iterations, workers=workers)
    log(f"{env_id}: raw random-action env      {r['raw_env_steps_per_second']:8.0f} steps/s")
    log(f"{env_id}: PPO on the true reward     {r['ppo_env_steps_per_second']:8.0f} steps/s "
        f"(ratio {r['ppo_ratio']:.2f})")
    for loop in r["by_workers"]:
        n = loop["workers"]
        log(f"{env_id}: WDAIL loop, {n:2d} worker{'s' if n > 1 else ' '}     {loop['env_steps_per_second']:8.0f} steps/s "
            f"(ratio {loop['ratio']:.2f})")
        for k, v in loop["breakdown_seconds"].items():
            log(f"  {k:8s} {v:6.2f} s  {100 * loop['breakdown_share'][k]:5.1f} %  {loop['us_per_env_step'][k]:6.1f} us/step")
    p = r["ppo_update_us_per_env_step"]
    log(f"{env_id}: PPO's learning step, policy and value nets in float64 {p['float64']:.1f} us/env step, in float32 "
        f"{p['float32']:.1f} (the loop: {1e6 / r['wdail_env_steps_per_second']:.0f} us/env step)")
    log(f"load average (1, 5, 15 min) before {r['load_average_before']}, after {r['load_average_after']} "
        f"on {r['cpu_count']} cores: other work on the machine slows every rate")
    return r
