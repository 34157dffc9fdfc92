"""Watching a policy: MuJoCo frames of a rollout, written as an animated GIF.

Headless rendering needs an OpenGL backend chosen *before* mujoco is first imported, through the
``MUJOCO_GL`` environment variable: ``egl`` (GPU or Mesa's software EGL, the default on Linux) or
``osmesa`` (pure software; needs libOSMesa); ``glfw`` needs a display. This module sets
``MUJOCO_GL=egl`` on Linux unless the caller chose another backend already (``rl.mujoco_gl``); in a
notebook, set it in the first cell, before anything imports gymnasium or mujoco.
``rendering_available()`` says whether a frame can be rendered at all, so a notebook can fall back
to a still plot and a test can skip. A render that fails raises ``RenderError``, one line; the
half-made viewer gymnasium leaves behind is freed quietly (its ``__del__`` would print "Exception
ignored ... Traceback"), and ``render_failure`` says in one line which values of ``MUJOCO_GL``
render on this machine (each tried in a child process: the variable is read once per process).

A GIF is the lightest animation a notebook can show (``IPython.display.Image``): Pillow, a
matplotlib dependency, writes it; no ffmpeg is needed. Locomotion tasks are filmed through their
XML's "track" camera, which follows the robot (gymnasium's default camera does not). A frame
costs far more than an env step (more on a loaded CPU), so keep animations to a few hundred
frames and render every k-th step (``every``) rather than every step.
"""
from __future__ import annotations

import gc
import os
import subprocess
import sys

import numpy as np

from ..rl.mujoco_gl import known_values, OFF, renderable_values, set_default

set_default()  # must precede mujoco's import (envs._gym does the same)

from ..rl.envs import check_env_id, clip_action, make_env  # noqa: E402


class RenderError(RuntimeError):
    """A frame could not be rendered here (no OpenGL backend that works, or MUJOCO_GL names none)."""


def _quiet_viewer_cleanup(previous):
    """An unraisable hook that drops the AttributeError a half-made viewer or OpenGL context of
    gymnasium or MuJoCo raises in its ``__del__`` (it frees a context it never got) and hands
    everything else to ``previous``."""
    def hook(u):
        where = getattr(u.object, "__qualname__", "") or ""
        module = getattr(u.object, "__module__", "") or ""
        if (isinstance(u.exc_value, AttributeError) and where.endswith(".__del__")
                and module.startswith(("gymnasium.envs.mujoco", "mujoco"))):
            return
        previous(u)
    return hook


def rollout_frames(env_id: str, policy, steps: int, seed: int, width: int = 160, height: int = 120,
                   every: int = 1, deterministic: bool = True, rng: np.random.Generator | None = None,
                   **env_kwargs) -> tuple[np.ndarray, np.ndarray]:
    """``_rollout_frames`` (its docstring says what), with a failure to render as ``RenderError``:
    raised after the failed viewer is freed with its ``__del__``'s error dropped."""
    if steps < 0 or every < 1:
        raise ValueError(f"need steps >= 0 and every >= 1; got steps={steps}, every={every}")
    if not deterministic and policy is not None and rng is None:
        raise ValueError("a stochastic rollout needs rng (an np.random.Generator)")
    check_env_id(env_id)  # an unknown task is said as such, not as a render that failed
    previous = sys.unraisablehook
    sys.unraisablehook = _quiet_viewer_cleanup(previous)
    try:
        try:
            return _rollout_frames(env_id, policy, steps, seed, width, height, every, deterministic, rng,
                                   **env_kwargs)
        except AssertionError:  # frames of the wrong shape: a defect here, not a backend that failed
            raise
        except Exception as e:  # every backend fails its own way (RuntimeError, ImportError, AttributeError)
            failure = RenderError(f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '(unset)')}: {type(e).__name__}: "
                                  f"{str(e).splitlines()[0] if str(e) else ''}")
        gc.collect()  # the traceback is gone: the half-made viewer is freed here, under the quiet hook
    finally:
        sys.unraisablehook = previous
    raise failure


def _rollout_frames(env_id: str, policy, steps: int, seed: int, width: int = 160, height: int = 120,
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
        return False, f"{e} ({_HINT})"
    if not frame.any():
        return False, f"MUJOCO_GL={backend}: rendered an all-black frame"
    return True, backend


_PROBE = ("import sys\nfrom wdail_np.experiments.render import rendering_available\n"
          "sys.exit(0 if rendering_available()[0] else 1)\n")


def working_values(timeout: float = 120.0) -> list[str]:
    """The values of ``MUJOCO_GL`` that render a frame on this machine, each tried in a child process."""
    works = []
    for value in renderable_values():
        env = {**os.environ, "MUJOCO_GL": value}
        env.pop("PYOPENGL_PLATFORM", None)  # set by the backend this process loaded; each sets its own
        try:
            done = subprocess.run([sys.executable, "-c", _PROBE], env=env, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, timeout=timeout)
        except (OSError, subprocess.TimeoutExpired):
            continue
        if done.returncode == 0:
            works.append(value)
    return works


def render_failure(e: Exception) -> str:
    """One line for a render that failed: why, and which values of ``MUJOCO_GL`` work here."""
    value = os.environ.get("MUJOCO_GL")
    if value is not None and value.lower().strip() not in known_values():
        why = f"MUJOCO_GL={value} is not a value MuJoCo knows on this system"
    elif value is not None and value.lower().strip() in OFF:
        why = f"MUJOCO_GL={value} turns rendering off"
    else:
        why = str(e) if isinstance(e, RenderError) else f"rendering failed with {type(e).__name__}: {e}"
    works = working_values()
    if works:
        return f"{why}; values that render here: {', '.join(works)} (e.g. MUJOCO_GL={works[0]})"
    return f"{why}; none of {', '.join(renderable_values())} renders here ({_HINT})"
