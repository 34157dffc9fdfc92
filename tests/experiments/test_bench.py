"""The bench command runs and reports every number it promises (its speed is measured, not tested)."""
import pytest

from wdail_np.experiments.bench import bench


@pytest.mark.slow
def test_bench_reports_rates_and_breakdown():
    r = bench("InvertedPendulum-v5", iterations=1, raw_steps=2000)
    for k in ("raw_env_steps_per_second", "ppo_env_steps_per_second", "wdail_env_steps_per_second", "ratio"):
        assert r[k] > 0, k
    assert set(r["breakdown_seconds"]) == {"rollout", "critic", "ppo"}
    assert abs(sum(r["breakdown_share"].values()) - 1.0) < 0.05
