"""Adam, global gradient-norm clipping and a linear learning-rate schedule.

Parameters and gradients are dicts of arrays with the same keys. ``Adam.step`` updates the
parameter arrays in place; its state (m, v, t) is explicit and is saved to / loaded from a flat
dict of arrays (``state_dict`` / ``load_state_dict``: ``m/<key>`` and ``v/<key>``), e.g. inside
an npz checkpoint.
"""
from __future__ import annotations

import numpy as np


class Adam:
    """Adam (Kingma & Ba 2015) with bias correction, one array at a time:

        m ← β1 m + (1−β1) g;   v ← β2 v + (1−β2) g²
        p ← p − lr · m̂ / (√v̂ + eps),   m̂ = m / (1−β1ᵗ),  v̂ = v / (1−β2ᵗ)

    ``step(..., max_grad_norm=c)`` first scales the whole gradient so its global norm is at most
    c (``clip_grad_norm``), as PPO's global gradient clip does.
    """

    def __init__(self, params: dict, lr: float = 3e-4, betas=(0.9, 0.999), eps: float = 1e-8):
        if lr < 0 or eps <= 0:
            raise ValueError(f"Adam needs lr >= 0 and eps > 0; got lr={lr}, eps={eps}")
        self.lr = float(lr)
        self.beta1, self.beta2 = (float(b) for b in betas)
        self.eps = float(eps)
        self.t = 0
        self.m = {k: np.zeros_like(p) for k, p in params.items()}
        self.v = {k: np.zeros_like(p) for k, p in params.items()}

    def step(self, params: dict, grads: dict, lr: float | None = None, max_grad_norm: float | None = None) -> float:
        """One update of every parameter (in place). ``grads`` must have every key of params (a
        parameter without a gradient would silently stop learning); it is not changed. Returns
        the gradient's global norm before clipping."""
        missing = [k for k in self.m if k not in grads]
        if missing:
            raise KeyError(f"Adam.step: no gradient for {missing}")
        lr = self.lr if lr is None else float(lr)
        norm = global_norm(grads)
        scale = max_grad_norm / (norm + 1e-12) if max_grad_norm is not None and norm > max_grad_norm else 1.0
        self.t += 1
        b1, b2 = self.beta1, self.beta2
        for k, p in params.items():
            g = grads[k] * scale
            self.m[k] = b1 * self.m[k] + (1.0 - b1) * g
            self.v[k] = b2 * self.v[k] + (1.0 - b2) * g * g
            m_hat = self.m[k] / (1.0 - b1 ** self.t)
            v_hat = self.v[k] / (1.0 - b2 ** self.t)
            p -= lr * m_hat / (np.sqrt(v_hat) + self.eps)
        return norm

    def state_dict(self, prefix: str = "") -> dict[str, np.ndarray]:
        out = {f"{prefix}t": np.array(self.t)}
        out.update({f"{prefix}m/{k}": a.copy() for k, a in self.m.items()})
        out.update({f"{prefix}v/{k}": a.copy() for k, a in self.v.items()})
        return out

    def load_state_dict(self, state: dict, prefix: str = "") -> None:
        self.t = int(state[f"{prefix}t"])
        for k in self.m:
            self.m[k] = np.array(state[f"{prefix}m/{k}"], dtype=self.m[k].dtype)
            self.v[k] = np.array(state[f"{prefix}v/{k}"], dtype=self.v[k].dtype)


def global_norm(grads: dict) -> float:
    """‖g‖ over all arrays together."""
    return float(np.sqrt(sum(float(np.sum(g * g)) for g in grads.values())))


def clip_grad_norm(grads: dict, max_norm: float):
    """Scale every gradient by min(1, max_norm / ‖g‖) (in place); returns the norm before clipping."""
    norm = global_norm(grads)
    if max_norm is not None and norm > max_norm:
        scale = max_norm / (norm + 1e-12)
        for g in grads.values():
            g *= scale
    return norm


def linear_schedule(initial: float, progress: float, final: float = 0.0) -> float:
    """Linear annealing: ``initial`` at progress 0, ``final`` at progress 1 (clipped to [0, 1])."""
    p = min(max(float(progress), 0.0), 1.0)
    return initial + (final - initial) * p
