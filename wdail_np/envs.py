"""Gymnasium v5 MuJoCo tasks, made and seeded one way everywhere.

``make_env(env_id, seed)`` seeds the env once with ``reset(seed=)`` and its action space, and
checks that the task has a Box action space. ``fixed_horizon=True`` passes
``terminate_when_unhealthy=False`` (Hopper, Walker2d, Ant, Humanoid…): episodes then always last
their full 1000 steps, which removes the survival bias that REFERENCE §3 describes.

We step a single, plain (non-vector) env: no autoreset happens behind our back, so there are no
fake "reset" transitions to filter (REFERENCE §3); the loop calls ``reset()`` itself after
``terminated or truncated`` and keeps the true final observation for bootstrapping.
"""
from __future__ import annotations

import os

import numpy as np

# Tasks this project ships demonstrations for (any other Box-action gymnasium id works too).
SHIPPED_ENVS = ("InvertedPendulum-v5", "Hopper-v5", "Walker2d-v5", "HalfCheetah-v5")
# Tasks whose constructor takes terminate_when_unhealthy.
_HAS_HEALTH = ("Hopper", "Walker2d", "Ant", "Humanoid", "HumanoidStandup")


def _gym():
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must precede mujoco's import
    import gymnasium as gym
    return gym


def check_env_id(env_id: str) -> None:
    """Raise ValueError naming the valid ids when ``env_id`` is not a registered gymnasium id."""
    gym = _gym()
    if env_id not in gym.registry:
        mujoco_ids = sorted(k for k in gym.registry if k.endswith("-v5"))
        raise ValueError(f"unknown env id {env_id!r}; MuJoCo v5 tasks: {', '.join(mujoco_ids)}")


def make_env(env_id: str, seed: int | None = None, fixed_horizon: bool = False, render_mode=None, **kwargs):
    """Make ``env_id``; seed its first reset and its action space; Box actions only."""
    gym = _gym()
    check_env_id(env_id)
    if fixed_horizon:
        if not env_id.split("-")[0] in _HAS_HEALTH:
            raise ValueError(f"{env_id} has no terminate_when_unhealthy option "
                             f"(fixed-horizon works for {', '.join(_HAS_HEALTH)})")
        kwargs["terminate_when_unhealthy"] = False
    env = gym.make(env_id, render_mode=render_mode, **kwargs)
    if not isinstance(env.action_space, gym.spaces.Box):
        env.close()
        raise ValueError(f"{env_id} has a {type(env.action_space).__name__} action space; "
                         "this package needs a continuous Box action space")
    env.reset(seed=seed)
    env.action_space.seed(seed)
    return env


def env_dims(env) -> tuple[int, int]:
    """(obs_dim, act_dim) of a flat-Box env."""
    return int(np.prod(env.observation_space.shape)), int(np.prod(env.action_space.shape))


def clip_action(env, action: np.ndarray) -> np.ndarray:
    """The action the env receives: clipped to its bounds. The policy's log-prob uses the
    unclipped sample (clipping is part of the environment, not of π)."""
    return np.clip(action, env.action_space.low, env.action_space.high)
