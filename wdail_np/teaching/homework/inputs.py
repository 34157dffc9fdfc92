"""What the public cases (``tasks``) and the hidden ones (``hidden``) are both built from."""
from __future__ import annotations

import numpy as np

from .reference import gradient_penalty, input_gradient

RAISE_ON_OVERFLOW = {"over": "raise", "divide": "raise", "invalid": "raise", "under": "ignore"}
"""np.errstate of the reward shapes' extreme cases: an overflow raises instead of giving inf."""


def penalty_value(net, params, x, lam=10.0) -> float:
    """λ L_gp at x as a plain function of the parameters (what finite differences perturb)."""
    return gradient_penalty(input_gradient(net, params, x)[0], lam)[0]


def stream(rng, T, ends):
    """A stream of T steps whose episodes end at ``ends`` {t: "terminated" | "truncated"}."""
    terminated, truncated = np.zeros(T, dtype=bool), np.zeros(T, dtype=bool)
    for t, how in ends.items():
        (terminated if how == "terminated" else truncated)[t] = True
    values = rng.standard_normal(T)
    next_values = np.append(values[1:], rng.standard_normal())
    done = terminated | truncated
    next_values[done] = rng.standard_normal(done.sum())  # V of the true final state, not of the reset
    return rng.standard_normal(T), values, next_values, terminated, truncated
