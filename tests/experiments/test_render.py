"""Rendering a rollout and writing it as a GIF (wdail_np.experiments.render).

The GIF writer needs no OpenGL and is always tested. The rendering tests need a headless MuJoCo
renderer (MUJOCO_GL=egl, or osmesa); without one they are skipped, with the reason.
"""
import json

import numpy as np

from wdail_np.experiments.experts import RECORD_SEED_OFFSET
import pytest
from PIL import Image

from wdail_np.imitation.demos import read_demo_file, shipped_demos_path
from wdail_np.rl.envs import make_env
from wdail_np.rl.evaluation import run_episodes
from wdail_np.rl.policy import GaussianPolicy, policy_from_arrays
from wdail_np.experiments.render import rendering_available, rollout_frames, save_gif


@pytest.fixture(scope="module")
def renderer():
    ok, why = rendering_available()
    if not ok:
        pytest.skip(f"no headless MuJoCo renderer: {why}")
    return why


def test_save_gif_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, size=(7, 12, 16, 3), dtype=np.uint8)
    frames[:, :6] = 0  # a GIF has a 256-colour palette: keep part of each frame exact
    path = save_gif(frames, str(tmp_path / "sub" / "a.gif"), fps=20)  # creates the folder
    with Image.open(path) as im:
        assert im.format == "GIF" and im.size == (16, 12) and im.n_frames == 7
        assert im.info["duration"] == 50 and im.info["loop"] == 0
        for k in range(7):
            im.seek(k)
            np.testing.assert_array_equal(np.asarray(im.convert("RGB"))[:6], 0)


@pytest.mark.parametrize("bad, match", [
    (np.zeros((0, 4, 4, 3), np.uint8), "non-empty"),
    (np.zeros((2, 4, 4), np.uint8), r"\(F, H, W, 3\)"),
    (np.zeros((2, 4, 4, 4), np.uint8), r"\(F, H, W, 3\)"),
    (np.zeros((2, 4, 4, 3), np.float64), "uint8"),
])
def test_save_gif_rejects_bad_frames(tmp_path, bad, match):
    with pytest.raises(ValueError, match=match):
        save_gif(bad, str(tmp_path / "x.gif"))


def test_rollout_frames_checks_its_arguments():
    with pytest.raises(ValueError, match="every"):
        rollout_frames("InvertedPendulum-v5", None, 10, seed=0, every=0)
    pol = GaussianPolicy(4, 1, (8,), rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="rng"):
        rollout_frames("InvertedPendulum-v5", pol, 10, seed=0, deterministic=False)


@pytest.mark.slow
def test_rollout_frames_shapes_and_motion(renderer, tmp_path):
    frames, rewards = rollout_frames("Hopper-v5", None, 30, seed=0, width=64, height=48, every=3)
    assert frames.shape == (11, 48, 64, 3) and frames.dtype == np.uint8
    assert rewards.shape == (30,)
    assert frames.std() > 1.0, "frames are blank"
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 0.1, "the robot did not move"
    # same seed, same pictures
    again, rewards2 = rollout_frames("Hopper-v5", None, 30, seed=0, width=64, height=48, every=3)
    np.testing.assert_array_equal(frames, again)
    np.testing.assert_array_equal(rewards, rewards2)
    path = save_gif(frames, str(tmp_path / "hopper.gif"), fps=10)
    with Image.open(path) as im:
        assert im.n_frames == 11 and im.size == (64, 48)


@pytest.mark.slow
def test_locomotion_tasks_are_filmed_by_their_tracking_camera(renderer):
    """Gymnasium 1.4's default free camera does not follow the robot; we pick the XML's "track"."""
    default, _ = rollout_frames("Hopper-v5", None, 8, seed=0, width=32, height=24, every=4)
    track, _ = rollout_frames("Hopper-v5", None, 8, seed=0, width=32, height=24, every=4, camera_name="track")
    free, _ = rollout_frames("Hopper-v5", None, 8, seed=0, width=32, height=24, every=4, camera_id=-1)
    np.testing.assert_array_equal(default, track)
    assert not np.array_equal(default, free)


def test_rendering_does_not_change_the_simulation(renderer):
    """Same seed, same actions: the rendered rollout earns the rewards of an unrendered one."""
    env = make_env("Hopper-v5", seed=3)
    _, _, (traj,) = run_episodes(env, None, 1, record=True)
    env.close()
    T = len(traj["rewards"])
    _, rewards = rollout_frames("Hopper-v5", None, T, seed=3, width=32, height=24, every=T)
    np.testing.assert_array_equal(rewards, traj["rewards"])
    assert np.unique(rewards).size > 1, "Hopper rewards vary with the state"


def test_rendered_rollout_is_the_stored_first_episode(renderer):
    """With the recording seed, the animation shows episode 0 of the demo file: rendering does
    not perturb the simulation, and the env is reset as in ``run_episodes``."""
    a = read_demo_file(shipped_demos_path("InvertedPendulum-v5"))
    pol, _ = policy_from_arrays(a, prefix="expert/")
    meta = json.loads(str(a["meta"]))
    rec_seed = meta.get("record_seed", meta["seed"] + RECORD_SEED_OFFSET)
    steps = 60
    frames, rewards = rollout_frames("InvertedPendulum-v5", pol, steps, seed=rec_seed, width=32, height=24, every=20)
    assert frames.shape == (4, 24, 32, 3)
    np.testing.assert_array_equal(rewards, a["rewards"][:steps])
