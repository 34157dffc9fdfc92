"""Re-evaluation on fresh seeds (``experiments.reevaluate``): a real tiny InvertedPendulum run folder
(the shipped expert as its final policy, an untrained one as its best) scored over a few episodes."""
from __future__ import annotations

import os

import numpy as np
import pytest

from wdail_np.experiments import reevaluate as RV
from wdail_np.imitation.demos import load_demos, shipped_demos_path
from wdail_np.rl.evaluation import evaluate_policy, normalized_score
from wdail_np.io.files import read_json, write_json
from wdail_np.rl.policy import GaussianPolicy, policy_from_arrays
from wdail_np.io.files import read_npz

ENV = "InvertedPendulum-v5"


@pytest.fixture
def run(tmp_path):
    """A finished run folder of seed 3: policy.npz is the shipped expert, policy_best.npz an untrained policy."""
    folder = tmp_path / "bench" / ENV / "wdail-exp-n1-s3"
    folder.mkdir(parents=True)
    expert, _ = policy_from_arrays(read_npz(shipped_demos_path(ENV)), prefix="expert/")
    expert.save(str(folder / "policy.npz"), env_id=ENV)
    untrained = GaussianPolicy(expert.obs_dim, expert.act_dim, rng=np.random.default_rng(1))
    untrained.save(str(folder / "policy_best.npz"), env_id=ENV)
    d = load_demos(shipped_demos_path(ENV), num_trajs=1)
    write_json(str(folder / "summary.json"), {"env": ENV, "seed": 3, "final_normalized_score": 0.97,
                                              "best_normalized_score": 0.99, "random_return": d.random_return,
                                              "expert_return": d.expert_return})
    return str(folder), expert, untrained, d


def test_every_episode_is_the_package_evaluation_on_its_fresh_seed_and_a_finished_policy_is_skipped(run, tmp_path):
    folder, expert, untrained, d = run
    bench, lines = str(tmp_path / "bench"), []
    records = RV.reevaluate(bench, [folder], episodes=3, log=lines.append)
    assert [r["policy"] for r in records] == ["policy.npz", "policy_best.npz"]
    for rec, pol in zip(records, (expert, untrained)):
        want = [evaluate_policy(ENV, pol, 1, seed=RV.FRESH_SEED + k)["mean_return"] for k in range(3)]
        assert rec["returns"] == want and rec["first_seed"] == RV.FRESH_SEED and rec["episodes"] == 3
        scores = [normalized_score(x, d.random_return, d.expert_return) for x in want]
        assert rec["normalized_score"] == pytest.approx(np.mean(scores))
        assert rec["failure_rate"] == np.mean(np.asarray(scores) < 0.5)
        assert read_json(RV.record_path(bench, folder, rec["policy"])) == rec  # written, as returned
    assert records[0]["failure_rate"] == 0.0 and records[1]["failure_rate"] == 1.0  # the expert; an untrained policy
    assert records[0]["own_normalized_score"] == 0.97 and records[1]["own_normalized_score"] == 0.99
    assert RV.record_path(bench, folder, "policy_best.npz").endswith(
        os.path.join("reevaluation", ENV, "wdail-exp-n1-s3.policy_best.json"))
    assert any(line.startswith("[2/2]") and "policy_best.npz" in line for line in lines)
    assert RV.reevaluate(bench, [folder], episodes=3, log=lines.append) == []  # resumable: nothing left to score
    assert lines[-1].startswith("re-evaluation: 0 of 2 policies to score")
    expert.save(os.path.join(folder, "policy_best.npz"), env_id=ENV, env_steps=5)  # remade: the expert's arrays
    again = RV.reevaluate(bench, [folder], episodes=3, log=lines.append)
    assert [r["policy"] for r in again] == ["policy_best.npz"] and again[0]["same_episodes_as"] == "policy.npz"
    assert again[0]["returns"] == records[0]["returns"]
    assert RV.current_record(bench, folder, "policy.npz", episodes=3) == records[0]
    assert RV.current_record(bench, folder, "policy.npz", episodes=4) is None  # other seeds: not current


def test_a_best_policy_with_the_final_ones_arrays_shares_its_episodes(run, tmp_path):
    folder, expert, _, _ = run
    expert.save(os.path.join(folder, "policy_best.npz"), env_id=ENV, env_steps=999)  # other metadata only
    final, best = RV.reevaluate_run(str(tmp_path / "bench"), folder, episodes=2)
    assert best["same_episodes_as"] == "policy.npz" and best["returns"] == final["returns"]
    assert best["policy_sha256"] != final["policy_sha256"]


def test_the_fresh_seeds_avoid_every_seed_a_run_is_made_with():
    seeds = RV.fresh_seeds(4)
    assert seeds == list(range(1_000_000, 1_000_100))
    assert not set(seeds) & RV.training_seeds(4) and {4, 10_004, 20_004, 20_005, 20_001, 30_004} == RV.training_seeds(4)
    with pytest.raises(ValueError, match="meet seeds run seed 990000 trained or evaluated on"):
        RV.fresh_seeds(990_000)
    with pytest.raises(ValueError, match="--jobs must be a positive integer; got 0"):
        RV.reevaluate("x", [], jobs=0, log=lambda *a: None)


@pytest.mark.slow
def test_two_jobs_score_the_same_numbers(run, tmp_path):
    """Two worker processes give the numbers of one (a copy of the run with another seed meets the same episodes)."""
    folder, *_ = run
    one = RV.reevaluate(str(tmp_path / "a"), [folder], episodes=2, log=lambda *a: None)
    other = tmp_path / "bench" / ENV / "wdail-exp-n1-s4"
    os.makedirs(other)
    for f in ("policy.npz", "policy_best.npz", "summary.json"):
        with open(os.path.join(folder, f), "rb") as src, open(other / f, "wb") as dst:
            dst.write(src.read())
    two = RV.reevaluate(str(tmp_path / "b"), [folder, str(other)], jobs=2, episodes=2, log=lambda *a: None)
    assert len(two) == 4
    want = {r["policy"]: r["returns"] for r in one}  # every run meets the same fresh seeds
    assert all(r["returns"] == want[r["policy"]] for r in two)
