"""The notebooks' helpers in the package: data sets (the exercise checks: test_exercises.py)."""
from __future__ import annotations

import numpy as np
import pytest

from wdail_np.teaching.datasets import noisy_sine


def test_noisy_sine_shapes_noise_and_reproducibility():
    x, y = noisy_sine(5000, np.random.default_rng(0), noise=0.1)
    assert x.shape == y.shape == (5000, 1) and x.dtype == np.float64
    assert x.min() >= -np.pi and x.max() <= np.pi
    assert np.std(y - np.sin(x)) == pytest.approx(0.1, rel=0.05)
    x2, y2 = noisy_sine(5000, np.random.default_rng(0), noise=0.1)
    np.testing.assert_array_equal(x, x2)
    np.testing.assert_array_equal(y, y2)
    x32, _ = noisy_sine(3, np.random.default_rng(0), dtype=np.float32)
    assert x32.dtype == np.float32
