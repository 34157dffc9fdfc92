"""Functional layers with hand-written backward passes (CS231n style).

Every layer is a pair of pure functions::

    out, cache = <layer>_forward(x, ...)
    dx, grads  = <layer>_backward(dout, cache)

Parameters live in plain dicts, gradients come back keyed like the parameters, and nothing is
stored on objects. Every activation offers f, f' and f'' (the second derivative is needed by the
gradient penalty's double backprop, see ``wdail_np.imitation.double_backprop``).

Shapes: x is (N, D_in), W is (D_in, D_out), b is (D_out,).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


# --------------------------------------------------------------------------------------------
# Linear layer: z = x W + b
# --------------------------------------------------------------------------------------------
def linear_forward(x: np.ndarray, W: np.ndarray, b: np.ndarray):
    """z = x W + b.  x (N, D_in), W (D_in, D_out), b (D_out,) -> z (N, D_out)."""
    z = x @ W
    if z.dtype == np.result_type(z, b):
        z += b  # in place: the same sums as x @ W + b, one temporary array fewer
    else:
        z = z + b
    return z, (x, W)


def linear_backward(dz: np.ndarray, cache, need_dx: bool = True):
    """Adjoints of z = x W + b:  dx = dz Wᵀ,  dW = xᵀ dz,  db = Σ_n dz.

    ``need_dx=False`` skips the product dz Wᵀ (dx is then None): the first layer of a network
    whose input is data, not a parameter, needs only dW and db."""
    x, W = cache
    assert dz.shape == (x.shape[0], W.shape[1]), f"dz {dz.shape} vs z {(x.shape[0], W.shape[1])}"
    grads = {"W": x.T @ dz, "b": dz.sum(axis=0)}
    dx = dz @ W.T if need_dx else None
    return dx, grads


# --------------------------------------------------------------------------------------------
# Activations: f, f', f''
# --------------------------------------------------------------------------------------------
def _sigmoid(z):
    # stable for any z: exp of a non-positive number only
    e = np.exp(-np.abs(z))
    return np.where(z >= 0, 1.0 / (1.0 + e), e / (1.0 + e))


def _tanh_d1(z):
    t = np.tanh(z)
    return 1.0 - t * t


def _tanh_d2(z):
    t = np.tanh(z)
    return -2.0 * t * (1.0 - t * t)


def _sigmoid_d1(z):
    s = _sigmoid(z)
    return s * (1.0 - s)


def _sigmoid_d2(z):
    s = _sigmoid(z)
    return s * (1.0 - s) * (1.0 - 2.0 * s)


@dataclass(frozen=True)
class Activation:
    """An elementwise nonlinearity y = f(z) with its first and second derivatives."""

    name: str
    f: Callable[[np.ndarray], np.ndarray]
    df: Callable[[np.ndarray], np.ndarray]
    d2f: Callable[[np.ndarray], np.ndarray]
    df_y: Callable[[np.ndarray], np.ndarray]
    """f'(z) written in terms of the output y = f(z) (1 − y² for tanh): saves recomputing f."""
    d2f_y: Callable[[np.ndarray], np.ndarray]
    """f''(z) in terms of y = f(z) (−2y(1 − y²) for tanh)."""


ACTIVATIONS: dict[str, Activation] = {
    "tanh": Activation("tanh", np.tanh, _tanh_d1, _tanh_d2, lambda y: 1.0 - y * y,
                       lambda y: -2.0 * y * (1.0 - y * y)),
    "relu": Activation(
        "relu",
        lambda z: np.maximum(z, 0.0),
        lambda z: (z > 0).astype(z.dtype),
        lambda z: np.zeros_like(z),
        lambda y: (y > 0).astype(y.dtype),
        np.zeros_like,
    ),
    "sigmoid": Activation("sigmoid", _sigmoid, _sigmoid_d1, _sigmoid_d2, lambda y: y * (1.0 - y),
                          lambda y: y * (1.0 - y) * (1.0 - 2.0 * y)),
    "identity": Activation("identity", lambda z: z, np.ones_like, np.zeros_like, np.ones_like, np.zeros_like),
}


def get_activation(name: str) -> Activation:
    """Look an activation up by name, with an error listing the valid names."""
    try:
        return ACTIVATIONS[name]
    except KeyError:
        raise ValueError(f"unknown activation {name!r}; valid: {sorted(ACTIVATIONS)}") from None


def activation_forward(z: np.ndarray, name):
    """y = f(z); the cache keeps z and y (the backward pass reads f'(z) off y). ``name``: an
    activation's name, or the ``Activation`` itself."""
    act = name if isinstance(name, Activation) else get_activation(name)
    y = act.f(z)
    return y, (z, y, act)


def activation_backward(dy: np.ndarray, cache):
    """dz = dy ⊙ f'(z). Activations have no parameters, so grads is empty.

    f'(z) is computed from the output y = f(z) kept by the forward pass (1 − y² for tanh), the
    same numbers as from z without evaluating f a second time."""
    z, y, act = cache
    assert dy.shape == z.shape, f"dy {dy.shape} vs z {z.shape}"
    return dy * act.df_y(y), {}
