"""A multi-layer perceptron composed of the functional layers in ``wdail_np.nn.layers``.

``MLP`` only describes the architecture (sizes and activations); the parameters are a plain dict
``{"W0", "b0", "W1", "b1", ...}`` that the caller owns, so the object has no hidden state::

    net = MLP((11, 64, 64, 1), activation="tanh")
    params = net.init(rng)                 # orthogonal, gain √2 hidden, out_gain on the head
    y, cache = net.forward(params, x)      # x (N, 11) -> y (N, 1)
    dx, grads = net.backward(dy, cache)    # grads keyed like params

Layer ℓ is ``linear_forward`` then ``activation_forward``; the backward pass runs their backward
functions in reverse order, so the network is exactly its layers composed. The cache keeps, per
layer ℓ, its input h_ℓ and pre-activation z_ℓ = h_ℓ W_ℓ + b_ℓ (``MLPCache``); the critic's double
backprop (``wdail_np.imitation.double_backprop``) reads them too. ``predict`` is the same forward
pass fused into one loop without caches, for rollouts (a test checks it equals ``forward``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .layers import activation_backward, activation_forward, get_activation, linear_backward, linear_forward


def orthogonal(shape: tuple[int, int], gain: float, rng: np.random.Generator, dtype=np.float64):
    """A (rows, cols) matrix with orthonormal rows or columns, scaled by ``gain``.

    As torch.nn.init.orthogonal_: QR of a standard-normal matrix, signs fixed by diag(R) so
    the result is uniformly distributed over orthogonal matrices.
    """
    rows, cols = shape
    a = rng.standard_normal((max(rows, cols), min(rows, cols)))
    q, r = np.linalg.qr(a)
    q = q * np.sign(np.diag(r))
    if rows < cols:
        q = q.T
    return np.ascontiguousarray(gain * q, dtype=dtype)


class MLPCache(NamedTuple):
    """What ``MLP.forward`` keeps for the backward pass. Per layer ℓ = 0 … L−1:

    hs[ℓ] (N, n_ℓ)     input of layer ℓ (hs[0] = x)
    zs[ℓ] (N, n_ℓ₊₁)   pre-activation z_ℓ = h_ℓ W_ℓ + b_ℓ
    layers[ℓ]          (linear cache, activation cache) of the layer's two functions
    """

    hs: list
    zs: list
    layers: list


@dataclass(frozen=True)
class MLP:
    """Architecture of a fully connected network: ``sizes = (in, hidden..., out)``."""

    sizes: tuple[int, ...]
    activation: str = "tanh"
    out_activation: str = "identity"

    def __post_init__(self):
        object.__setattr__(self, "sizes", tuple(int(s) for s in self.sizes))
        if len(self.sizes) < 2 or min(self.sizes) < 1:
            raise ValueError(f"MLP sizes must be at least (in, out), all positive; got {self.sizes}")
        hidden, out = get_activation(self.activation), get_activation(self.out_activation)
        # resolved once: forward/predict run once per env step in rollouts
        object.__setattr__(self, "_acts", tuple([hidden] * (len(self.sizes) - 2) + [out]))

    @property
    def num_layers(self) -> int:
        return len(self.sizes) - 1

    def activations(self):
        """The activation of every layer: hidden ones, then the output one."""
        return list(self._acts)

    def init(self, rng: np.random.Generator, init: str = "orthogonal", hidden_gain: float = np.sqrt(2.0),
             out_gain: float = 1.0, dtype=np.float64) -> dict[str, np.ndarray]:
        """Fresh parameters.

        init="orthogonal": orthogonal weights (gain ``hidden_gain`` for hidden layers, ``out_gain``
        for the last one, e.g. 0.01 for a policy mean head, 1 for a value head), zero biases.
        init="uniform": W, b ~ U(-1/√fan_in, 1/√fan_in), the plain fan-in rule.
        """
        params = {}
        for i in range(self.num_layers):
            fan_in, fan_out = self.sizes[i], self.sizes[i + 1]
            if init == "orthogonal":
                gain = out_gain if i == self.num_layers - 1 else hidden_gain
                params[f"W{i}"] = orthogonal((fan_in, fan_out), gain, rng, dtype)
                params[f"b{i}"] = np.zeros(fan_out, dtype=dtype)
            elif init == "uniform":
                bound = 1.0 / np.sqrt(fan_in)
                params[f"W{i}"] = rng.uniform(-bound, bound, (fan_in, fan_out)).astype(dtype)
                params[f"b{i}"] = rng.uniform(-bound, bound, fan_out).astype(dtype)
            else:
                raise ValueError(f"unknown init {init!r}; valid: ['orthogonal', 'uniform']")
        return params

    def forward(self, params: dict, x: np.ndarray):
        """y = f_L(... f_1(x W_0 + b_0) ...), layer by layer. Returns (y, ``MLPCache``)."""
        hs, zs, layers = [], [], []
        h = x
        for i, act in enumerate(self._acts):
            z, linear_cache = linear_forward(h, params[f"W{i}"], params[f"b{i}"])  # (N, size[i+1])
            hs.append(h)
            zs.append(z)
            h, activation_cache = activation_forward(z, act)
            layers.append((linear_cache, activation_cache))
        return h, MLPCache(hs, zs, layers)

    def predict(self, params: dict, x: np.ndarray) -> np.ndarray:
        """``forward(params, x)[0]`` fused into one loop without caches (rollouts, evaluation)."""
        h = x
        for i, act in enumerate(self._acts):
            z = h @ params[f"W{i}"] + params[f"b{i}"]
            h = act.f(z)
        return h

    def backward(self, dy: np.ndarray, cache: MLPCache, need_dx: bool = True):
        """The layers' backward functions in reverse order: dz = dh ⊙ f'(z), then dW = hᵀ dz,
        db = Σ dz, dh_below = dz Wᵀ.

        ``need_dx=False`` skips the last product dx = dz_0 W_0ᵀ (returns None for dx) when only
        the parameter gradients are wanted, as in every training step."""
        assert dy.shape == cache.zs[-1].shape, f"dy {dy.shape} vs output {cache.zs[-1].shape}"
        grads = {}
        dh = dy
        for i in reversed(range(self.num_layers)):
            linear_cache, activation_cache = cache.layers[i]
            dz, _ = activation_backward(dh, activation_cache)  # (N, size[i+1])
            dh, layer_grads = linear_backward(dz, linear_cache, need_dx=i > 0 or need_dx)
            grads[f"W{i}"], grads[f"b{i}"] = layer_grads["W"], layer_grads["b"]
        return dh, grads
