"""The default that works on every seed: the shape of the standardised critic output, consistent
expert data, a normalised score for any demo file, the best policy kept."""
import json

import numpy as np
import pytest

from wdail_np.experiments.run_files import is_new_best
from wdail_np.experiments.train import train_main
from wdail_np.experiments.weak_pick import baselines_arrays, shipped_episodes
from wdail_np.imitation.demos import load_demos, shipped_demos_path, spread_warning
from wdail_np.experiments.experts import QUALITY_FRAC, consistent_episodes, expert_main, expert_quality
from wdail_np.imitation.rewards import compute_reward, REWARD_INPUTS, reward_input
from wdail_np.experiments.records import config_from_record, LEGACY
from wdail_np.imitation.config import ImitationConfig
from wdail_np.rl.policy import load_policy
from wdail_np.io.files import read_npz

quiet = dict(log=lambda s: None)


def test_reward_input_raw_is_d_and_standardized_has_mean_0_std_1():
    d = np.random.default_rng(0).normal(-16.0, 5.0, size=2048)
    assert np.array_equal(reward_input(d, "raw"), d)
    x = reward_input(d, "standardized")
    assert abs(x.mean()) < 1e-12 and abs(x.std() - 1.0) < 1e-6
    assert np.array_equal(np.argsort(x), np.argsort(d))  # the order of D is kept
    assert np.all(np.isfinite(reward_input(np.full(7, 3.0), "standardized")))  # constant D: x = 0, not NaN
    with pytest.raises(ValueError, match="unknown reward input 'cubic'"):
        reward_input(d, "cubic")
    assert REWARD_INPUTS == ("standardized", "raw")


def test_standardized_reward_ignores_the_critics_offset_and_scale():
    """A WGAN critic is defined up to an additive constant (and its scale is a distance): the
    standardised reward is the same for D and a·D + c, a > 0; the raw e^D is not."""
    d = np.random.default_rng(1).normal(size=500)
    for shape in ("exp", "sigmoid", "linear"):
        r1 = compute_reward(shape, reward_input(d, "standardized"))
        r2 = compute_reward(shape, reward_input(7.0 * d - 19.0, "standardized"))
        assert np.allclose(r1, r2, rtol=1e-6, atol=1e-9)  # up to the 1e-8 guard in the std
    assert not np.allclose(compute_reward("exp", d), compute_reward("exp", d - 19.0))


def test_config_default_and_legacy_records():
    assert ImitationConfig().reward_input == "standardized" and ImitationConfig().critic_loss == "wd"
    assert ImitationConfig(algo="gail").reward_input == "raw"  # GAIL reads the discriminator's logit as is
    with pytest.raises(ValueError, match="unknown reward input"):
        ImitationConfig(reward_input="clipped")
    old = ImitationConfig().to_dict()
    del old["reward_input"]  # a run recorded before the option existed shaped the raw D
    assert LEGACY["reward_input"] == "raw" and config_from_record(old).reward_input == "raw"
    new = ImitationConfig(reward_input="standardized").to_dict()
    assert config_from_record(new).reward_input == "standardized"


def test_consistent_episodes_drop_the_weak_ones_to_a_fixed_point():
    r = np.array([5300.0, 5400.0, -64.0, 3277.0, 5350.0, 5280.0])
    keep = consistent_episodes(r)
    assert keep.tolist() == [True, True, False, False, True, True]
    assert r[keep].min() >= QUALITY_FRAC * r[keep].mean()
    assert consistent_episodes(np.full(5, 1000.0)).all()


def test_expert_quality_counts_falls_and_weak_episodes():
    q = expert_quality(np.array([100.0, 100.0, 50.0, 100.0]), np.array([False, True, False, False]))
    assert q["failure_rate"] == 0.5 and q["terminated_early"] == 1
    assert (q["return_min"], q["return_median"], q["return_max"]) == (50.0, 100.0, 100.0)


@pytest.mark.parametrize("env_id", ["HalfCheetah-v5", "Walker2d-v5", "Hopper-v5", "InvertedPendulum-v5"])
def test_every_shipped_episode_is_at_least_0_9_of_the_shipped_mean(env_id):
    a = read_npz(shipped_demos_path(env_id))
    r = a["ep_returns"]
    assert r.min() >= 0.9 * r.mean(), (env_id, r.min(), r.mean())
    assert float(a["expert_return_mean"]) == pytest.approx(r.mean())
    meta = json.loads(str(a["meta"]))
    if env_id in ("HalfCheetah-v5", "Walker2d-v5"):  # re-recorded with the rule, which the file states
        q = meta["quality"]
        assert q["episodes_checked"] == 100 and "0.9" in q["rule"] and q["rejected"] == len(q["rejected_returns"]) > 0
        assert "--from-policy" in meta["recorded_with"] and "/" not in meta["recorded_with"].split("--out ")[1][:1]


def test_spread_warning_only_when_picks_differ_a_lot():
    d = load_demos(shipped_demos_path("Hopper-v5"), 4, 20, np.random.default_rng(0))
    assert spread_warning(d) is None
    d.picked_returns = np.array([3753.0, 1421.0, 3746.0, 3747.0])
    line = spread_warning(d)
    assert line.startswith("note: the 4 picked expert trajectories differ a lot") and "1421" in line


def test_is_new_best_reads_the_rows():
    nan = float("nan")
    rows = [{"eval_return": 5.0}]
    assert is_new_best(rows)
    rows += [{"eval_return": nan}]
    assert not is_new_best(rows)
    rows += [{"eval_return": 3.0}]
    assert not is_new_best(rows)
    rows += [{"eval_return": 7.0}]
    assert is_new_best(rows)
    rows += [{"eval_return": 7.0}]  # a tie keeps the earlier policy
    assert not is_new_best(rows)


def _baselines_file(path, env_id="InvertedPendulum-v5", n=4):
    """The shipped expert's first n episodes in the OpenAI-baselines layout (no random return)."""
    np.savez(path, **baselines_arrays(shipped_episodes(env_id, n)[0]))
    return str(path)


@pytest.mark.slow
def test_a_run_keeps_its_best_policy_and_scores_any_demo_file(tmp_path):
    demos = _baselines_file(tmp_path / "baselines.npz")
    lines = []
    s = train_main("wdail", "InvertedPendulum-v5", str(tmp_path / "run"), steps=8192, seed=0, demos=demos,
                   warmup_iters=1, eval_every=2048, eval_episodes=2, log=lines.append)
    assert any("measured" in l and "random-policy return" in l for l in lines)
    assert s["random_return_measured"] and s["final_normalized_score"] is not None
    assert s["best_normalized_score"] is not None and s["random_return"] == pytest.approx(5.0, abs=5.0)
    assert s["picked_returns"] == [1000.0] * 4 and s["picked_return_mean"] == 1000.0
    rows = [json.loads(json.dumps(r)) for r in __import__("csv").DictReader(open(tmp_path / "run" / "progress.csv"))]
    evals = [(int(r["env_steps"]), float(r["eval_return"])) for r in rows if r["eval_return"] not in ("", "nan")]
    best_steps = max(evals, key=lambda e: e[1])[0]  # first of the equal maxima
    assert s["best_env_steps"] == best_steps and s["best_eval_return"] == max(e[1] for e in evals)
    _, meta = load_policy(str(tmp_path / "run" / "policy_best.npz"))
    assert meta["env_steps"] == best_steps


@pytest.mark.slow
def test_expert_from_policy_rerecords_consistent_episodes(tmp_path):
    out = tmp_path / "ip.npz"
    lines = []
    assert expert_main("InvertedPendulum-v5", None, 0, str(out), episodes=5, log=lines.append,
                       from_policy=shipped_demos_path("InvertedPendulum-v5")) == 0
    assert any(l.startswith("expert over 100 episodes: return min") and "failure rate" in l for l in lines)
    a = read_npz(str(out))
    meta = json.loads(str(a["meta"]))
    assert meta["quality"]["episodes_checked"] == 100 and len(a["ep_returns"]) == 5
    assert a["ep_returns"].min() >= 0.9 * a["ep_returns"].mean()
    assert meta["steps"] == 100000  # the training record of the source file is kept
    with pytest.raises(ValueError, match="needs --steps"):
        expert_main("InvertedPendulum-v5", None, 0, str(tmp_path / "x.npz"), **quiet)


def test_walker2d_keeps_every_expert_pair_by_default_the_other_tasks_every_20th():
    from wdail_np.imitation.config import default_subsample, ImitationConfig
    assert default_subsample("Walker2d-v5") == 1
    assert default_subsample("Hopper-v5") == default_subsample("HalfCheetah-v5") == 20
    assert ImitationConfig(env_id="Walker2d-v5").subsample == 1
    assert ImitationConfig(env_id="Hopper-v5").subsample == 20
    assert ImitationConfig(env_id="Walker2d-v5", subsample=20).subsample == 20  # an explicit choice is kept
    assert config_from_record({"env_id": "Walker2d-v5", "subsample": 20}).subsample == 20  # a saved run too
