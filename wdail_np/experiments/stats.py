"""Robust summaries of a few runs per task (Agarwal et al. 2021, "Deep RL at the Edge of the
Statistical Precipice"; the rliable library), written in numpy.

- ``iqm(x)``: the interquartile mean, the mean of the middle 50 % of the scores (25 % trimmed
  from each end, as ``scipy.stats.trim_mean(x, 0.25)``): robust to one failed or one lucky
  seed, and less noisy than the median with few runs.
- ``stratified_bootstrap_ci(scores, stat)``: a percentile confidence interval of ``stat``
  over runs pooled across tasks; each resample draws, within every task, as many runs as
  that task has, with replacement, so every task keeps its weight.
- ``share_at_least(x, tau)``: the fraction of runs scoring at least tau (one point of a
  performance profile).
"""
from __future__ import annotations

from typing import Callable, Mapping, Sequence

import numpy as np

__all__ = ["iqm", "stratified_bootstrap_ci", "share_at_least", "summarize"]


def iqm(scores) -> float:
    """Mean of the scores left after removing the lowest and highest ⌊n/4⌋ (n ≥ 1)."""
    x = np.sort(np.asarray(scores, dtype=np.float64).ravel())
    if x.size == 0:
        raise ValueError("iqm of no scores")
    cut = int(0.25 * x.size)
    return float(np.mean(x[cut:x.size - cut]))


def stratified_bootstrap_ci(scores: Mapping[str, Sequence[float]] | Sequence[float],
                            stat: Callable = iqm, reps: int = 5000, confidence: float = 0.95,
                            rng: np.random.Generator | None = None) -> tuple[float, float]:
    """(low, high) percentile interval of ``stat`` of the pooled runs. ``scores`` maps each task
    to its runs' scores (a plain sequence is one task). Seeded by ``rng`` (default seed 0) so
    the interval reproduces."""
    rng = np.random.default_rng(0) if rng is None else rng
    groups = [np.asarray(v, dtype=np.float64).ravel() for v in
              (scores.values() if isinstance(scores, Mapping) else [scores])]
    if not groups or any(g.size == 0 for g in groups):
        raise ValueError("every task needs at least one run")
    # (reps, n_task) indices per task, drawn with replacement within the task
    draws = np.concatenate([g[rng.integers(0, g.size, size=(reps, g.size))] for g in groups], axis=1)
    values = np.array([stat(row) for row in draws])
    a = (1.0 - confidence) / 2.0
    return float(np.quantile(values, a)), float(np.quantile(values, 1.0 - a))


def share_at_least(scores, tau: float) -> float:
    """Fraction of runs with a score ≥ tau."""
    x = np.asarray(scores, dtype=np.float64).ravel()
    return float(np.mean(x >= tau))


def summarize(scores: Mapping[str, Sequence[float]] | Sequence[float], tau: float = 0.8,
              reps: int = 5000, rng: np.random.Generator | None = None) -> dict:
    """Per-run scores, mean, IQM with its 95 % stratified-bootstrap CI, share ≥ tau."""
    pooled = np.concatenate([np.asarray(v, dtype=np.float64).ravel() for v in
                             (scores.values() if isinstance(scores, Mapping) else [scores])])
    lo, hi = stratified_bootstrap_ci(scores, iqm, reps=reps, rng=rng)
    return {"n": int(pooled.size), "scores": [float(s) for s in pooled], "mean": float(pooled.mean()),
            "min": float(pooled.min()), "iqm": iqm(pooled), "iqm_ci95": [lo, hi],
            f"share_at_least_{tau:g}": share_at_least(pooled, tau)}
