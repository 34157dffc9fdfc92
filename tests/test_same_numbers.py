"""The default runs' numbers, kept within rounding: short Hopper runs of ``train`` (WDAIL and GAIL,
default settings with the critic in float64, two iterations; ``wdail_np.experiments.same_numbers``,
whose docstring says why float64) must write the
``progress.csv`` rows and ``policy.npz`` arrays recorded in ``tests/data/same_numbers.npz``, to a
relative ``RTOL`` that another CPU, BLAS kernel or numpy build cannot break and a real change of
behaviour does.

The bit-for-bit guard for refactoring is a developer command on one machine, outside this suite:
``python -m wdail_np.experiments.same_numbers record`` before a change, ``... check`` after. To record
the committed reading after a change that is meant to move numbers:
``python -m wdail_np.experiments.same_numbers record-committed``.
"""
import numpy as np
import pytest

from wdail_np.experiments import same_numbers as sn
from wdail_np.io.files import read_npz


@pytest.fixture(scope="module")
def now():
    return sn.all_runs()


@pytest.mark.slow
def test_the_default_runs_write_the_recorded_numbers(now):
    want = read_npz(sn.COMMITTED, "same-numbers reading")
    for name in sn.RUNS:
        assert any(k.startswith(f"{name}/") for k in want), f"{sn.COMMITTED} holds no numbers for {name}"
    d = sn.differences(now, want)
    off = {k: v for k, v in d.items() if not v <= sn.RTOL}
    assert not off, ("the run's numbers changed beyond rounding (relative, tolerance "
                     f"{sn.RTOL:.0e}): " + "; ".join(f"{k}: {v:.2e}" for k, v in sorted(off.items())[:6]))


@pytest.mark.slow
def test_a_change_of_one_setting_by_a_tenth_of_a_percent_is_caught(now):
    changed = sn.all_runs(extra=sn.CHANGES["critic lr +0.1 %"])
    s, where = sn.spread(changed, now)
    assert s > 1e4 * sn.RTOL, f"a 0.1 % change of the critic's learning rate moved the numbers by only {s:.2e} ({where})"


def test_the_comparison_can_fail():
    base = {"r/a": np.array([1.0, -2.0, np.nan]), "r/b": np.zeros((2, 2))}
    assert sn.spread(base, base)[0] == 0.0
    nudged = {**base, "r/a": np.array([1.0, -2.0 * (1 + 1e-6), np.nan])}
    assert sn.spread(nudged, base) == pytest.approx((1e-6, "r/a"))
    assert sn.spread({**base, "r/b": np.full((2, 2), 1e-30)}, base)[0] == np.inf  # against an all-zero array
    assert sn.spread({**base, "r/a": np.array([1.0, -2.0, 0.0])}, base)[0] == np.inf  # a NaN lost
    assert sn.spread({**base, "r/b": np.zeros(4)}, base)[0] == np.inf  # another shape
    with pytest.raises(ValueError, match="other columns"):
        sn.differences({"r/a": base["r/a"]}, base)
    assert sn.bit_for_bit(nudged, base) == ["r/a"]
