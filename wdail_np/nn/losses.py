"""Losses with their gradients: each returns ``(loss, dpred)`` with dpred shaped like pred."""
from __future__ import annotations

import numpy as np

from .layers import _sigmoid


def mse_loss(pred: np.ndarray, target: np.ndarray):
    """L = mean((pred - target)²) over every element;  dL/dpred = 2 (pred - target) / n."""
    assert pred.shape == target.shape, f"pred {pred.shape} vs target {target.shape}"
    diff = pred - target
    return float(np.mean(diff * diff)), 2.0 * diff / diff.size


def softplus(z):
    """log(1 + e^z) = max(z, 0) + log1p(e^{-|z|}), which never overflows (|z| = 1e3 is fine)."""
    return np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))


def bce_with_logits(logits: np.ndarray, labels: np.ndarray):
    """Binary cross-entropy on logits, averaged:  L = mean(softplus(z) - y z);  dL/dz = (σ(z) - y) / n."""
    assert logits.shape == labels.shape, f"logits {logits.shape} vs labels {labels.shape}"
    z, y = logits, labels
    per = softplus(z) - y * z
    return float(np.mean(per)), (_sigmoid(z) - y) / z.size
