"""Diagonal Gaussian policy distribution with a state-independent log-std.

For a mean μ (N, A) and log-std ℓ (A,), σ = e^ℓ:

    log π(a) = Σ_j [ -(a_j - μ_j)² / (2 σ_j²) - ℓ_j - ½ log 2π ]
    H        = Σ_j [ ℓ_j + ½ (1 + log 2π) ]

and the gradients used by PPO and BC:

    ∂ log π / ∂μ_j = (a_j - μ_j) / σ_j²
    ∂ log π / ∂ℓ_j = (a_j - μ_j)² / σ_j² - 1
    ∂ H / ∂ℓ_j     = 1
"""
from __future__ import annotations

import numpy as np

LOG_2PI = float(np.log(2.0 * np.pi))


def gaussian_sample(mean: np.ndarray, log_std: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """a = μ + σ ⊙ ξ,  ξ ~ N(0, I)."""
    return mean + np.exp(log_std) * rng.standard_normal(mean.shape)


def gaussian_log_prob(a: np.ndarray, mean: np.ndarray, log_std: np.ndarray) -> np.ndarray:
    """log π(a | μ, σ) summed over action dimensions: (N, A) -> (N,)."""
    u = (a - mean) * np.exp(-log_std)
    return -0.5 * np.sum(u * u, axis=-1) - np.sum(log_std) - 0.5 * LOG_2PI * mean.shape[-1]


def gaussian_log_prob_backward(dlogp: np.ndarray, a: np.ndarray, mean: np.ndarray, log_std: np.ndarray):
    """Given dL/dlogπ (N,), return (dL/dμ (N, A), dL/dℓ (A,))."""
    assert dlogp.shape == mean.shape[:1], f"dlogp {dlogp.shape} vs batch {mean.shape[:1]}"
    inv_var = np.exp(-2.0 * log_std)
    diff = a - mean
    dmean = dlogp[:, None] * diff * inv_var
    dlog_std = np.sum(dlogp[:, None] * (diff * diff * inv_var - 1.0), axis=0)
    return dmean, dlog_std


def gaussian_entropy(log_std: np.ndarray) -> float:
    """H = Σ_j ℓ_j + ½ A (1 + log 2π), the same for every state."""
    return float(np.sum(log_std) + 0.5 * log_std.shape[-1] * (1.0 + LOG_2PI))


def gaussian_entropy_backward(dH: float, log_std: np.ndarray) -> np.ndarray:
    """dL/dℓ = dL/dH · 1."""
    return np.full_like(log_std, dH)
