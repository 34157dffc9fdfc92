"""Checks for the notebooks' exercises (Spinning Up style: a stub in the notebook, a check here).

A stub starts as ``None``; ``check_gradient_answer`` then prints that the exercise is still open
and returns ``None``, so a notebook runs top to bottom before anyone has attempted it. Once the
stub holds an answer, the check compares it with central finite differences of the function it
is meant to differentiate and raises ``AssertionError`` (printing both arrays) if it is wrong.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..nn.gradcheck import numerical_gradient, numerical_vjp, rel_error, TOLERANCE


def check_gradient_answer(name: str, answer, f: Callable[[], np.ndarray], x: np.ndarray,
                          dout: np.ndarray | None = None, tol: float = TOLERANCE) -> float | None:
    """Compare a hand-derived gradient ``answer`` with the numerical one.

    ``f`` takes no arguments and reads ``x``. With ``dout`` the reference is the
    vector-Jacobian product Σ dout ⊙ ∂f/∂x (f array-valued); without it, f is a scalar and the
    reference is ∂f/∂x. Returns the relative error, or ``None`` if ``answer`` is still ``None``.
    """
    if answer is None:
        print(f"{name}: not attempted yet (replace the None in the stub with your answer)")
        return None
    answer = np.asarray(answer, dtype=np.float64)
    assert x.dtype == np.float64, f"{name}: finite differences need float64 inputs, got {x.dtype}"
    ref = numerical_gradient(f, x) if dout is None else numerical_vjp(f, x, dout)
    assert answer.shape == ref.shape, f"{name}: answer has shape {answer.shape}, expected {ref.shape}"
    err = rel_error(answer, ref)
    assert err <= tol, (f"{name}: relative error {err:.2e} > {tol:.0e}\n"
                        f"your answer:\n{answer}\nnumerical gradient:\n{ref}")
    print(f"{name}: correct, relative error {err:.2e}")
    return err
