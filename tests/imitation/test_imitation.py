"""WDAIL, GAIL and BC end to end: learning on InvertedPendulum, output files, the CLI, and the
expert states going through the learner's normaliser."""
import json
import subprocess
import sys

import numpy as np
import pytest

from wdail_np.experiments.train import train_main
from wdail_np.imitation.config import expert_obs_count, ImitationConfig
from wdail_np.imitation.wdail import AdversarialImitation, train
from wdail_np.rl.training import Hooks

ENV = "InvertedPendulum-v5"
SUMMARY_KEYS = {"algo", "env", "reward_shape", "num_trajs", "seed", "env_steps", "wall_seconds", "steps_per_second",
                "final_eval_return", "final_normalized_score", "best_normalized_score"}
quiet = dict(log=lambda s: None)


@pytest.mark.slow
def test_wdail_learns_inverted_pendulum(tmp_path):
    """WDAIL (exp shape, 4 shipped trajectories) reaches a normalised score >= 0.9."""
    s = train_main("wdail", ENV, str(tmp_path / "w"), steps=81_920, seed=0, warmup_iters=3, eval_every=10_240,
                   eval_episodes=5, **quiet)
    assert s["final_normalized_score"] >= 0.9, s


@pytest.mark.slow
def test_gail_learns_inverted_pendulum(tmp_path):
    """GAIL (BCE discriminator with the gradient penalty, −log(1 − D)) reaches >= 0.9 on the same budget as
    WDAIL's test (1.0 in ~20 s when written). Without the penalty the discriminator saturates and the same
    run ends at 0.29, so this test caught the penalty being dropped."""
    s = train_main("gail", ENV, str(tmp_path / "g"), steps=81_920, seed=0, warmup_iters=3, eval_every=10_240,
                   eval_episodes=5, **quiet)
    assert s["final_normalized_score"] >= 0.9, s


@pytest.mark.parametrize("algo", ["gail", "bc"])
def test_gail_and_bc_run_end_to_end(tmp_path, algo):
    out = tmp_path / algo
    kw = dict(steps=4096, warmup_iters=1, warmup_epochs=2, eval_every=2048, eval_episodes=2) if algo == "gail" \
        else dict(steps=400, eval_episodes=3)
    train_main(algo, ENV, str(out), num_trajs=2, **kw, **quiet)
    for f in ("config.json", "progress.csv", "policy.npz", "summary.json"):
        assert (out / f).exists(), f
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary) and summary["algo"] == algo
    assert np.isfinite(summary["final_normalized_score"])
    if algo == "bc":  # eval_episodes reaches BC's evaluation (it used to be ignored) and its config.json
        assert json.loads((out / "config.json").read_text())["eval_episodes"] == 3


def test_one_trajectory_subsampled_runs(tmp_path):
    """1 trajectory, every 20th pair: 50 expert pairs < the critic batch of 128; no crash."""
    s = train_main("wdail", ENV, str(tmp_path / "one"), num_trajs=1, subsample=20, steps=4096, warmup_iters=1,
                   warmup_epochs=2, eval_every=4096, eval_episodes=1, **quiet)
    cfg = json.loads((tmp_path / "one" / "config.json").read_text())
    assert cfg["num_expert_pairs"] == 50
    assert SUMMARY_KEYS <= set(s) and s["env_steps"] == 4096


def test_summary_json_and_progress_columns(tmp_path):
    out = tmp_path / "w"
    train_main("wdail", ENV, str(out), steps=4096, warmup_iters=1, warmup_epochs=1, eval_every=2048, eval_episodes=1,
               **quiet)
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    header = (out / "progress.csv").read_text().splitlines()[0].split(",")
    for col in ("env_steps", "wall_seconds", "train_return", "eval_return", "normalized_score", "w_estimate", "gp",
                "policy_loss", "value_loss", "approx_kl"):
        assert col in header, col


@pytest.mark.slow
def test_evaluate_prints_json(tmp_path):
    from wdail_np.rl.policy import GaussianPolicy
    pol = GaussianPolicy(4, 1, (8,), rng=np.random.default_rng(0))
    pol.save(str(tmp_path / "policy.npz"), env_id=ENV)
    r = subprocess.run([sys.executable, "-m", "wdail_np", "evaluate", "--policy", str(tmp_path / "policy.npz"),
                        "--episodes", "2"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert {"mean_return", "std_return", "normalized_score"} <= set(out) and out["episodes"] == 2


@pytest.mark.slow
@pytest.mark.parametrize("gp_lambda", [10.0, 0.0])
def test_gail_discriminator_gets_the_penalty_it_is_given(tmp_path, gp_lambda):
    """GAIL's discriminator is penalised like the critic (λ = 10 by default); ``--gp-lambda 0`` is
    classic GAIL. The log's ``gp`` column shows which one ran, and config.json records it."""
    out = tmp_path / "g"
    argv = ["train", "--algo", "gail", "--env", ENV, "--steps", "2048", "--eval-every", "2048", "--eval-episodes", "1",
            "--out", str(out)] + ([] if gp_lambda == 10.0 else ["--gp-lambda", "0"])
    from wdail_np.cli import main
    assert main(argv) == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["gp_lambda"] == gp_lambda
    import csv
    rows = list(csv.DictReader(open(out / "progress.csv")))
    gp = float(rows[0]["gp"])
    assert (gp > 0) if gp_lambda else (gp == 0.0)
    tr = AdversarialImitation(ImitationConfig(algo="gail", env_id=ENV, gp_lambda=gp_lambda))
    tr.close()
    assert tr.adversary.gp_lambda == gp_lambda
    with pytest.raises(ValueError, match="gp_lambda"):
        ImitationConfig(algo="gail", env_id=ENV, gp_lambda=-1.0)


@pytest.mark.parametrize("critic_expert", [False, True])
def test_expert_states_go_through_the_learners_normaliser(critic_expert):
    """The critic must see norm(s_E) with the *learner's* statistics (with 'frozen_critic_expert', the
    default: those statistics with the expert's states merged in), never raw expert states."""
    cfg = ImitationConfig(env_id=ENV, steps=2048, warmup_iters=0, critic_epochs=1, eval_every=10**9, eval_episodes=1,
                          obs_norm="frozen_critic_expert" if critic_expert else "frozen")
    assert ImitationConfig(env_id=ENV).obs_norm == "frozen_critic_expert"  # the default
    seen = {}

    def started(run):  # a spy on the critic's inputs of the one iteration
        fit = run.adversary.fit

        def spy(x_expert, x_policy, rng, epochs=1, batch_size=None):
            seen["x_expert"], seen["x_policy"] = x_expert.copy(), x_policy.copy()
            return fit(x_expert, x_policy, rng, epochs=epochs, batch_size=batch_size)

        run.adversary.fit = spy

    tr = train(cfg, hooks=Hooks(started=started))
    od = tr.demos.obs.shape[1]
    norm = tr.agent.policy.obs_norm
    assert norm.rms.count > 1000  # the statistics were updated from the learner's rollout
    critic_norm = tr.critic_norm()
    assert (critic_norm is norm) != critic_expert  # the policy's own, or a merged copy
    if critic_expert:
        assert np.isclose(critic_norm.rms.count, norm.rms.count + expert_obs_count(cfg))
    np.testing.assert_allclose(seen["x_expert"][:, :od], critic_norm(tr.demos.obs))
    np.testing.assert_allclose(seen["x_expert"][:, od:], tr.demos.actions)
    assert not np.allclose(seen["x_expert"][:, :od], tr.demos.obs)  # raw states would fail here
    # the policy side goes through the same normaliser: its states, whose mean the statistics hold,
    # come out centred on the policy's statistics (0) or where the merged ones put that mean
    np.testing.assert_allclose(seen["x_policy"][:, :od].mean(axis=0), critic_norm(norm.rms.mean[None])[0], atol=1e-3)
    assert np.abs(seen["x_policy"][:, :od].mean(axis=0)).max() < 1.0 or critic_expert


@pytest.mark.slow
def test_demo_writes_curve_gif_and_summary(tmp_path):
    """The README's main job, at a tiny budget: every output it promises."""
    from wdail_np.experiments.evaluate_plot_demo import demo_main
    from wdail_np.experiments.render import rendering_available
    lines = []
    s = demo_main(out=str(tmp_path / "demo"), steps=4096, log=lines.append, gif_steps=20)  # two workers (DEMO_WORKERS)
    for f in ("learning_curve.png", "policy.npz", "progress.csv", "summary.json", "config.json"):
        assert (tmp_path / "demo" / f).exists(), f
    if rendering_available()[0]:
        assert (tmp_path / "demo" / "policy.gif").stat().st_size > 0
    assert "normalised score" in lines[-1] and s["env"] == "Hopper-v5" and s["num_trajs"] == 4
    config = json.loads((tmp_path / "demo" / "config.json").read_text())
    assert config["workers"] == 2  # the demo's default: the same result on every machine


@pytest.mark.slow
def test_evaluate_gif(tmp_path):
    from wdail_np.experiments.evaluate_plot_demo import evaluate_main
    from wdail_np.rl.policy import GaussianPolicy
    from wdail_np.experiments.render import rendering_available
    if not rendering_available()[0]:
        pytest.skip(f"no renderer: {rendering_available()[1]}")
    pol = GaussianPolicy(4, 1, (8,), rng=np.random.default_rng(0))
    pol.save(str(tmp_path / "policy.npz"), env_id=ENV)
    out = evaluate_main(str(tmp_path / "policy.npz"), episodes=1, gif=str(tmp_path / "p.gif"))
    assert out["gif"] and (tmp_path / "p.gif").stat().st_size > 0
