"""Collecting transitions and computing advantages.

``Runner`` steps one env with the current policy and keeps its episode state between calls;
``Streams`` runs ``num_envs`` of them, each with its own env and action noise, into one rollout.
A ``Rollout`` holds T transitions with ``terminated`` and ``truncated`` kept apart and the true
next observation of every step, so that

- on ``terminated`` (the robot fell) nothing is bootstrapped: V(s_{t+1}) = 0;
- on ``truncated`` (the time limit, or the end of a stream's part of this rollout) we bootstrap
  V(s_{t+1}) from the real final observation, not from the observation the env was reset to.

``gae`` then computes Generalised Advantage Estimation (Schulman et al. 2016):

    δ_t = r_t + γ (1 − terminated_t) V(s'_t) − V(s_t)
    Â_t = δ_t + γ λ (1 − done_t) Â_{t+1},      done_t = terminated_t ∨ truncated_t
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .envs import clip_action, env_dims, env_state, make_env, set_env_state
from ..io.files import rng_state, set_rng_state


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


STEP_FIELDS = ("obs", "next_obs", "actions", "env_rewards", "terminated", "truncated")
"""The arrays of a ``Rollout`` with one row per step, as a stream collects them."""


class Runner:
    """Steps ``env`` with a policy, T steps at a time, resetting after every episode end; ``rng``
    draws the action noise of this env alone."""

    def __init__(self, env, rng: np.random.Generator):
        self.env = env
        self.rng = rng
        self.obs_dim, self.act_dim = env_dims(env)
        self.obs, _ = env.reset()  # seeded already by make_env
        self.ep_return, self.ep_length = 0.0, 0

    def collect(self, policy, T: int) -> Rollout:
        """T transitions from π; the normaliser is *not* updated here (the caller does it after,
        so every action of this rollout saw the same statistics). The last step is marked
        ``truncated`` unless it terminated: the rollout ends there (GAE bootstraps V(s'))."""
        env = self.env
        obs = np.empty((T, self.obs_dim))
        next_obs = np.empty((T, self.obs_dim))
        actions = np.empty((T, self.act_dim))
        rewards = np.empty(T)
        terminated = np.zeros(T, dtype=bool)
        truncated = np.zeros(T, dtype=bool)
        ep_returns, ep_lengths = [], []
        o = self.obs
        for t in range(T):
            a = policy.sample(policy.obs_norm(o[None]), self.rng)[0]  # a_t ~ π_θold(·|s_t)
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
        truncated[-1] |= not terminated[-1]
        return Rollout(obs, next_obs, actions, rewards, terminated, truncated,
                       episode_returns=ep_returns, episode_lengths=ep_lengths)

    # -- checkpoint --------------------------------------------------------------------------
    def state_dict(self, prefix: str = "runner/") -> dict[str, np.ndarray]:
        """The episode in progress: current observation, its return and length so far, the env's
        own state (``envs.env_state``) and the noise Generator, so a restored Runner continues the
        same episode with the same draws."""
        out = {f"{prefix}obs": np.array(self.obs), f"{prefix}ep_return": np.array(self.ep_return),
               f"{prefix}ep_length": np.array(self.ep_length), f"{prefix}rng": rng_state(self.rng)}
        out.update(env_state(self.env, prefix=f"{prefix}env/"))
        return out

    def load_state_dict(self, state: dict, prefix: str = "runner/") -> None:
        obs = np.asarray(state[f"{prefix}obs"])
        if obs.shape != (self.obs_dim,):
            raise ValueError(f"checkpoint observation has shape {obs.shape}, this env's is {(self.obs_dim,)}")
        set_env_state(self.env, state, prefix=f"{prefix}env/")
        set_rng_state(self.rng, state[f"{prefix}rng"])
        self.obs = np.array(obs)  # as the env returned it (dtype kept)
        self.ep_return = float(state[f"{prefix}ep_return"])
        self.ep_length = int(state[f"{prefix}ep_length"])


def stream_lengths(T: int, n: int) -> list[int]:
    """T_i of n streams sharing a rollout of T steps: T // n each, one more for the first T mod n."""
    if not 1 <= n <= T:
        raise ValueError(f"num_envs must be from 1 to the rollout length {T}; got {n}")
    return [T // n + (1 if i < T % n else 0) for i in range(n)]


def stream_seeds(seed: int, n: int) -> list[tuple[int, np.random.SeedSequence]]:
    """(env seed, noise SeedSequence) of each of n streams, from ``SeedSequence(seed).spawn(n)``:
    stream i's draws depend on the run's seed and i alone, not on where the stream is stepped."""
    out = []
    for child in np.random.SeedSequence(seed).spawn(n):
        env_ss, noise_ss = child.spawn(2)
        out.append((int(env_ss.generate_state(1)[0] % (2**31 - 1)), noise_ss))
    return out


def make_runners(env_id: str, seed: int, streams, fixed_horizon: bool = False) -> list[Runner]:
    """The ``Runner`` of each stream index in ``streams`` of a run with ``seed``: its env seeded
    with the stream's env seed, its own noise Generator (``stream_seeds``)."""
    streams = list(streams)
    seeds = stream_seeds(seed, max(streams) + 1)
    return [Runner(make_env(env_id, seed=seeds[i][0], fixed_horizon=fixed_horizon), np.random.default_rng(seeds[i][1]))
            for i in streams]


def concatenate(parts: list[Rollout]) -> Rollout:
    """The streams' rollouts one after another, in stream order: one rollout of T = Σ T_i steps
    (each part ends ``truncated`` or ``terminated``, so GAE never runs from one into the next)."""
    cat = {name: np.concatenate([getattr(p, name) for p in parts]) for name in STEP_FIELDS}
    return Rollout(**cat, episode_returns=[r for p in parts for r in p.episode_returns],
                   episode_lengths=[n for p in parts for n in p.episode_lengths])


class Streams:
    """``num_envs`` rollout streams stepped one after another in this process (``workers.WorkerStreams``
    steps the same streams in worker processes, with the same numbers). ``collect(policy, T)``: each
    stream i steps T_i of the T steps (``stream_lengths``) from its own episode in progress; the
    rollout is the streams concatenated, with the normalised observations of the statistics the
    policy acted on."""

    def __init__(self, env_id: str, num_envs: int, seed: int, rollout_steps: int, fixed_horizon: bool = False):
        self.lengths = stream_lengths(int(rollout_steps), int(num_envs))
        self.runners = make_runners(env_id, seed, range(int(num_envs)), fixed_horizon)

    def collect(self, policy, T: int) -> Rollout:
        if T != sum(self.lengths):
            raise ValueError(f"these streams collect rollouts of {sum(self.lengths)} steps, not {T}")
        return normalized(concatenate([r.collect(policy, n) for r, n in zip(self.runners, self.lengths)]), policy)

    def state_dict(self, prefix: str = "runner/") -> dict[str, np.ndarray]:
        """Every stream's ``Runner.state_dict``, under ``<prefix>streams/<i>/``."""
        out = {}
        for i, r in enumerate(self.runners):
            out.update(r.state_dict(prefix=f"{prefix}streams/{i}/"))
        return out

    def load_state_dict(self, state: dict, prefix: str = "runner/") -> None:
        for i, r in enumerate(self.runners):
            check_stream_state(state, f"{prefix}streams/{i}/", i, len(self.runners))
            r.load_state_dict(state, prefix=f"{prefix}streams/{i}/")
        check_stream_state(state, f"{prefix}streams/{len(self.runners)}/", None, len(self.runners))

    def close(self) -> None:
        for r in self.runners:
            r.env.close()


def check_stream_state(state: dict, prefix: str, i: int | None, n: int) -> None:
    """A checkpoint holds stream i's state (i = None: holds no stream beyond the n of this run)."""
    has = any(k.startswith(prefix) for k in state)
    if i is not None and not has:
        raise ValueError(f"the checkpoint holds no state of rollout stream {i} ({prefix}...): it was written by a "
                         f"run with fewer than {n} streams (num_envs)")
    if i is None and has:
        raise ValueError(f"the checkpoint holds more rollout streams than this run's {n} (num_envs)")


def normalized(ro: Rollout, policy) -> Rollout:
    """``ro`` with ``obs_n`` and ``next_obs_n``: its states through the policy's normaliser."""
    ro.obs_n = policy.obs_norm(ro.obs)
    ro.next_obs_n = policy.obs_norm(ro.next_obs)
    return ro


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
