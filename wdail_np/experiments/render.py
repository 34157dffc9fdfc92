"""Watching a policy: MuJoCo frames of a rollout, written as an animated GIF.

Headless rendering needs an OpenGL backend chosen *before* mujoco is first imported, through the
``MUJOCO_GL`` environment variable: ``egl`` (GPU or Mesa's software EGL, the default here) or
``osmesa`` (pure software; needs libOSMesa). This module sets ``MUJOCO_GL=egl`` unless the caller
chose another backend already; in a notebook, set it in the first cell, before anything imports
gymnasium or mujoco. ``rendering_available()`` says whether a frame can be rendered at all, so a
notebook can fall back to a still plot and a test can skip.

A GIF is the lightest animation a notebook can show (``IPython.display.Image``): Pillow, a
matplotlib dependency, writes it; no ffmpeg is needed. Locomotion tasks are filmed through their
XML's "track" camera, which follows the robot (gymnasium's default camera does not). A frame
costs far more than an env step (more on a loaded CPU), so keep animations to a few hundred
frames and render every k-th step (``every``) rather than every step.
"""
from __future__ import annotations

import os

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # must precede mujoco's import (envs._gym does the same)

from ..rl.envs import clip_action, make_env  # noqa: E402


def rollout_frames(env_id: str, policy, steps: int, seed: int, width: int = 160, height: int = 120,
                   every: int = 1, deterministic: bool = True, rng: np.random.Generator | None = None,
                   **env_kwargs) -> tuple[np.ndarray, np.ndarray]:
    """Run ``policy`` for ``steps`` env steps; return (frames (F, height, width, 3) uint8, rewards (steps,)).

    ``policy`` has ``act(obs, rng, deterministic)`` (e.g. ``GaussianPolicy``), or is ``None`` for
    uniform-random actions from the (seeded) action space. Actions are clipped to the bounds as in
    training. One frame is rendered after the reset and then after every ``every``-th step, so
    F = 1 + steps // every. When an episode ends the env is reset and the rollout goes on (a
    random Hopper falls within tens of steps). A stochastic policy (``deterministic=False``)
    needs ``rng``.

    The env is made with ``make_env(env_id, seed)`` and then reset once more, exactly as
    ``evaluation.run_episodes`` does, so with the recording seed of a demo file the frames show
    its first stored episode (rendering does not change the simulation).
    """
    if steps < 0 or every < 1:
        raise ValueError(f"need steps >= 0 and every >= 1; got steps={steps}, every={every}")
    if not deterministic and policy is not None and rng is None:
        raise ValueError("a stochastic rollout needs rng (an np.random.Generator)")
    env = _make_render_env(env_id, seed, width, height, env_kwargs)
    try:
        obs, _ = env.reset()  # make_env seeded the first reset; run_episodes also resets again
        frames = [env.render()]
        rewards = np.zeros(steps)
        for t in range(1, steps + 1):
            if policy is None:
                a = env.action_space.sample()
            else:
                a = clip_action(env, policy.act(obs, rng, deterministic=deterministic))
            obs, r, terminated, truncated, _ = env.step(a)
            rewards[t - 1] = r
            if terminated or truncated:
                obs, _ = env.reset()
            if t % every == 0:
                frames.append(env.render())
    finally:
        env.close()
    out = np.stack(frames)
    assert out.shape == (1 + steps // every, height, width, 3) and out.dtype == np.uint8, (out.shape, out.dtype)
    return out, rewards


def _make_render_env(env_id: str, seed: int, width: int, height: int, env_kwargs: dict):
    """make_env with render_mode="rgb_array", looking through the model's "track" camera if it has one.

    Gymnasium 1.4 renders with a free camera that stays where the robot started (its fix for
    Gymnasium issue #1141 ignores the XML's cameras unless one is named): a running Hopper leaves
    the picture within a second. Hopper, Walker2d and HalfCheetah define a camera "track" that
    follows the body's centre of mass, so we ask for it by name unless the caller chose a camera.
    """
    import mujoco

    kwargs = dict(render_mode="rgb_array", width=width, height=height, **env_kwargs)
    env = make_env(env_id, seed=seed, **kwargs)
    if "camera_name" in env_kwargs or "camera_id" in env_kwargs:
        return env
    if mujoco.mj_name2id(env.unwrapped.model, mujoco.mjtObj.mjOBJ_CAMERA, "track") == -1:
        return env  # e.g. InvertedPendulum: no tracking camera, the default view shows the whole rail
    env.close()
    return make_env(env_id, seed=seed, camera_name="track", **kwargs)


def save_gif(frames: np.ndarray, path: str, fps: float = 30.0) -> str:
    """Write frames (F, H, W, 3) uint8 as a looping GIF at ``fps`` frames a second; returns ``path``.

    GIF timing is in hundredths of a second, so the frame time is rounded to 10 ms (fps above 50
    plays slower than asked in most viewers).
    """
    from PIL import Image

    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.shape[0] == 0:
        raise ValueError(f"frames must be a non-empty (F, H, W, 3) array; got shape {frames.shape}")
    if frames.dtype != np.uint8:
        raise ValueError(f"frames must be uint8 RGB; got {frames.dtype}")
    if fps <= 0:
        raise ValueError(f"fps must be positive; got {fps}")
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    images = [Image.fromarray(f) for f in frames]
    duration = max(10, int(round(100.0 / fps)) * 10)  # ms, a multiple of 10
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0,
                   optimize=False)
    return path


_HINT = ("MUJOCO_GL=egl needs libEGL and a Mesa driver, on Debian/Ubuntu e.g. libegl1 and libgl1-mesa-dri; "
         "MUJOCO_GL=osmesa needs libosmesa6")


def rendering_available(env_id: str = "InvertedPendulum-v5") -> tuple[bool, str]:
    """(True, backend) if one frame of ``env_id`` renders headless, else (False, the reason)."""
    backend = os.environ.get("MUJOCO_GL", "")
    try:
        frame, _ = rollout_frames(env_id, None, 0, seed=0, width=32, height=24)
    except Exception as e:  # no EGL/OSMesa library, no device, ...: any failure means "no renderer"
        return False, (f"MUJOCO_GL={backend or '(unset)'}: {type(e).__name__}: {e} ({_HINT})")
    if not frame.any():
        return False, f"MUJOCO_GL={backend}: rendered an all-black frame"
    return True, backend
