"""Finite-difference gradient checking, usable from pytest and notebooks (after CS231n).

- ``numerical_gradient(f, x)``: ∂f/∂x of a scalar f by central differences, x changed in place.
- ``numerical_vjp(f, x, dout)``: Σ (∂f(x)/∂x) ⊙ dout for an array-valued f, i.e. the
  vector-Jacobian product that a backward pass computes from an upstream gradient ``dout``.
- ``rel_error(a, b)``: ‖a − b‖ / max(‖a‖ + ‖b‖, tiny), one number per array. A norm-wise ratio
  rather than a max over elements: an element whose true gradient is ~0 would make an
  elementwise ratio meaningless. In float64 with h = 1e-6 a correct gradient gives ~1e-9 … 1e-10.
- ``check_gradients(loss_fn, params, grads)``: worst error per parameter array.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

DEFAULT_H = 1e-6
TOLERANCE = 1e-6
ZERO_FLOOR = 1e-2
"""A floor for ``rel_error``'s denominator that compares an array whose gradient is exactly 0 in
absolute terms (``check_gradients(..., tiny=ZERO_FLOOR)``)."""


def numerical_gradient(f: Callable[[], float], x: np.ndarray, h: float = DEFAULT_H) -> np.ndarray:
    """Central difference (f(x + h e_i) − f(x − h e_i)) / 2h for every element of x.

    ``f`` takes no arguments and reads ``x`` (which is changed in place and restored).
    """
    grad = np.zeros_like(x, dtype=np.float64)
    it = np.nditer(x, flags=["multi_index"], op_flags=[["readwrite"]])
    for _ in it:
        i = it.multi_index
        old = x[i]
        x[i] = old + h
        fp = float(f())
        x[i] = old - h
        fm = float(f())
        x[i] = old
        grad[i] = (fp - fm) / (2.0 * h)
    return grad


def numerical_vjp(f: Callable[[], np.ndarray], x: np.ndarray, dout: np.ndarray, h: float = DEFAULT_H) -> np.ndarray:
    """Σ_k dout_k ∂f_k/∂x by central differences (f array-valued, reads x)."""
    return numerical_gradient(lambda: float(np.sum(f() * dout)), x, h)


def rel_error(a, b, tiny: float = 1e-12) -> float:
    """‖a − b‖ / max(‖a‖ + ‖b‖, tiny)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape, f"shapes differ: {a.shape} vs {b.shape}"
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(a) + np.linalg.norm(b), tiny))


def check_gradients(loss_fn: Callable[[], float], params: dict, grads: dict, h: float = DEFAULT_H,
                    tiny: float = 1e-12) -> dict[str, float]:
    """Relative error between ``grads[k]`` and the numerical gradient of ``loss_fn`` w.r.t.
    ``params[k]``, for every key of ``params``: a parameter that ``grads`` leaves out gets an
    error of inf (a backward pass that forgets a parameter is a bug; to check only some, pass
    only those in ``params``). ``loss_fn`` must read the arrays of ``params`` afresh.

    Keep the loss deterministic (fix any noise outside ``loss_fn``). ``tiny`` is ``rel_error``'s
    floor: an array whose true gradient is exactly 0 has finite differences of pure rounding noise
    (about 1e-9 for a loss of order 10), a relative error of 1 against an exact 0; with
    ``tiny=ZERO_FLOOR`` such an array is compared in absolute terms (noise / 1e-2 ≈ 1e-7).
    """
    unknown = sorted(set(grads) - set(params))
    if unknown:
        raise KeyError(f"gradients for parameters that params does not hold: {unknown}")
    errors = {}
    for k, x in params.items():
        errors[k] = rel_error(grads[k], numerical_gradient(loss_fn, x, h), tiny) if k in grads else float("inf")
    return errors
