"""The notebooks' helpers in the package: data sets and exercise checks."""
from __future__ import annotations

import numpy as np
import pytest

from wdail_np.teaching.datasets import noisy_sine
from wdail_np.teaching.exercises import check_gradient_answer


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


def test_exercise_check_reports_open_stub(capsys):
    z = np.random.default_rng(1).standard_normal(3)
    assert check_gradient_answer("ex", None, lambda: float(np.sum(z ** 2)), z) is None
    assert "not attempted" in capsys.readouterr().out


def test_exercise_check_accepts_the_solutions_of_chapter_1():
    """The solutions printed in notebook 01 pass their checks."""
    rng = np.random.default_rng(2)
    z_ex, dy_ex = 2.0 * rng.standard_normal((4, 3)), rng.standard_normal((4, 3))
    s = 1 / (1 + np.exp(-z_ex))
    dz_ex = dy_ex * s * (1 - s)
    assert check_gradient_answer("1.1", dz_ex, lambda: 1.0 / (1.0 + np.exp(-z_ex)), z_ex, dout=dy_ex) <= 1e-6
    p_ex, t_ex = rng.standard_normal((5, 2)), rng.standard_normal((5, 2))
    dp_ex = 2 * (p_ex - t_ex) / len(p_ex)
    assert check_gradient_answer("1.2", dp_ex, lambda: np.sum((p_ex - t_ex) ** 2) / len(p_ex), p_ex) <= 1e-6


def test_exercise_check_rejects_wrong_answers():
    rng = np.random.default_rng(3)
    p, t = rng.standard_normal((5, 2)), rng.standard_normal((5, 2))
    f = lambda: np.sum((p - t) ** 2) / len(p)
    with pytest.raises(AssertionError, match="relative error"):
        check_gradient_answer("mean over all elements", 2 * (p - t) / p.size, f, p)
    with pytest.raises(AssertionError, match="shape"):
        check_gradient_answer("wrong shape", np.zeros(5), f, p)
