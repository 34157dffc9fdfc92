"""Toy distributions and exact references for the critic notebooks and tests.

- ``wasserstein1_1d(x, y)``: the exact W1 between two 1-D empirical distributions;
- samplers for 1-D Gaussians and a 2-D Gaussian mixture (every one takes a Generator);
- ``train_steps``: repeated ``Critic.update`` / ``Discriminator.update`` on fresh samples;
- ``grid_2d``: a mesh for contour and quiver plots;
- ``reward_slope``: ∂f/∂x of a reward shape by central differences (what the policy's pairs feel).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..imitation.rewards import compute_reward


def wasserstein1_1d(x: np.ndarray, y: np.ndarray) -> float:
    """Exact W1 between the empirical distributions of x (n,) and y (m,) in 1-D.

    W1 = ∫ |F_x(t) − F_y(t)| dt. For n = m this is mean |sort(x) − sort(y)| (the optimal
    transport plan in 1-D matches the order statistics); for n ≠ m the CDF integral is
    evaluated exactly on the merged sorted support.
    """
    x = np.sort(np.asarray(x, dtype=np.float64).ravel())
    y = np.sort(np.asarray(y, dtype=np.float64).ravel())
    if x.size == y.size:
        return float(np.mean(np.abs(x - y)))
    t = np.sort(np.concatenate([x, y]))
    Fx = np.searchsorted(x, t[:-1], side="right") / x.size  # CDFs on each interval [t_i, t_i+1)
    Fy = np.searchsorted(y, t[:-1], side="right") / y.size
    return float(np.sum(np.abs(Fx - Fy) * np.diff(t)))


def sample_gaussian(rng: np.random.Generator, n: int, mean, std: float = 1.0) -> np.ndarray:
    """n samples of N(mean, std² I), shaped (n, d) with d = len(mean) (a scalar mean: d = 1)."""
    mean = np.atleast_1d(np.asarray(mean, dtype=np.float64))
    return mean + std * rng.standard_normal((n, mean.size))


def sample_mixture(rng: np.random.Generator, n: int, centers, std: float = 0.1) -> np.ndarray:
    """n samples of an equal-weight Gaussian mixture with the given centres (k, d)."""
    centers = np.asarray(centers, dtype=np.float64)
    k = rng.integers(0, centers.shape[0], size=n)
    return centers[k] + std * rng.standard_normal((n, centers.shape[1]))


def ring_centers(k: int = 8, radius: float = 2.0) -> np.ndarray:
    """k points evenly spaced on a circle: the classic 2-D GAN toy 'expert'."""
    a = 2.0 * np.pi * np.arange(k) / k
    return radius * np.stack([np.cos(a), np.sin(a)], axis=1)


def train_steps(model, sample_expert: Callable[[np.random.Generator, int], np.ndarray],
                sample_policy: Callable[[np.random.Generator, int], np.ndarray],
                rng: np.random.Generator, steps: int, batch_size: int | None = None) -> dict[str, np.ndarray]:
    """``steps`` calls of ``model.update`` on fresh expert and policy batches.

    ``sample_*(rng, n)`` return (n, d) arrays. Returns the metric history, one array per key.
    """
    bs = model.batch_size if batch_size is None else int(batch_size)
    history: dict[str, list] = {}
    for _ in range(int(steps)):
        m = model.update(sample_expert(rng, bs), sample_policy(rng, bs), rng, batch_size=bs)
        for k, v in m.items():
            history.setdefault(k, []).append(v)
    return {k: np.asarray(v) for k, v in history.items()}


def grid_2d(xlim=(-3.0, 3.0), ylim=(-3.0, 3.0), n: int = 60):
    """(X, Y, points): an n×n mesh and its points as an (n², 2) array, for contour/quiver."""
    X, Y = np.meshgrid(np.linspace(*xlim, n), np.linspace(*ylim, n))
    return X, Y, np.stack([X.ravel(), Y.ravel()], axis=1)


def reward_slope(shape: str, x: np.ndarray, h: float = 1e-5) -> np.ndarray:
    """∂f/∂x of the reward shape ``shape`` (``rewards.SHAPES``, or "gail") at every x, by central
    differences: the factor the reward puts on ∂D/∂x, measured without writing it down."""
    x = np.asarray(x, dtype=np.float64)
    return (compute_reward(shape, x + h) - compute_reward(shape, x - h)) / (2.0 * h)
