"""--obs-norm: whether the observation statistics follow the learner for the whole run ('running'),
only its first 10 iterations ('frozen', the authors' code), or those and the expert's states at an
equal share ('frozen_expert'), from the command line to the record."""
import json

import numpy as np
import pytest

from wdail_np.cli import main as cli_main
from wdail_np.experiments.grids import EXPERIMENTS
from wdail_np.experiments.records import config_from_record, LEGACY, recorded_obs_norm
from wdail_np.experiments.resume import saved_setting
from wdail_np.experiments.results import observation_views
from wdail_np.experiments.sweep import command_line, grid, grid_settings, sweep_main
from wdail_np.experiments.train import train_main
from wdail_np.imitation.config import DEFAULT_OBS_NORM, expert_obs_count, ImitationConfig, OBS_NORMS
from wdail_np.imitation.wdail import train
from wdail_np.rl.training import Hooks
from wdail_np.rl.config import PPOConfig
from wdail_np.io.checkpoint import load_checkpoint


def test_each_name_is_one_field_that_reads_back_from_a_record_old_or_new():
    assert OBS_NORMS == ("running", "frozen", "frozen_expert", "frozen_critic_expert") and ImitationConfig().freeze_obs_after == 10
    for name in OBS_NORMS:
        record = ImitationConfig(obs_norm=name).to_dict()
        assert record["obs_norm"] == name and saved_setting(record, "obs_norm") == name
        assert config_from_record(record).obs_norm == name
    # a record from before obs_norm said it in three fields (absent flags: False)
    old = {(None, False, False): "running", (10, False, False): "frozen", (10, True, False): "frozen_expert",
           (10, False, True): "frozen_critic_expert"}
    for (after, expert, critic_expert), name in old.items():
        record = {"algo": "wdail", "ppo": {"freeze_obs_norm_after": after}, "obs_norm_expert": expert,
                  "critic_norm_expert": critic_expert}
        assert saved_setting(record, "obs_norm") == name and config_from_record(record).obs_norm == name
    assert saved_setting({"algo": "wdail", "ppo": {"freeze_obs_norm_after": 10}}, "obs_norm") == "frozen"
    assert "obs_norm_expert" not in LEGACY and "critic_norm_expert" not in LEGACY
    # a count no name stands for is not passed off as one, and is refused as a config
    assert recorded_obs_norm({"ppo": {"freeze_obs_norm_after": 3}}) == "frozen after 3 iterations"
    assert recorded_obs_norm({"ppo": {"freeze_obs_norm_after": 3}, "obs_norm_expert": True}) == \
        "frozen after 3 iterations with the expert's states"
    assert recorded_obs_norm({"ppo": {"freeze_obs_norm_after": 3}, "critic_norm_expert": True}) == \
        "frozen after 3 iterations with the expert's states in the critic's"
    with pytest.raises(ValueError, match="frozen after 200 iterations: no --obs-norm"):
        config_from_record({"env_id": "Hopper-v5", "ppo": {"freeze_obs_norm_after": 200}})
    assert saved_setting({"algo": "bc", "ppo": {"freeze_obs_norm_after": 10}}, "obs_norm") is None
    d = ImitationConfig()
    assert d.obs_norm == DEFAULT_OBS_NORM == "frozen_critic_expert"
    assert expert_obs_count(d) == 10 * 2048  # the expert's states count as the learner's before the freeze
    assert expert_obs_count(ImitationConfig(obs_norm="frozen")) == 0
    with pytest.raises(ValueError, match="--obs-norm"):
        ImitationConfig(obs_norm="sideways")


@pytest.mark.parametrize("expert", [False, True])
def test_frozen_expert_statistics_hold_the_expert_and_the_learner_at_equal_shares(expert):
    ppo = PPOConfig(rollout_steps=64, minibatch_size=32, epochs=1, norm_reward=True)
    cfg = ImitationConfig(env_id="InvertedPendulum-v5", num_trajs=2, steps=12 * 64, warmup_iters=0, critic_epochs=1,
                          eval_every=10 ** 6, eval_episodes=1, obs_norm="frozen_expert" if expert else "frozen", ppo=ppo)
    n = cfg.freeze_obs_after * 64  # the learner's states the statistics take in: those of the first 10 rollouts
    taken = []

    def started(run):  # before any rollout
        norm, expert_obs = run.agent.policy.obs_norm, run.demos.obs
        if expert:  # the expert's states alone, counted as the 10 rollouts to come
            c, mu = 1e-4 + n, expert_obs.mean(axis=0)  # merged with the prior: count 1e-4 at mean 0, variance 1
            assert np.isclose(norm.rms.count, c) and np.allclose(norm.rms.mean, n * mu / c, rtol=1e-12)
            assert np.allclose(norm.rms.var, (1e-4 + n * expert_obs.var(axis=0) + 1e-4 * n / c * mu ** 2) / c,
                               rtol=1e-12)
        else:
            assert norm.rms.count < 1e-3 and np.all(norm.rms.mean == 0)
        update = norm.update
        norm.update = lambda obs, count=None: (taken.append(np.array(obs)) if not norm.frozen else None,
                                               update(obs, count))

    run = train(cfg, hooks=Hooks(started=started))
    norm, expert_obs = run.agent.policy.obs_norm, run.demos.obs
    learner = np.concatenate(taken)
    assert norm.frozen and len(learner) == n  # 10 rollouts taken in, then frozen
    # the moments of every state taken in, the expert's counted n times their mean and variance
    # (and the prior: count 1e-4 at mean 0, variance 1)
    w = n * expert
    count = 1e-4 + w + len(learner)
    mean = (w * expert_obs.mean(axis=0) + learner.sum(axis=0)) / count
    second = (1e-4 + w * (expert_obs.var(axis=0) + expert_obs.mean(axis=0) ** 2) + (learner ** 2).sum(axis=0)) / count
    assert np.isclose(norm.rms.count, count)
    assert np.allclose(norm.rms.mean, mean, rtol=1e-9, atol=1e-12)
    assert np.allclose(norm.rms.var, second - mean ** 2, rtol=1e-9, atol=1e-12)


def test_frozen_critic_expert_gives_the_critic_the_expert_share_and_leaves_the_policy_frozen():
    ppo = PPOConfig(rollout_steps=64, minibatch_size=32, epochs=1, norm_reward=True)
    common = dict(env_id="InvertedPendulum-v5", num_trajs=2, steps=12 * 64, warmup_iters=0, critic_epochs=1,
                  eval_every=10 ** 6, eval_episodes=1, ppo=ppo)
    first = []  # the plain run's statistics after its first rollout
    plain = train(ImitationConfig(**common, obs_norm="frozen"),
          hooks=Hooks(iteration=lambda run, row: first.append((run.agent.policy.obs_norm.rms.mean.copy(), run.agent.policy.obs_norm.rms.var.copy())) if not first else None))
    seen = []  # the critic's inputs, each iteration

    def started(run):
        fit = run.adversary.fit
        run.adversary.fit = lambda x_E, x_pi, *a, **k: (seen.append((x_E, x_pi)), fit(x_E, x_pi, *a, **k))[1]

    def iteration(run, row):
        i = row["iteration"] - 1
        w = run.cfg.freeze_obs_after * 64
        mu_E, var_E = run.demos.obs.mean(axis=0), run.demos.obs.var(axis=0)
        p, c = run.agent.policy.obs_norm.rms, run.critic_norm().rms
        if i == 0:  # the same first rollout: the policy's statistics are the plain run's, no expert in them
            assert np.array_equal(p.mean, first[0][0]) and np.array_equal(p.var, first[0][1])
        assert np.isclose(p.count, 1e-4 + 64 * min(i + 1, run.cfg.freeze_obs_after))  # the learner's only, frozen after 10
        # the critic's: the policy's moments and the expert's, counted w times
        count = p.count + w
        mean = (p.count * p.mean + w * mu_E) / count
        var = (p.count * (p.var + p.mean ** 2) + w * (var_E + mu_E ** 2)) / count - mean ** 2
        assert np.isclose(c.count, count) and np.allclose(c.mean, mean, rtol=1e-9, atol=1e-12)
        assert np.allclose(c.var, var, rtol=1e-9, atol=1e-12) and not np.allclose(c.var, p.var, rtol=1e-3)
        x_E, x_pi = seen[-1]
        assert np.array_equal(x_E[:, :4], run.critic_norm()(run.demos.obs)) and x_pi.shape[1] == x_E.shape[1]
        assert np.array_equal(run.expert_inputs(), x_E)

    run = train(ImitationConfig(**common, obs_norm="frozen_critic_expert"), hooks=Hooks(started, iteration))
    assert len(seen) == 12
    assert run.critic_norm().frozen and run.agent.policy.obs_norm.frozen
    assert run.critic_expert_count == run.cfg.freeze_obs_after * 64 and plain.critic_expert_count == 0
    assert plain.critic_norm() is plain.agent.policy.obs_norm


def test_with_states_is_the_update_on_a_copy():
    from wdail_np.rl.normalizers import ObsNormalizer
    rng = np.random.default_rng(3)
    a, b = rng.normal(2.0, 3.0, (50, 3)), rng.normal(-1.0, 0.5, (7, 3))
    norm = ObsNormalizer(3, clip=4.0)
    norm.update(a)
    before = norm.state_dict()
    merged = norm.with_states(b, count=40)
    for k, v in norm.state_dict().items():  # the original is unchanged
        assert np.array_equal(v, before[k]), k
    ref = ObsNormalizer(3, clip=4.0)
    ref.update(b, count=40)
    ref.update(a)
    assert merged.frozen and merged.clip == 4.0 and np.isclose(merged.rms.count, ref.rms.count)
    assert np.allclose(merged.rms.mean, ref.rms.mean, rtol=1e-12) and np.allclose(merged.rms.var, ref.rms.var, rtol=1e-12)
    merged.update(a)  # frozen: a later update changes nothing
    assert np.allclose(merged.rms.mean, ref.rms.mean, rtol=1e-12)


def test_a_grid_passes_obs_norm_to_the_adversarial_runs_only(tmp_path):
    runs = dict(grid(["Hopper-v5"], ["wdail", "gail", "bc"], ["exp"], [1], [0], 1000, str(tmp_path), obs_norm="running"))
    flags = {f.rsplit("/", 1)[1]: a for f, a in runs.items()}
    assert flags["wdail-exp-n1-s0"][-2:] == ["--obs-norm", "running"] and flags["gail-n1-s0"][-2:] == ["--obs-norm", "running"]
    assert "--obs-norm" not in flags["bc-n1-s0"]
    assert grid_settings(flags["wdail-exp-n1-s0"])["obs_norm"] == "running"
    assert command_line(["Hopper-v5"], ["wdail"], ["exp"], [1], [0], 1000, 2, "o", obs_norm="frozen").endswith(
        "--obs-norm frozen")


def test_the_experiments_grids_pin_the_statistics_they_were_run_with():
    for exp in EXPERIMENTS.values():
        assert all(g["obs_norm"] == "frozen" for g in exp["grids"])
        assert all(c.endswith("--obs-norm frozen --num-envs 1") for c in exp["commands"])
        assert all(g["num_envs"] == 1 for g in exp["grids"])  # one rollout stream, as they ran


@pytest.mark.parametrize("argv, message", [
    (["--algo", "wdail", "--obs-norm", "sideways"], "--obs-norm"),
    (["--algo", "bc", "--obs-norm", "running"], "bc has no --obs-norm"),
])
def test_bad_obs_norm_is_refused_before_anything_is_written(tmp_path, capsys, argv, message):
    out = tmp_path / "run"
    try:
        code = cli_main(["train", "--env", "InvertedPendulum-v5", "--steps", "2048", "--out", str(out), *argv])
    except SystemExit as e:  # argparse refuses a name that is not a choice
        code = e.code
    assert code != 0 and message in capsys.readouterr().err and not out.exists()
    with pytest.raises(ValueError, match="--obs-norm"):  # the same check from Python
        train_main("wdail", "InvertedPendulum-v5", str(out), steps=2048, obs_norm="sideways")
    assert not out.exists()


def test_a_sweep_refuses_a_finished_run_made_with_the_other_statistics(tmp_path):
    out = tmp_path / "grid"
    with pytest.raises(ValueError, match="--obs-norm"):  # a name that is none, before any run starts
        sweep_main(["InvertedPendulum-v5"], ["wdail"], ["exp"], [1], [0], 2048, 1, str(out), obs_norm="sideways")
    assert not out.exists()
    _, argv = grid(["InvertedPendulum-v5"], ["wdail"], ["exp"], [1], [0], 2048, str(out), obs_norm="running")[0]
    (out / "InvertedPendulum-v5" / "wdail-exp-n1-s0").mkdir(parents=True)
    cfg = ImitationConfig(env_id="InvertedPendulum-v5", num_trajs=1, steps=2048, obs_norm="frozen").to_dict()
    cfg["subsample"] = int(grid_settings(argv)["subsample"])
    (out / "InvertedPendulum-v5" / "wdail-exp-n1-s0" / "config.json").write_text(json.dumps(cfg))
    (out / "InvertedPendulum-v5" / "wdail-exp-n1-s0" / "summary.json").write_text("{}")
    with pytest.raises(ValueError, match="--obs-norm frozen \\(the grid has running\\)"):
        sweep_main(["InvertedPendulum-v5"], ["wdail"], ["exp"], [1], [0], 2048, 1, str(out), obs_norm="running")


@pytest.mark.slow
@pytest.mark.parametrize("obs_norm, frozen, updates", [("running", False, 12), ("frozen", True, 10),
                                                       ("frozen_expert", True, 20), ("frozen_critic_expert", True, 10)])
def test_obs_norm_reaches_the_statistics_and_the_record(tmp_path, capsys, obs_norm, frozen, updates):
    out = tmp_path / "run"
    assert cli_main(["train", "--algo", "wdail", "--env", "InvertedPendulum-v5", "--steps", str(12 * 2048),
                     "--eval-every", str(12 * 2048), "--eval-episodes", "1", "--obs-norm", obs_norm,
                     "--out", str(out)]) == 0
    record = json.load(open(out / "config.json"))
    assert record["obs_norm"] == obs_norm and "freeze_obs_norm_after" not in record["ppo"]
    state, _, _ = load_checkpoint(str(out / "checkpoint.npz"))
    norm = {k.rsplit("/", 1)[1]: v for k, v in state.items() if "obs_norm/" in k}
    assert bool(norm["frozen"]) == frozen
    assert np.isclose(float(norm["count"]), updates * 2048, atol=1e-3)  # the rollouts the statistics took in (and the expert's share)
    policy_view, critic_view = observation_views(str(out))  # what a reader of the run folder rebuilds
    assert np.array_equal(policy_view.rms.mean, norm["mean"]) and (critic_view is policy_view) == (obs_norm != "frozen_critic_expert")
    if obs_norm == "frozen_critic_expert":  # the policy's statistics with the run's expert picks at 10 rollouts' weight
        assert np.isclose(critic_view.rms.count, float(norm["count"]) + 10 * 2048) and critic_view.frozen
    capsys.readouterr()
    other = "frozen" if obs_norm == "running" else "running"
    assert cli_main(["train", "--resume", str(out), "--obs-norm", other]) != 0  # a resume cannot change it
    err = capsys.readouterr().err
    assert "--obs-norm" in err and other in err, err
