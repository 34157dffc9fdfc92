"""The bench command runs and reports every number it promises (its speed is measured, not tested)."""
import pytest

from wdail_np.experiments.bench import bench


@pytest.mark.slow
def test_bench_reports_rates_and_breakdown():
    r = bench("InvertedPendulum-v5", iterations=1, raw_steps=2000, workers=2)
    for k in ("raw_env_steps_per_second", "ppo_env_steps_per_second", "wdail_env_steps_per_second", "ratio"):
        assert r[k] > 0, k
    assert set(r["breakdown_seconds"]) == {"rollout", "critic", "ppo"}
    assert abs(sum(r["breakdown_share"].values()) - 1.0) < 0.05
    # the loop with 1 and 2 rollout workers, each as a ratio to the raw rate of the same run
    assert [w["workers"] for w in r["by_workers"]] == [1, 2]
    for w in r["by_workers"]:
        assert w["env_steps_per_second"] > 0 and w["ratio"] == w["env_steps_per_second"] / r["raw_env_steps_per_second"]
        assert set(w["breakdown_seconds"]) == {"rollout", "critic", "ppo"}
    assert r["by_workers"][0]["ratio"] == r["ratio"]
    assert set(r["ppo_update_us_per_env_step"]) == {"float64", "float32"}  # the learner's precision, measured
    assert all(v > 0 for v in r["ppo_update_us_per_env_step"].values())
    assert r["load_average_before"] is None or len(r["load_average_before"]) == 3
