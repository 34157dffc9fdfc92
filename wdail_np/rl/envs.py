"""Gymnasium v5 MuJoCo tasks, made and seeded one way everywhere.

``make_env(env_id, seed)`` seeds the env once with ``reset(seed=)`` and its action space, and
checks that the task has a Box action space. ``fixed_horizon=True`` passes
``terminate_when_unhealthy=False`` (Hopper, Walker2d, Ant, Humanoid…): episodes then always last
their full 1000 steps, which removes the survival bias that notes §3.3 describes.

Each rollout stream (``rollout.Streams``) steps its own single, plain (non-vector) env: no
autoreset happens behind our back, so there are no fake "reset" transitions to filter (notes
§3.2); the stream calls ``reset()`` itself after ``terminated or truncated`` and keeps the true
final observation for bootstrapping.

``env_state`` / ``set_env_state`` snapshot and restore everything a later ``step`` or ``reset``
reads, for exact resumption from a checkpoint: MuJoCo's full integration state (qpos, qvel, act,
time, the constraint solver's warm start qacc_warmstart, ctrl, applied forces, mocap, ...;
``mj_getState(..., mjSTATE_INTEGRATION)``), the TimeLimit wrapper's step counter, and the
generators of the env (reset noise) and of its action space. qpos and qvel alone are not
enough: on Walker2d-v5 a restore without the warm start gives different contact forces in the
last bits within the first steps, and the two runs drift apart from there.
"""
from __future__ import annotations

import json
import sys

import numpy as np

from .mujoco_gl import import_mujoco

# Tasks this project ships demonstrations for (any other Box-action gymnasium id works too).
SHIPPED_ENVS = ("InvertedPendulum-v5", "Hopper-v5", "Walker2d-v5", "HalfCheetah-v5")
# Tasks whose constructor takes terminate_when_unhealthy.
_HAS_HEALTH = ("Hopper", "Walker2d", "Ant", "Humanoid", "HumanoidStandup")


QUIET_MUJOCO_WARNINGS = ("compiler attribute 'settotalmass' is deprecated",)
"""MuJoCo warnings that ``make_env`` drops. HalfCheetah-v5's model, as gymnasium 1.4 ships it, sets
``settotalmass``, which MuJoCo 4 compiles with a deprecation warning each time the env is made (at
every evaluation of a run). Nothing a user can act on; every other MuJoCo warning still prints."""


def mujoco_warning_filter(previous=None):
    """A MuJoCo warning handler that drops ``QUIET_MUJOCO_WARNINGS`` and hands every other message
    to ``previous`` (a handler in place before), or prints it as MuJoCo does, on stderr."""
    def warn(message: str) -> None:
        if any(q in message for q in QUIET_MUJOCO_WARNINGS):
            return
        if previous is not None:
            previous(message)
        else:
            print(f"WARNING: {message}", file=sys.stderr, flush=True)
    return warn


def _make_quietly(gym, env_id: str, **kwargs):
    """``gym.make`` with ``mujoco_warning_filter`` installed while the model compiles, then the
    handler in place before (MuJoCo's own when it was None) restored."""
    import mujoco
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(mujoco_warning_filter(previous))
    try:
        return gym.make(env_id, **kwargs)
    finally:
        mujoco.set_mju_user_warning(previous)


def _gym():
    import_mujoco()  # before gymnasium's MuJoCo envs import it: whatever MUJOCO_GL says, training runs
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
    env = _make_quietly(gym, env_id, render_mode=render_mode, **kwargs)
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


def _time_limit(env):
    """The TimeLimit wrapper in ``env``'s chain (None if there is none)."""
    e = env
    while e is not None:
        if hasattr(e, "_elapsed_steps") and hasattr(e, "_max_episode_steps"):
            return e
        e = getattr(e, "env", None)
    return None


def env_state(env, prefix: str = "env/") -> dict[str, np.ndarray]:
    """Everything the next ``step``/``reset`` of ``env`` depends on, as plain arrays (npz-ready).

    Keys: ``mj_state`` (MuJoCo's mjSTATE_INTEGRATION vector), ``qpos``/``qvel``/``time`` (the
    readable part of it, for inspection), ``elapsed_steps`` (TimeLimit), ``np_random`` and
    ``action_space_rng`` (JSON bit-generator states)."""
    u = env.unwrapped
    out = {f"{prefix}np_random": np.array(json.dumps(u.np_random.bit_generator.state)),
           f"{prefix}action_space_rng": np.array(json.dumps(env.action_space.np_random.bit_generator.state))}
    tl = _time_limit(env)
    if tl is not None:
        out[f"{prefix}elapsed_steps"] = np.array(-1 if tl._elapsed_steps is None else int(tl._elapsed_steps))
    if hasattr(u, "model") and hasattr(u, "data"):
        import mujoco
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        st = np.empty(mujoco.mj_stateSize(u.model, spec))
        mujoco.mj_getState(u.model, u.data, st, spec)
        out.update({f"{prefix}mj_state": st, f"{prefix}qpos": u.data.qpos.copy(), f"{prefix}qvel": u.data.qvel.copy(),
                    f"{prefix}time": np.array(u.data.time)})
    return out


def set_env_state(env, state: dict, prefix: str = "env/") -> None:
    """Restore a snapshot of ``env_state`` into an env made with the same id and options."""
    u = env.unwrapped
    u.np_random.bit_generator.state = json.loads(str(state[f"{prefix}np_random"]))
    env.action_space.np_random.bit_generator.state = json.loads(str(state[f"{prefix}action_space_rng"]))
    tl = _time_limit(env)
    if tl is not None and f"{prefix}elapsed_steps" in state:
        n = int(state[f"{prefix}elapsed_steps"])
        tl._elapsed_steps = None if n < 0 else n
    if f"{prefix}mj_state" in state:
        import mujoco
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        st = np.asarray(state[f"{prefix}mj_state"], dtype=np.float64)
        if st.shape != (mujoco.mj_stateSize(u.model, spec),):
            raise ValueError(f"simulator state has {st.size} numbers; this env's has "
                             f"{mujoco.mj_stateSize(u.model, spec)} (a different task or MuJoCo version?)")
        mujoco.mj_setState(u.model, u.data, st, spec)
        mujoco.mj_forward(u.model, u.data)  # derived quantities (positions of bodies, sensors) as after set_state
