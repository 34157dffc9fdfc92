"""PPO: hand-written loss gradients, GAE, the rollout's termination/truncation handling, and a
short learning test on InvertedPendulum-v5."""
import numpy as np
import pytest

from wdail_np.rl.rollout import Runner, Streams, gae
from wdail_np.rl.envs import make_env
from wdail_np.checks.gradcheck import TOLERANCE
from wdail_np.rl.ppo import PPO, ppo_loss_and_grads
from wdail_np.rl.config import PPOConfig
from wdail_np.checks.ppo import _check, ppo_problem


@pytest.mark.parametrize("clip_value_loss", [True, False])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ppo_loss_gradients(seed, clip_value_loss):
    rng = np.random.default_rng(seed)
    pol, vnet, vparams, mb, cfg = ppo_problem(np.random.default_rng(seed), clip_value_loss=clip_value_loss)
    clip_active, value_clip_active = branches(pol, vnet, vparams, mb, cfg)
    assert 0 < clip_active.sum() < len(clip_active), "the problem must mix clipped and unclipped samples"
    if clip_value_loss:
        assert 0 < value_clip_active.sum() < len(value_clip_active), "both value-loss branches must be taken"
    errs = _check(rng, clip_value_loss)
    every = {f"pi/{k}" for k in pol.params} | {f"vf/{k}" for k in vparams}
    assert set(errs) == every, "every parameter is checked (a forgotten gradient counts as an error)"
    assert max(errs.values()) <= TOLERANCE, errs


def branches(pol, vnet, vparams, mb, cfg):
    """Per sample: is the surrogate's clip active (min picks the clipped term: zero gradient), and
    is the value clip active (the clipped term is the larger and V is outside V_old ± ε)?"""
    r = np.exp(pol.log_prob(mb["obs_n"], mb["actions"]) - mb["logp_old"])
    a = mb["adv"]
    clip_active = r * a > np.clip(r, 1 - cfg.clip, 1 + cfg.clip) * a
    v = vnet.predict(vparams, mb["obs_n"])[:, 0]
    v_clip = mb["values_old"] + np.clip(v - mb["values_old"], -cfg.clip, cfg.clip)
    value_clip_active = (v_clip - mb["returns"]) ** 2 > (v - mb["returns"]) ** 2
    return clip_active, value_clip_active


def test_ppo_update_moves_every_parameter():
    """One PPO update on a short real rollout changes every array the optimiser holds: the policy
    mean net, the log-std and the value net (a gradient left at zero would leave one as it was)."""
    cfg = PPOConfig(rollout_steps=64, minibatch_size=32, epochs=1, hidden=(8, 8))
    rng = np.random.default_rng(0)
    agent = PPO(4, 1, cfg, rng, total_iters=10)
    ro = agent.collect(Streams("InvertedPendulum-v5", 1, 0, cfg.rollout_steps))
    before = {k: v.copy() for k, v in agent.all_params().items()}
    agent.update(ro, rng.standard_normal(cfg.rollout_steps), rng)
    assert {"pi/log_std", "vf/W0", "pi/W0"} <= set(before)
    unchanged = [k for k, v in agent.all_params().items() if np.array_equal(v, before[k])]
    assert not unchanged, unchanged


def test_clipped_samples_have_zero_surrogate_gradient():
    pol, vnet, vparams, mb, cfg = ppo_problem(np.random.default_rng(3))
    cfg.ent_coef = 0.0
    mb["adv"] = np.abs(mb["adv"]) + 0.1                          # Â > 0 ...
    mb["logp_old"] = pol.log_prob(mb["obs_n"], mb["actions"]) - 1.0  # ... and r = e ≫ 1 + ε
    m, grads = ppo_loss_and_grads(pol, vnet, vparams, mb, cfg)
    assert m["clip_frac"] == 1.0
    for k, g in grads.items():
        if k.startswith("pi/"):
            assert np.all(g == 0.0), k
    # one unclipped sample brings the gradient back
    mb["logp_old"][0] = pol.log_prob(mb["obs_n"][:1], mb["actions"][:1])[0]
    _, grads = ppo_loss_and_grads(pol, vnet, vparams, mb, cfg)
    assert np.any(grads["pi/W0"] != 0.0)


def naive_gae(rewards, values, next_values, terminated, truncated, gamma, lam):
    """O(T²) reference: Â_t = Σ_k (γλ)^k δ_{t+k}, summed until the episode ends."""
    T = len(rewards)
    deltas = rewards + gamma * (1 - terminated) * next_values - values
    adv = np.zeros(T)
    for t in range(T):
        for k in range(t, T):
            adv[t] += (gamma * lam) ** (k - t) * deltas[k]
            if terminated[k] or truncated[k]:
                break
    return adv


@pytest.mark.parametrize("seed", range(5))
def test_gae_matches_naive_reference(seed):
    rng = np.random.default_rng(seed)
    T = 60
    r, v, nv = rng.standard_normal(T), rng.standard_normal(T), rng.standard_normal(T)
    ends = rng.random(T)
    terminated = ends < 0.08
    truncated = (ends > 0.92) & ~terminated
    assert terminated.any() and truncated.any()
    adv, ret = gae(r, v, nv, terminated, truncated, 0.97, 0.9)
    np.testing.assert_allclose(adv, naive_gae(r, v, nv, terminated.astype(float), truncated, 0.97, 0.9),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ret, adv + v)


def test_gae_bootstraps_on_truncation_not_termination():
    r = np.zeros(2); v = np.zeros(2); nv = np.array([5.0, 5.0])
    adv_trunc, _ = gae(r, v, nv, np.array([False, False]), np.array([True, True]), 0.9, 1.0)
    adv_term, _ = gae(r, v, nv, np.array([True, True]), np.array([False, False]), 0.9, 1.0)
    np.testing.assert_allclose(adv_trunc, [4.5, 4.5])
    np.testing.assert_allclose(adv_term, [0.0, 0.0])


def test_runner_keeps_true_final_observation_on_truncation():
    env = make_env("InvertedPendulum-v5", seed=0, max_episode_steps=5)
    from wdail_np.rl.policy import GaussianPolicy
    pol = GaussianPolicy(4, 1, (8,), rng=np.random.default_rng(0), log_std_init=-5.0)
    ro = Runner(env, np.random.default_rng(0)).collect(pol, 12)
    assert ro.truncated[4] and ro.truncated[9] and not ro.terminated[:10].any()
    assert ro.truncated[11] and not ro.truncated[10]  # the rollout's end: bootstrapped there too
    assert not np.allclose(ro.next_obs[4], ro.obs[5]), "next_obs at a truncation must be the final obs"
    np.testing.assert_allclose(ro.next_obs[:4], ro.obs[1:5])
    assert ro.episode_lengths == [5, 5]


def test_runner_marks_termination():
    env = make_env("InvertedPendulum-v5", seed=0)
    from wdail_np.rl.policy import GaussianPolicy
    pol = GaussianPolicy(4, 1, (8,), rng=np.random.default_rng(0), log_std_init=1.0)
    ro = Runner(env, np.random.default_rng(0)).collect(pol, 200)
    assert ro.terminated.any() and not ro.truncated[:-1].any()
    assert ro.truncated[-1] != ro.terminated[-1]  # the last step ends the rollout: one or the other
    assert not (ro.terminated & ro.truncated).any()


def test_actions_are_clipped_for_the_env_but_stored_unclipped():
    env = make_env("InvertedPendulum-v5", seed=0)
    from wdail_np.rl.policy import GaussianPolicy
    pol = GaussianPolicy(4, 1, (8,), rng=np.random.default_rng(0), log_std_init=2.0)  # σ ≈ 7.4 > bound 3
    ro = Runner(env, np.random.default_rng(0)).collect(pol, 100)
    assert np.abs(ro.actions).max() > env.action_space.high[0]


@pytest.mark.slow
def test_ppo_learns_inverted_pendulum():
    """From a fixed seed in ~60k steps (about 20 s), the best evaluated policy, which the run keeps,
    balances: mean return ≥ 900 over 5 fresh episodes. The last policy is not asked for: progress on
    InvertedPendulum is not monotone, and a policy that balanced for 1000 steps can dip in the next
    iteration."""
    import copy

    from wdail_np.rl.evaluation import evaluate_policy
    from wdail_np.rl.env_reward import train_ppo
    agent, best, rows, info = train_ppo("InvertedPendulum-v5", 61_440, 0, PPOConfig(), eval_every=10_240,
                                        eval_episodes=5, log=lambda s: None)
    assert info["best_eval_return"] >= 900, info
    kept = copy.deepcopy(agent.policy)
    kept.load_state_dict(best)
    ev = evaluate_policy("InvertedPendulum-v5", kept, episodes=5, seed=123)
    assert ev["mean_return"] >= 900, ev
    assert {"policy_loss", "value_loss", "entropy", "approx_kl", "clip_frac", "explained_variance"} <= set(rows[-1])


@pytest.mark.slow
def test_expert_run_resumed_from_its_checkpoint_equals_the_uninterrupted_run(tmp_path, monkeypatch):
    """The expert's PPO loop is the imitation runs' loop: stopped after a checkpoint and run again,
    it continues exactly (simulator state included): same curve, same parameters."""
    from wdail_np.rl import env_reward
    from wdail_np.rl.training import Checkpoints

    cfg = PPOConfig(rollout_steps=256, minibatch_size=64, epochs=2)
    args = ("InvertedPendulum-v5", 256 * 6, 0, cfg)
    kw = dict(eval_every=512, eval_episodes=2, checkpoint_every=2, log=lambda *_: None)
    agent_a, best_a, rows_a, _ = env_reward.train_ppo(*args, ckpt_path=str(tmp_path / "a.npz"), **kw)

    class Killed(Exception):
        pass

    after = Checkpoints.iteration

    def stop_after_4(self, run, row):  # the process dies right after iteration 4's checkpoint
        after(self, run, row)
        if run.iterations_done == 4:
            raise Killed

    monkeypatch.setattr(Checkpoints, "iteration", stop_after_4)
    with pytest.raises(Killed):
        env_reward.train_ppo(*args, ckpt_path=str(tmp_path / "b.npz"), **kw)
    monkeypatch.undo()
    agent_b, best_b, rows_b, _ = env_reward.train_ppo(*args, ckpt_path=str(tmp_path / "b.npz"), **kw)

    drop = ("wall_seconds", "steps_per_second")
    np.testing.assert_equal([{k: v for k, v in r.items() if k not in drop} for r in rows_a],
                            [{k: v for k, v in r.items() if k not in drop} for r in rows_b])  # NaN == NaN here
    for k, v in agent_a.state_dict().items():
        np.testing.assert_array_equal(v, agent_b.state_dict()[k], err_msg=k)
    assert best_a.keys() == best_b.keys() and all(np.array_equal(best_a[k], best_b[k]) for k in best_a)
