"""Adam, global gradient-norm clipping and a linear learning-rate schedule.

Parameters and gradients are dicts of arrays with the same keys. ``Adam.step`` updates the
parameter arrays in place; its state (m, v, t) is explicit and can be saved to / loaded from a
flat dict of arrays (``state_dict`` / ``load_state_dict``), e.g. inside an npz checkpoint.
"""
from __future__ import annotations

import numpy as np


class Adam:
    """Adam (Kingma & Ba 2015) with bias correction:

        m ← β1 m + (1-β1) g;   v ← β2 v + (1-β2) g²
        p ← p - lr · m̂ / (√v̂ + eps),   m̂ = m / (1-β1ᵗ),  v̂ = v / (1-β2ᵗ)

    The moments of all parameters live in two flat vectors, so a step is a handful of vector
    operations whatever the number of arrays (for small networks the per-array overhead of
    numpy calls, not the arithmetic, is what costs).
    """

    def __init__(self, params: dict, lr: float = 3e-4, betas=(0.9, 0.999), eps: float = 1e-8):
        if lr < 0 or eps <= 0:
            raise ValueError(f"Adam needs lr >= 0 and eps > 0; got lr={lr}, eps={eps}")
        self.lr = float(lr)
        self.beta1, self.beta2 = (float(b) for b in betas)
        self.eps = float(eps)
        self.t = 0
        self.keys = list(params)
        self.shapes = {k: params[k].shape for k in self.keys}
        sizes = [params[k].size for k in self.keys]
        self.offsets = dict(zip(self.keys, np.cumsum([0] + sizes[:-1]).tolist()))
        self._slices = {k: slice(self.offsets[k], self.offsets[k] + s) for k, s in zip(self.keys, sizes)}
        n = int(sum(sizes))
        dtype = np.result_type(*[params[k].dtype for k in self.keys]) if self.keys else np.float64
        self._m = np.zeros(n, dtype=dtype)
        self._v = np.zeros(n, dtype=dtype)

    def _slice(self, flat: np.ndarray, k: str) -> np.ndarray:
        return flat[self._slices[k]].reshape(self.shapes[k])

    @property
    def m(self) -> dict:
        """First moments, per parameter (views into the flat vector)."""
        return {k: self._slice(self._m, k) for k in self.keys}

    @property
    def v(self) -> dict:
        """Second moments, per parameter (views into the flat vector)."""
        return {k: self._slice(self._v, k) for k in self.keys}

    def step(self, params: dict, grads: dict, lr: float | None = None, max_grad_norm: float | None = None) -> float:
        """One update of every parameter (in place). ``grads`` must have every key of params;
        a parameter without a gradient would silently stop learning.

        ``max_grad_norm``: first scale the gradient so its global norm is at most this (the
        same as ``clip_grad_norm``, done on the flat vector). Returns the norm before clipping."""
        missing = [k for k in self.keys if k not in grads]
        if missing:
            raise KeyError(f"Adam.step: no gradient for {missing}")
        lr = self.lr if lr is None else float(lr)
        self.t += 1
        c1 = 1.0 - self.beta1 ** self.t
        c2 = 1.0 - self.beta2 ** self.t
        step = lr * np.sqrt(c2) / c1  # folds both bias corrections into the step size
        eps = self.eps * np.sqrt(c2)
        g = np.concatenate([np.ravel(grads[k]) for k in self.keys])
        norm = float(np.sqrt(np.dot(g, g)))
        if max_grad_norm is not None and norm > max_grad_norm:
            g *= max_grad_norm / (norm + 1e-12)
        m, v = self._m, self._v
        m *= self.beta1
        m += (1.0 - self.beta1) * g
        v *= self.beta2
        g *= g
        v += (1.0 - self.beta2) * g
        upd = step * m / (np.sqrt(v) + eps)
        for k in self.keys:
            params[k] -= self._slice(upd, k)
        return norm

    def state_dict(self, prefix: str = "") -> dict[str, np.ndarray]:
        out = {f"{prefix}t": np.array(self.t)}
        out.update({f"{prefix}m/{k}": a.copy() for k, a in self.m.items()})
        out.update({f"{prefix}v/{k}": a.copy() for k, a in self.v.items()})
        return out

    def load_state_dict(self, state: dict, prefix: str = "") -> None:
        self.t = int(state[f"{prefix}t"])
        m, v = self.m, self.v
        for k in self.keys:
            m[k][...] = state[f"{prefix}m/{k}"]
            v[k][...] = state[f"{prefix}v/{k}"]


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
