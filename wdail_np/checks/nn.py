"""The numerical core's hand-written gradients, checked against central finite differences.

Each check takes a ``np.random.Generator`` and returns ``{parameter: relative error}``; it uses
float64, tanh and random non-trivial parameters (never zeros: a zero initialisation could hide a
wrong backward pass). ``CHECKS`` lists them; ``python -m wdail_np gradcheck`` runs this list with
those of PPO (``checks.ppo``) and of the critic (``checks.critic``).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..nn import distributions as dist
from .gradcheck import check_gradients, numerical_gradient, numerical_vjp, rel_error
from ..nn.layers import activation_backward, activation_forward, ACTIVATIONS, linear_backward, linear_forward
from ..nn.losses import bce_with_logits, mse_loss
from ..nn.mlp import MLP

def random_params(net: MLP, rng: np.random.Generator, scale: float = 0.7) -> dict:
    """Non-trivial parameters: random weights *and* biases, large enough to bend tanh."""
    params = net.init(rng, init="orthogonal", hidden_gain=1.3, out_gain=1.0)
    for k in params:
        params[k] = params[k] + scale * rng.standard_normal(params[k].shape)
    return params


def check_linear(rng):
    x = rng.standard_normal((5, 4))
    p = {"W": rng.standard_normal((4, 3)), "b": rng.standard_normal(3)}
    dout = rng.standard_normal((5, 3))
    z, cache = linear_forward(x, p["W"], p["b"])
    dx, grads = linear_backward(dout, cache)
    f = lambda: linear_forward(x, p["W"], p["b"])[0]
    errs = {k: rel_error(grads[k], numerical_vjp(f, p[k], dout)) for k in p}
    errs["x"] = rel_error(dx, numerical_vjp(f, x, dout))
    return errs


def check_activations(rng):
    errs = {}
    for name, act in ACTIVATIONS.items():
        z = rng.standard_normal((6, 3)) * 1.5
        if name == "relu":  # keep away from the kink at 0, where f' is undefined
            z = np.where(np.abs(z) < 0.1, 0.5, z)
        dout = rng.standard_normal(z.shape)
        _, cache = activation_forward(z, name)
        dz, _ = activation_backward(dout, cache)
        errs[f"{name} f'"] = rel_error(dz, numerical_vjp(lambda: act.f(z), z, dout))
        errs[f"{name} f''"] = rel_error(act.d2f(z) * dout, numerical_vjp(lambda: act.df(z), z, dout))
    return errs


def check_mlp(rng):
    net = MLP((4, 7, 5, 2), activation="tanh")
    params = random_params(net, rng)
    x = rng.standard_normal((6, 4))
    dout = rng.standard_normal((6, 2))
    y, cache = net.forward(params, x)
    dx, grads = net.backward(dout, cache)
    loss = lambda: float(np.sum(net.forward(params, x)[0] * dout))
    errs = check_gradients(loss, params, grads)
    errs["x"] = rel_error(dx, numerical_gradient(loss, x))
    return errs


def check_mse(rng):
    pred, target = rng.standard_normal((7, 2)), rng.standard_normal((7, 2))
    _, dpred = mse_loss(pred, target)
    return {"pred": rel_error(dpred, numerical_gradient(lambda: mse_loss(pred, target)[0], pred))}


def check_bce(rng):
    logits = 3.0 * rng.standard_normal(9)
    labels = (rng.random(9) < 0.5).astype(np.float64)
    _, dlogits = bce_with_logits(logits, labels)
    num = numerical_gradient(lambda: bce_with_logits(logits, labels)[0], logits)
    return {"logits": rel_error(dlogits, num)}


def check_gaussian_log_prob(rng):
    mean = rng.standard_normal((6, 3))
    log_std = 0.5 * rng.standard_normal(3)
    a = dist.gaussian_sample(mean, log_std, rng)
    dlogp = rng.standard_normal(6)
    dmean, dlog_std = dist.gaussian_log_prob_backward(dlogp, a, mean, log_std)
    f = lambda: dist.gaussian_log_prob(a, mean, log_std)
    return {"mean": rel_error(dmean, numerical_vjp(f, mean, dlogp)),
            "log_std": rel_error(dlog_std, numerical_vjp(f, log_std, dlogp))}


def check_gaussian_entropy(rng):
    log_std = 0.5 * rng.standard_normal(4)
    g = dist.gaussian_entropy_backward(1.0, log_std)
    return {"log_std": rel_error(g, numerical_gradient(lambda: dist.gaussian_entropy(log_std), log_std))}


# The checks of this layer, in the order `python -m wdail_np gradcheck` prints them.
CHECKS: list[tuple[str, Callable[[np.random.Generator], dict[str, float]]]] = [
    ("linear", check_linear),
    ("activations", check_activations),
    ("mlp (tanh, 3 layers)", check_mlp),
    ("mse_loss", check_mse),
    ("bce_with_logits", check_bce),
    ("gaussian log_prob", check_gaussian_log_prob),
    ("gaussian entropy", check_gaussian_entropy),
]
