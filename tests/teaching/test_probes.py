"""The measuring helpers of chapters 6–8 (wdail_np.teaching.probes), against naive references."""
import numpy as np
import pytest

from wdail_np.teaching.probes import (LoopProbe, action_error, adversary_signals, auc, binned_stats, nearest_distances,
                               per_step_stats, preview_advantages, run_with_probe, thinned_log)
from wdail_np.imitation.critic import Critic, Discriminator
from wdail_np.rl.policy import GaussianPolicy
from wdail_np.imitation.config import ImitationConfig
from wdail_np.imitation.wdail import AdversarialImitation, train
from wdail_np.rl.training import Hooks

ENV = "InvertedPendulum-v5"


def test_nearest_distances_matches_brute_force():
    rng = np.random.default_rng(0)
    ref = rng.standard_normal((300, 5)) * np.array([1.0, 10.0, 0.1, 3.0, 1.0]) + 2.0
    q = rng.standard_normal((77, 5)) * 4.0
    mean, std = ref.mean(axis=0), ref.std(axis=0)
    naive = np.array([np.min(np.linalg.norm((ref - x) / std, axis=1)) for x in q])
    np.testing.assert_allclose(nearest_distances(q, ref, chunk=16), naive, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(nearest_distances(q, ref, mean, std), naive, rtol=1e-9, atol=1e-9)
    d_self = nearest_distances(ref[:50], ref)  # a member of the reference is at distance 0
    assert np.all(d_self >= 0) and np.all(d_self < 1e-6)
    with pytest.raises(ValueError, match="empty"):
        nearest_distances(q, ref[:0])


def test_per_step_stats_averages_only_running_episodes():
    s = per_step_stats([np.array([1.0, 2.0, 3.0]), np.array([3.0]), np.array([5.0, 6.0])])
    np.testing.assert_array_equal(s["t"], [0, 1, 2])
    np.testing.assert_array_equal(s["alive"], [3, 2, 1])
    np.testing.assert_allclose(s["mean"], [3.0, 4.0, 3.0])
    np.testing.assert_allclose(s["q50"], [3.0, 4.0, 3.0])
    assert s["q25"][0] == 2.0 and s["q75"][0] == 4.0


def test_binned_stats_equal_counts_and_medians():
    x = np.array([5.0, 1.0, 3.0, 2.0, 4.0, 6.0, 0.0])
    y = 10 * x
    b = binned_stats(x, y, bins=3)
    np.testing.assert_array_equal(b["n"], [3, 2, 2])
    np.testing.assert_allclose(b["x"], [1.0, 3.5, 5.5])
    np.testing.assert_allclose(b["y_q50"], [10.0, 35.0, 55.0])
    assert np.all(b["y_q25"] <= b["y_q50"]) and np.all(b["y_q50"] <= b["y_q75"])
    assert binned_stats([1.0, 2.0], [0.0, 1.0], bins=10)["n"].tolist() == [1, 1]
    with pytest.raises(ValueError):
        binned_stats([], [])


def test_auc_against_all_pairs():
    rng = np.random.default_rng(1)
    pos = np.round(rng.standard_normal(40) + 0.7, 1)  # rounding makes ties
    neg = np.round(rng.standard_normal(55), 1)
    naive = np.mean([(p > n) + 0.5 * (p == n) for p in pos for n in neg])
    assert auc(pos, neg) == pytest.approx(naive, abs=1e-12)
    assert auc([2.0, 3.0], [0.0, 1.0]) == 1.0 and auc([0.0], [1.0]) == 0.0 and auc([1.0], [1.0]) == 0.5
    assert auc(pos + 100.0, neg + 100.0) == pytest.approx(naive)  # a constant shift changes nothing


def test_action_error_is_zero_for_the_same_policy_and_positive_otherwise():
    rng = np.random.default_rng(2)
    a, b = GaussianPolicy(3, 2, (8,), rng=rng), GaussianPolicy(3, 2, (8,), rng=rng)
    obs = rng.standard_normal((10, 3))
    assert np.all(action_error(a, a, obs) == 0.0)
    err = action_error(a, b, obs)
    np.testing.assert_allclose(err, np.linalg.norm(a.act(obs, deterministic=True) - b.act(obs, deterministic=True),
                                                   axis=1))
    assert err.shape == (10,) and np.all(err > 0)
    lo, hi = -0.01 * np.ones(2), 0.01 * np.ones(2)
    clipped = action_error(a, b, obs, lo, hi)
    np.testing.assert_allclose(clipped, np.linalg.norm(np.clip(a.act(obs, deterministic=True), lo, hi)
                                                       - np.clip(b.act(obs, deterministic=True), lo, hi), axis=1))
    assert np.all(clipped <= np.sqrt(2) * 0.02 + 1e-12)


@pytest.mark.parametrize("kind", [Critic, Discriminator])
def test_adversary_signals_on_separable_data(kind):
    rng = np.random.default_rng(3)
    xe, xp = rng.standard_normal((256, 2)) + 3.0, rng.standard_normal((256, 2)) - 3.0
    adv = kind(2, rng, hidden=(16, 16))
    for _ in range(200):
        adv.update(xe, xp, rng)
    shape = "exp" if kind is Critic else "gail"
    s = adversary_signals(adv, xe, xp, shape)
    assert s["gap"] == pytest.approx(s["d_expert"] - s["d_policy"]) and s["gap"] > 0
    assert s["auc"] > 0.99 and s["reward_expert"] > s["reward_policy"] > 0
    assert np.isfinite(s["grad_norm_policy"])
    if kind is Discriminator:
        assert s["accuracy"] > 0.95 and 0.0 <= s["saturated"] <= 1.0 and s["p_expert_policy"] < 0.5
    else:
        assert "accuracy" not in s


def _tiny_cfg(**kw):
    return ImitationConfig(env_id=ENV, steps=3 * 256, warmup_iters=1, warmup_epochs=2, critic_epochs=1,
                           eval_every=10 ** 9, eval_episodes=1, num_trajs=2,
                           ppo=dict(rollout_steps=256, minibatch_size=64, epochs=2, norm_reward=True), **kw)


def _plain_rows(cfg):
    """The progress rows and the run of ``train(cfg)`` without a probe."""
    rows = []
    return rows, train(cfg, hooks=Hooks(iteration=lambda run, row: rows.append(dict(row))))


@pytest.mark.parametrize("algo", ["wdail", "gail"])
def test_probe_does_not_change_the_run(algo):
    rows, plain = _plain_rows(_tiny_cfg(algo=algo))
    probe = LoopProbe()
    probed = train(_tiny_cfg(algo=algo), hooks=probe)
    assert len(probe.rows) == len(rows) == 3
    for r1, r2 in zip(rows, probe.rows):
        assert r1["w_estimate"] == r2["w_estimate"] and r1["policy_loss"] == r2["policy_loss"]
    assert probe.rollout is not None and probe.rollout.obs.shape == (256, 4)
    assert probe.fit_metrics["w_estimate"] == probe.rows[-1]["w_estimate"]
    for k, v in plain.agent.policy.params.items():
        np.testing.assert_array_equal(v, probed.agent.policy.params[k])
    for k, v in plain.adversary.params.items():
        np.testing.assert_array_equal(v, probed.adversary.params[k])
    if algo == "gail":
        assert "expert_acc" in probe.fit_metrics
    x_e, x_pi = probe.inputs()
    assert x_e.shape == (len(probed.demos), 5) and x_pi.shape == (256, 5)
    s = probe.signals()
    assert all(np.isfinite(v) for v in s.values())


def test_run_with_probe_is_the_plain_run():
    cfg = _tiny_cfg(algo="gail")
    out = run_with_probe(cfg, snapshots=(2,), log=None)
    rows, _ = _plain_rows(_tiny_cfg(algo="gail"))
    assert len(rows) == cfg.iterations
    assert [r["w_estimate"] for r in out["rows"]] == [r["w_estimate"] for r in rows]
    assert len(out["signals"]) == cfg.iterations and "fit_expert_acc" in out["signals"][0]
    assert set(out["snapshots"]) == {2} and out["snapshots"][2]["D_pi"].shape == (256,)
    assert np.isfinite(out["rows"][-1]["eval_return"])  # the last iteration evaluates


def test_preview_advantages_matches_what_update_uses():
    tr = AdversarialImitation(_tiny_cfg())
    ro = tr.agent.collect(tr.runner)
    tr.close()
    rewards = np.linspace(0.0, 2.0, ro.obs.shape[0])
    state = tr.agent.ret_norm.state_dict()
    pv = preview_advantages(tr.agent, ro, rewards)
    for k, v in tr.agent.ret_norm.state_dict().items():  # the agent's normaliser was not touched
        np.testing.assert_array_equal(v, state[k])
    a = pv["adv_normalised"]
    assert abs(a.mean()) < 1e-8 and abs(a.std() - 1.0) < 1e-6
    np.testing.assert_allclose(pv["returns"], pv["adv"] + pv["values"])
    scaled = tr.agent.ret_norm.scale(rewards, ro.dones)  # what update() does first
    np.testing.assert_array_equal(pv["rewards"], scaled)


def test_thinned_log_keeps_headers_and_every_nth_progress_line():
    lines = []
    log = thinned_log(3, lines.append)
    log("wdail on X")
    for i in range(1, 8):
        log(f"it {i} | steps ...")
    log("done: ...")
    assert lines == ["wdail on X", "it 1 | steps ...", "it 3 | steps ...", "it 6 | steps ...", "done: ..."]


def test_adversary_signals_pay_the_reward_the_run_pays():
    """With reward_in="standardized" the rewards are f((D − μ_π)/σ_π), the rollout's statistics on both sides
    (what a default WDAIL run pays); "raw" is f(D)."""
    from wdail_np.imitation.rewards import compute_reward, reward_input
    rng = np.random.default_rng(5)
    critic = Critic(3, rng, hidden=(8,))
    xe, xp = rng.standard_normal((40, 3)) + 1.0, rng.standard_normal((60, 3))
    de, dp = critic.values(xe), critic.values(xp)
    raw = adversary_signals(critic, xe, xp, "exp")
    std = adversary_signals(critic, xe, xp, "exp", "standardized")
    assert raw["reward_policy"] == pytest.approx(np.exp(dp).mean())
    assert std["reward_policy"] == pytest.approx(compute_reward("exp", reward_input(dp, "standardized")).mean())
    assert std["reward_expert"] == pytest.approx(np.exp((de - dp.mean()) / (dp.std() + 1e-8)).mean())
    assert std["reward_policy"] != pytest.approx(raw["reward_policy"])
