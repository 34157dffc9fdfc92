"""Collecting transitions and computing advantages.

``Runner`` steps one env with the current policy and keeps its episode state between calls.
A ``Rollout`` holds T transitions with ``terminated`` and ``truncated`` kept apart and the true
next observation of every step, so that

- on ``terminated`` (the robot fell) nothing is bootstrapped: V(s_{t+1}) = 0;
- on ``truncated`` (the time limit, or the end of this rollout) we bootstrap V(s_{t+1}) from the
  real final observation, not from the observation the env was reset to.

``gae`` then computes Generalised Advantage Estimation (Schulman et al. 2016):

    δ_t = r_t + γ (1 − terminated_t) V(s'_t) − V(s_t)
    Â_t = δ_t + γ λ (1 − done_t) Â_{t+1},      done_t = terminated_t ∨ truncated_t
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .envs import clip_action, env_dims, env_state, set_env_state


@dataclass
class Rollout:
    """T transitions. ``obs``/``next_obs`` are raw; ``obs_n``/``next_obs_n`` are normalised with
    the statistics the policy acted with. ``actions`` are the unclipped samples."""

    obs: np.ndarray          # (T, obs_dim)
    next_obs: np.ndarray     # (T, obs_dim) true s_{t+1}, also at episode ends
    actions: np.ndarray      # (T, act_dim)
    env_rewards: np.ndarray  # (T,) the environment's reward (reported; PPO-on-env uses it)
    terminated: np.ndarray   # (T,) bool
    truncated: np.ndarray    # (T,) bool (time limit)
    obs_n: np.ndarray = None
    next_obs_n: np.ndarray = None
    episode_returns: list = field(default_factory=list)  # env returns of episodes finished here
    episode_lengths: list = field(default_factory=list)

    @property
    def dones(self) -> np.ndarray:
        return self.terminated | self.truncated


class Runner:
    """Steps ``env`` with a policy, T steps at a time, resetting after every episode end."""

    def __init__(self, env):
        self.env = env
        self.obs_dim, self.act_dim = env_dims(env)
        self.obs, _ = env.reset()  # seeded already by make_env
        self.ep_return, self.ep_length = 0.0, 0

    def collect(self, policy, T: int, rng: np.random.Generator) -> Rollout:
        """T transitions from π; the normaliser is *not* updated here (the caller does it after,
        so every action of this rollout saw the same statistics)."""
        env = self.env
        obs = np.empty((T, self.obs_dim))
        next_obs = np.empty((T, self.obs_dim))
        actions = np.empty((T, self.act_dim))
        rewards = np.empty(T)
        terminated = np.zeros(T, dtype=bool)
        truncated = np.zeros(T, dtype=bool)
        normalize = policy.obs_norm.step_normalizer()  # the statistics of this rollout, for every step
        ep_returns, ep_lengths = [], []
        o = self.obs
        for t in range(T):
            a = policy.sample(normalize(o)[None], rng)[0]  # a_t ~ π_θold(·|s_t)
            o2, r, term, trunc, _ = env.step(clip_action(env, a))
            obs[t], actions[t], rewards[t], next_obs[t] = o, a, r, o2
            self.ep_return += r
            self.ep_length += 1
            if term or trunc:
                terminated[t], truncated[t] = term, (trunc and not term)
                ep_returns.append(self.ep_return)
                ep_lengths.append(self.ep_length)
                self.ep_return, self.ep_length = 0.0, 0
                o, _ = env.reset()
            else:
                o = o2
        self.obs = o
        ro = Rollout(obs, next_obs, actions, rewards, terminated, truncated,
                     episode_returns=ep_returns, episode_lengths=ep_lengths)
        ro.obs_n = policy.obs_norm(obs)
        ro.next_obs_n = policy.obs_norm(next_obs)
        return ro

    # -- checkpoint --------------------------------------------------------------------------
    def state_dict(self, prefix: str = "runner/") -> dict[str, np.ndarray]:
        """The episode in progress: current observation, its return and length so far, and the
        env's own state (``envs.env_state``), so a restored Runner continues the same episode."""
        out = {f"{prefix}obs": np.array(self.obs), f"{prefix}ep_return": np.array(self.ep_return),
               f"{prefix}ep_length": np.array(self.ep_length)}
        out.update(env_state(self.env, prefix=f"{prefix}env/"))
        return out

    def load_state_dict(self, state: dict, prefix: str = "runner/") -> None:
        obs = np.asarray(state[f"{prefix}obs"])
        if obs.shape != (self.obs_dim,):
            raise ValueError(f"checkpoint observation has shape {obs.shape}, this env's is {(self.obs_dim,)}")
        set_env_state(self.env, state, prefix=f"{prefix}env/")
        self.obs = np.array(obs)  # as the env returned it (dtype kept)
        self.ep_return = float(state[f"{prefix}ep_return"])
        self.ep_length = int(state[f"{prefix}ep_length"])


def gae(rewards, values, next_values, terminated, truncated, gamma: float, lam: float):
    """Advantages Â and returns Â + V for one time-ordered stream of T steps.

    ``values[t]`` = V(s_t), ``next_values[t]`` = V(s'_t) of the true next state. The last step
    of the stream is treated as a truncation (bootstrapped) unless it terminated.
    """
    T = rewards.shape[0]
    not_term = 1.0 - terminated.astype(np.float64)
    not_done = 1.0 - (terminated | truncated).astype(np.float64)
    deltas = rewards + gamma * not_term * next_values - values  # (T,)
    adv = np.empty(T)
    last = 0.0
    decay = gamma * lam
    for t in range(T - 1, -1, -1):  # the one sequential recurrence; O(T), vectorised δ above
        last = deltas[t] + decay * not_done[t] * last
        adv[t] = last
    return adv, adv + values
