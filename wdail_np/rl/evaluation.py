"""Deterministic evaluation, the normalised score, and how much of the returns the value net explains.

normalised score = (R − R_random) / (R_expert − R_random): 0 is the uniform-random policy,
1 the expert, using the returns stored in the demonstration file.
"""
from __future__ import annotations

import numpy as np

from .envs import clip_action, make_env


EVAL_SEED_OFFSET = 10_000
"""A run with seed S evaluates on a fresh env seeded S + EVAL_SEED_OFFSET, apart from its training env."""


def run_episodes(env, policy, episodes: int, deterministic: bool = True, rng=None, record=False):
    """Run whole episodes; returns (returns, lengths[, trajectories]). ``policy=None`` acts
    uniformly at random from the (seeded) action space."""
    returns, lengths, trajs = [], [], []
    for _ in range(episodes):
        o, _ = env.reset()
        done, R, L = False, 0.0, 0
        traj = {k: [] for k in ("obs", "actions", "rewards", "terminated", "truncated")}
        while not done:
            if policy is None:
                a = env.action_space.sample()
            else:
                a = clip_action(env, policy.act(o, rng, deterministic=deterministic))
            o2, r, term, trunc, _ = env.step(a)
            if record:
                traj["obs"].append(o); traj["actions"].append(a); traj["rewards"].append(r)
                traj["terminated"].append(term); traj["truncated"].append(trunc and not term)
            R += r
            L += 1
            o = o2
            done = term or trunc
        returns.append(R)
        lengths.append(L)
        if record:
            trajs.append({k: np.asarray(v) for k, v in traj.items()})
    out = (np.asarray(returns), np.asarray(lengths))
    return out + (trajs,) if record else out


def evaluate_policy(env_id: str, policy, episodes: int = 10, seed: int = 10_000, fixed_horizon: bool = False):
    """Mean and std of the deterministic policy's return over ``episodes`` on a fresh env
    seeded separately from training."""
    env = make_env(env_id, seed=seed, fixed_horizon=fixed_horizon)
    try:
        rets, lens = run_episodes(env, policy, episodes, deterministic=True)
    finally:
        env.close()
    return {"mean_return": float(rets.mean()), "std_return": float(rets.std()),
            "mean_length": float(lens.mean()), "episodes": int(episodes)}


def normalized_score(R: float, random_return: float, expert_return: float) -> float:
    """(R − R_random) / (R_expert − R_random)."""
    return float((R - random_return) / (expert_return - random_return))


RANDOM_BASELINE_SEED = 20_001  # the env seed of the random-policy episodes (as ``expert`` records them)
RANDOM_BASELINE_EPISODES = 50


def random_policy_return(env_id: str, episodes: int = RANDOM_BASELINE_EPISODES,
                         seed: int = RANDOM_BASELINE_SEED) -> float:
    """Mean return of uniform-random actions over ``episodes`` episodes of a fresh env seeded with
    ``seed`` (its action space too): the 0 of the normalised score, for a demo file that does not
    carry it (e.g. the OpenAI-baselines layout). The same for every run, whatever its seed."""
    return float(random_returns(env_id, episodes, seed).mean())


def random_returns(env_id: str, episodes: int, seed: int) -> np.ndarray:
    """The returns of ``episodes`` uniform-random episodes on a fresh env seeded ``seed``."""
    env = make_env(env_id, seed=seed)
    try:
        return run_episodes(env, None, episodes)[0]
    finally:
        env.close()


def explained_variance(pred: np.ndarray, target: np.ndarray) -> float:
    """1 − Var[target − pred] / Var[target]: 1 is perfect, 0 is no better than a constant."""
    var = np.var(target)
    return float("nan") if var == 0 else float(1.0 - np.var(target - pred) / var)
