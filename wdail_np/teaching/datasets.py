"""Small synthetic data sets for the notebooks and tests (made here, nothing is downloaded)."""
from __future__ import annotations

import numpy as np


def noisy_sine(n: int, rng: np.random.Generator, noise: float = 0.1, low: float = -np.pi,
               high: float = np.pi, dtype=np.float64):
    """A 1-D regression task: x ~ U[low, high], y = sin(x) + noise · ξ, ξ ~ N(0, 1).

    Returns (x, y), both (n, 1), ready for an MLP with sizes (1, ..., 1). The noise-free target
    is ``np.sin``, so a fit can be scored against the truth rather than against the noise.
    """
    x = rng.uniform(low, high, (n, 1))           # (n, 1)
    y = np.sin(x) + noise * rng.standard_normal((n, 1))  # (n, 1)
    return x.astype(dtype), y.astype(dtype)
