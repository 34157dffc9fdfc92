"""Policy checkpoints, the demonstration format and its validating loader, the shipped experts."""
import json
import os

import numpy as np

from wdail_np.experiments.experts import RECORD_SEED_OFFSET
import pytest

from wdail_np.imitation.demo_file import save_demos
from wdail_np.imitation.demos import DATA_DIR, DemoError, load_demos, read_demo_file
from wdail_np.rl.envs import SHIPPED_ENVS, make_env
from wdail_np.rl.evaluation import run_episodes
from wdail_np.rl.policy import GaussianPolicy, load_policy, policy_from_arrays


def small_policy(seed=0, obs_dim=4, act_dim=1):
    pol = GaussianPolicy(obs_dim, act_dim, (8, 8), rng=np.random.default_rng(seed))
    pol.obs_norm.update(np.random.default_rng(seed).standard_normal((50, obs_dim)) * 3 + 1)
    return pol


def test_policy_checkpoint_round_trip(tmp_path):
    pol = small_policy()
    path = str(tmp_path / "policy.npz")
    pol.save(path, env_id="InvertedPendulum-v5")
    pol2, meta = load_policy(path, env=make_env("InvertedPendulum-v5"))
    assert meta["env_id"] == "InvertedPendulum-v5" and meta["obs_dim"] == 4 and "version" in meta
    obs = np.random.default_rng(1).standard_normal((5, 4))
    np.testing.assert_array_equal(pol.act(obs, deterministic=True), pol2.act(obs, deterministic=True))
    np.testing.assert_array_equal(pol2.obs_norm.rms.mean, pol.obs_norm.rms.mean)


def test_policy_checkpoint_dims_mismatch(tmp_path):
    path = str(tmp_path / "policy.npz")
    small_policy().save(path, env_id="InvertedPendulum-v5")
    with pytest.raises(ValueError, match=r"obs_dim=4, act_dim=1; this env has obs_dim=11, act_dim=3"):
        load_policy(path, env=make_env("Hopper-v5"))


def make_demo_file(path, n_eps=4, T=7, obs_dim=4, act_dim=1, seed=0):
    rng = np.random.default_rng(seed)
    trajs = []
    for i in range(n_eps):
        L = T + i
        trajs.append({"obs": rng.standard_normal((L, obs_dim)), "actions": rng.standard_normal((L, act_dim)),
                      "rewards": np.full(L, 1.0 + i), "terminated": np.eye(1, L, L - 1, dtype=bool)[0],
                      "truncated": np.zeros(L, dtype=bool)})
    pol = small_policy(seed, obs_dim, act_dim)
    arrays = pol.state_dict()
    arrays["meta"] = np.array(json.dumps(pol.metadata("InvertedPendulum-v5")))
    save_demos(str(path), trajs, np.array([1.0, 2.0]), {"env_id": "InvertedPendulum-v5"}, arrays)
    return trajs


def rewrite(src, dst, **changes):
    a = read_demo_file(str(src))
    for k, v in changes.items():
        if v is None:
            del a[k]
        else:
            a[k] = v
    np.savez(str(dst), **a)


def test_demo_round_trip(tmp_path):
    trajs = make_demo_file(tmp_path / "d.npz")
    d = load_demos(str(tmp_path / "d.npz"), env_id="InvertedPendulum-v5")
    assert d.num_trajs == 4 and len(d) == sum(len(t["obs"]) for t in trajs)
    np.testing.assert_allclose(d.obs, np.concatenate([t["obs"] for t in trajs]).astype(np.float32))
    assert d.expert_return == pytest.approx(np.mean([t["rewards"].sum() for t in trajs]))
    assert d.random_return == pytest.approx(1.5)
    pol, meta = policy_from_arrays(read_demo_file(str(tmp_path / "d.npz")), prefix="expert/")
    assert pol.obs_dim == 4


def test_demo_pick_and_subsample(tmp_path):
    make_demo_file(tmp_path / "d.npz", n_eps=5, T=40)
    d = load_demos(str(tmp_path / "d.npz"), num_trajs=2, subsample=10, rng=np.random.default_rng(0))
    assert d.num_trajs == 2 and len(d.picked) == 2 and len(set(d.picked)) == 2
    assert 2 * 4 <= len(d) <= 2 * 5
    d2 = load_demos(str(tmp_path / "d.npz"), num_trajs=2, subsample=10, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(d.obs, d2.obs)  # same rng seed, same pairs


@pytest.mark.parametrize("change, message", [
    (dict(actions=None), r"missing key\(s\) \['actions'\]"),
    (dict(obs=np.full((34, 4), np.nan)), r"'obs' contains NaN or inf"),
    (dict(rewards=np.zeros(3)), "disagree on the number of steps"),
    (dict(episode_starts=np.array([0, 5, 3, 34])), "episode_starts"),
])
def test_demo_loader_errors(tmp_path, change, message):
    make_demo_file(tmp_path / "d.npz")
    rewrite(tmp_path / "d.npz", tmp_path / "bad.npz", **change)
    with pytest.raises(DemoError, match=message):
        load_demos(str(tmp_path / "bad.npz"))


def test_demo_loader_wrong_dims_for_env(tmp_path):
    make_demo_file(tmp_path / "d.npz")
    with pytest.raises(DemoError, match=r"obs_dim=4, act_dim=1 .*Hopper-v5 has obs_dim=11, act_dim=3"):
        load_demos(str(tmp_path / "d.npz"), env=make_env("Hopper-v5"))


def test_demo_loader_closes_the_env_it_opens(tmp_path, monkeypatch):
    """With env_id the loader makes an env only for its dimensions, and closes it."""
    import wdail_np.imitation.demo_file as demos_module  # where the env is opened
    made, closed = [], []

    def spy(env_id, **kw):
        env = make_env(env_id, **kw)
        close = env.close
        env.close = lambda: (closed.append(env_id), close())
        made.append(env_id)
        return env
    monkeypatch.setattr(demos_module, "make_env", spy)
    make_demo_file(tmp_path / "d.npz")
    load_demos(str(tmp_path / "d.npz"), env_id="InvertedPendulum-v5")
    with pytest.raises(DemoError):
        load_demos(str(tmp_path / "d.npz"), env_id="Hopper-v5")  # closed on the error path too
    assert made == closed == ["InvertedPendulum-v5", "Hopper-v5"]


def test_demo_loader_too_many_trajectories(tmp_path):
    make_demo_file(tmp_path / "d.npz", n_eps=3)
    with pytest.raises(DemoError, match="asked for 5 trajectories but .* holds only 3"):
        load_demos(str(tmp_path / "d.npz"), num_trajs=5)


def test_demo_loader_not_npz(tmp_path):
    p = tmp_path / "notes.npz"
    p.write_text("this is not a zip file")
    with pytest.raises(DemoError, match="not a valid npz"):
        load_demos(str(p))
    with pytest.raises(DemoError, match="does not exist"):
        load_demos(str(tmp_path / "missing.npz"))


def test_demo_loader_refuses_pickles(tmp_path):
    p = tmp_path / "pickled.npz"
    np.savez(str(p), obs=np.array([{"a": 1}], dtype=object))
    with pytest.raises(DemoError, match="pickled objects"):
        load_demos(str(p))


def test_baselines_layout_keeps_every_trajectory(tmp_path):
    rng = np.random.default_rng(0)
    N, T = 3, 6
    obs = rng.standard_normal((N, T, 4))
    np.savez(str(tmp_path / "b.npz"), obs=obs, acs=rng.standard_normal((N, T, 1)),
             rews=np.ones((N, T)), ep_rets=np.array([6.0, 6.0, 6.0]))
    d = load_demos(str(tmp_path / "b.npz"), env_id="InvertedPendulum-v5")
    assert d.num_trajs == 3 and len(d) == N * T
    np.testing.assert_allclose(d.obs, obs.reshape(-1, 4))  # not only the first trajectory
    assert d.random_return is None


REPLAY_STEPS = 20
"""Steps of the first episode a replay must repeat. MuJoCo's dynamics amplify last-bit differences
of the arithmetic (another CPU's BLAS kernels give them), so a whole episode is not reproducible
across machines: on the machine that checked this, Walker2d's replay left the recording by more
than 1e-3 after 397 steps and HalfCheetah's after 65, while the recorded actions were the
policy's to 1.3e-6. The first steps are the same everywhere."""


@pytest.mark.slow
@pytest.mark.parametrize("env_id", SHIPPED_ENVS)
def test_shipped_demos_reproduce_their_expert(env_id):
    """The stored expert made the shipped pairs: its clipped mean action at every recorded state of
    the first two episodes is the recorded action (float32 storage), and a replay from the
    recording seed starts where the recording starts and repeats its first steps."""
    path = os.path.join(DATA_DIR, f"{env_id}.npz")
    if not os.path.exists(path):
        pytest.fail(f"{path} is not shipped")
    env = make_env(env_id)
    d = load_demos(path, env=env)
    a = read_demo_file(path)
    assert d.num_trajs >= 50
    assert d.expert_return > d.random_return
    pol, meta = policy_from_arrays(a, prefix="expert/")
    assert meta["env_id"] == env_id
    lo, hi = env.action_space.low, env.action_space.high
    s0, s2 = a["episode_starts"][0], a["episode_starts"][2]
    obs, act = a["obs"][s0:s2].astype(np.float64), a["actions"][s0:s2].astype(np.float64)
    np.testing.assert_allclose(np.clip(pol.mean(pol.obs_norm(obs)), lo, hi), act, rtol=0, atol=1e-5)
    # the recording env was seeded once; episodes follow one another
    meta = json.loads(str(a["meta"]))
    rec_seed = meta.get("record_seed", meta["seed"] + RECORD_SEED_OFFSET)
    _, _, (ep,) = run_episodes(make_env(env_id, seed=rec_seed), pol, 1, deterministic=True, record=True)
    n = min(REPLAY_STEPS, len(ep["obs"]), a["ep_lengths"][0])
    np.testing.assert_allclose(ep["obs"][:n], obs[:n], rtol=1e-4, atol=1e-4)
