"""The robust summaries of a few seeds: IQM and its stratified-bootstrap interval."""
import numpy as np
import pytest

from wdail_np.experiments.stats import iqm, share_at_least, stratified_bootstrap_ci, summarize


def _trim_mean_25(x):
    """scipy.stats.trim_mean(x, 0.25) written out: cut int(0.25 n) from each end, then the mean."""
    x = np.sort(np.asarray(x, dtype=float))
    k = int(0.25 * x.size)
    return x[k:x.size - k].mean()


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, 10, 31])
def test_iqm_is_the_25_percent_trimmed_mean(n):
    x = np.random.default_rng(n).normal(size=n)
    assert iqm(x) == pytest.approx(_trim_mean_25(x), abs=1e-12)


def test_iqm_ignores_one_failed_and_one_lucky_seed():
    assert iqm([0.02, 0.95, 0.97, 0.99, 5.0]) == pytest.approx((0.95 + 0.97 + 0.99) / 3)
    assert iqm([1.0, 2.0, 3.0, 4.0]) == 2.5
    with pytest.raises(ValueError):
        iqm([])


def test_bootstrap_interval_contains_the_iqm_and_reproduces():
    scores = {"Hopper": [0.98, 0.02, 0.03, 0.5, 0.9], "Walker": [1.0, 1.0, 0.95, 0.97, 0.9]}
    lo, hi = stratified_bootstrap_ci(scores, reps=2000, rng=np.random.default_rng(1))
    pooled = np.concatenate(list(scores.values()))
    assert lo <= iqm(pooled) <= hi
    assert (lo, hi) == stratified_bootstrap_ci(scores, reps=2000, rng=np.random.default_rng(1))
    assert stratified_bootstrap_ci([0.7] * 5, reps=200) == pytest.approx((0.7, 0.7), abs=1e-12)  # no spread


def test_bootstrap_is_stratified_each_task_keeps_its_runs():
    # task a always 0, task b always 1: every resample keeps 3 of each, so the IQM of 6 runs is
    # always the mean of the middle 4 = 0.5; an unstratified bootstrap would move it
    lo, hi = stratified_bootstrap_ci({"a": [0.0] * 3, "b": [1.0] * 3}, reps=500, rng=np.random.default_rng(0))
    assert lo == hi == pytest.approx(0.5)


def test_summarize_reports_per_run_scores_and_share():
    s = summarize({"t": [0.1, 0.85, 0.9, 0.95]}, tau=0.8, reps=200)
    assert s["scores"] == [0.1, 0.85, 0.9, 0.95] and s["n"] == 4
    assert s["share_at_least_0.8"] == 0.75 == share_at_least([0.1, 0.85, 0.9, 0.95], 0.8)
    assert s["iqm"] == pytest.approx(0.875) and s["min"] == 0.1
    assert s["iqm_ci95"][0] <= s["iqm"] <= s["iqm_ci95"][1]
