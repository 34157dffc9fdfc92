"""Adam, global gradient-norm clipping and a linear learning-rate schedule.

Parameters and gradients are dicts of arrays with the same keys. ``Adam.step`` updates the
parameter arrays in place; its state (m, v, t) is explicit and can be saved to / loaded from a
flat dict of arrays (``state_dict`` / ``load_state_dict``: per-parameter arrays ``m/<key>`` and
``v/<key>``), e.g. inside an npz checkpoint.
"""
from __future__ import annotations

import numpy as np


class Adam:
    """Adam (Kingma & Ba 2015) with bias correction:

        m ← β1 m + (1-β1) g;   v ← β2 v + (1-β2) g²
        p ← p - lr · m̂ / (√v̂ + eps),   m̂ = m / (1-β1ᵗ),  v̂ = v / (1-β2ᵗ)

    Adam is elementwise, so one update over the concatenation of all parameter arrays gives the
    same numbers as one update per array, in a handful of vector operations whatever the number
    of arrays (for small networks the per-array overhead of numpy calls, not the arithmetic, is
    what costs). Four flat vectors, each ordered as the arrays' row-major concatenation:

    - ``flat``: the parameters. ``bind(params)`` makes the dict's arrays views into it, so the
      update is one subtraction; an array that is not a view (one whose memory order is kept
      column-major, or a dict never bound) is copied in before a step and back after it;
    - ``grad``: the gradient. ``grad_views()`` are arrays to write gradients into (e.g. the
      ``out`` of ``MLP.backward``); a gradient given as another array is copied in;
    - ``_m``, ``_v``: the moments (``m`` and ``v`` are per-parameter views of them).

    The gradient's global norm is the dot product of ``grad`` with itself, the same numbers in
    the same order as over the concatenation.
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
        self.dtype = np.result_type(*[params[k].dtype for k in self.keys]) if self.keys else np.dtype(np.float64)
        self._m = np.zeros(n, dtype=self.dtype)
        self._v = np.zeros(n, dtype=self.dtype)
        self.flat = np.empty(n, dtype=self.dtype)
        self.grad = np.zeros(n, dtype=self.dtype)
        self._tmp = (np.empty(n, dtype=self.dtype), np.empty(n, dtype=self.dtype))
        # the step size is a float64 scalar, so the update itself is computed in float64 (then
        # rounded into a float32 parameter), as ``p -= step * m / (√v + eps)`` does
        wide = np.result_type(self.dtype, np.float64)
        self._wide = self._tmp if wide == self.dtype else (np.empty(n, dtype=wide), np.empty(n, dtype=wide))
        self._pviews = {k: self._slice(self.flat, k) for k in self.keys}
        self._gviews = {k: self._slice(self.grad, k) for k in self.keys}
        for k in self.keys:
            self._pviews[k][...] = params[k]

    def _slice(self, flat: np.ndarray, k: str) -> np.ndarray:
        return flat[self._slices[k]].reshape(self.shapes[k])

    def bind(self, params: dict, prefix: str = "") -> dict:
        """Make ``params[k]`` a view into ``flat`` (its values copied in) for every key
        ``prefix + k`` of this optimiser, except an array whose memory is not row-major: that
        one keeps its order (a matrix product can round differently in the last bit for
        another memory order) and is copied in and out at each step. Returns ``params``."""
        for k, a in params.items():
            key = prefix + k
            if key in self._pviews and a.flags.c_contiguous and a.dtype == self.dtype:
                view = self._pviews[key]
                if a is not view:
                    view[...] = a
                    params[k] = view
        return params

    def grad_views(self, prefix: str = "") -> dict:
        """{k: the part of ``grad`` for key ``prefix + k``}: gradients written there are not copied."""
        return {k[len(prefix):]: v for k, v in self._gviews.items() if k.startswith(prefix)}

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
        a parameter without a gradient would silently stop learning. ``grads`` is not changed.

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
        pviews, gviews = self._pviews, self._gviews
        copied = [k for k in self.keys if params[k] is not pviews[k]]
        for k in copied:
            pviews[k][...] = params[k]
        for k in self.keys:
            g = grads[k]
            if g is not gviews[k]:
                if g.dtype != self.dtype:  # computed as the concatenation would be, in the wider type
                    return self._step_mixed(params, grads, step, eps, max_grad_norm)
                gviews[k][...] = g
        g, (t1, t2) = self.grad, self._tmp
        norm = float(np.sqrt(np.dot(g, g)))
        if max_grad_norm is not None and norm > max_grad_norm:
            g = np.multiply(g, max_grad_norm / (norm + 1e-12), out=t1)
        m, v = self._m, self._v
        m *= self.beta1
        m += np.multiply(g, 1.0 - self.beta1, out=t2)
        v *= self.beta2
        t2 = np.multiply(g, g, out=t2)
        t2 *= 1.0 - self.beta2
        v += t2
        u1, u2 = self._wide
        den = np.add(np.sqrt(v, out=t1), eps, out=u1)  # √v + eps
        upd = np.multiply(m, step, out=u2)
        upd /= den
        self.flat -= upd
        for k in copied:
            params[k][...] = pviews[k]
        return norm

    def _step_mixed(self, params, grads, step, eps, max_grad_norm) -> float:
        """The step for gradients of another dtype than the parameters: on their concatenation."""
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
            self._pviews[k][...] = params[k]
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
