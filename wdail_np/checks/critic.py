"""Gradient checks of ``imitation.critic`` and ``imitation.double_backprop`` (listed in ``CHECKS``, run by ``python -m wdail_np gradcheck``).

All in float64 with tanh at random non-trivial parameters (``checks.random_params``): tanh has
f″ ≠ 0, so a second sweep that forgot the f″ terms would fail here (with ReLU it would pass).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .nn import random_params
from .gradcheck import check_gradients, numerical_gradient, rel_error
from ..nn.mlp import MLP
from ..imitation.adversary_losses import gail_loss, wgan_gp_loss
from ..imitation.double_backprop import gradient_penalty, input_gradient, input_gradient_backward

CRITIC_SIZES = (5, 8, 6, 1)  # (s, a) of size 5, two tanh hidden layers, scalar output


def _setup(rng, sizes=CRITIC_SIZES, activation="tanh", n=7):
    net = MLP(sizes, activation=activation)
    params = random_params(net, rng)
    x = rng.standard_normal((n, sizes[0]))
    return net, params, x


def penalty_value(net, params, x, lam=10.0):
    """λ L_gp(x) as a plain function of the parameters (for finite differences)."""
    g, _ = input_gradient(net, params, x)
    return gradient_penalty(g, lam)[0]


def check_input_gradient(rng):
    errs = {}
    for sizes in (CRITIC_SIZES, (3, 9, 1), (4, 6, 5, 4, 1)):
        net, params, x = _setup(rng, sizes)
        g, _ = input_gradient(net, params, x)
        # samples do not interact, so ∂(Σ_n D_n)/∂x stacks the per-sample gradients
        num = numerical_gradient(lambda: float(np.sum(net.forward(params, x)[0])), x)
        errs[f"x {sizes}"] = rel_error(g, num)
    return errs


def check_penalty(rng):
    net, params, x = _setup(rng)
    g, cache = input_gradient(net, params, x)
    _, dg = gradient_penalty(g, 10.0)
    dx, grads = input_gradient_backward(dg, cache)
    f = lambda: penalty_value(net, params, x)
    errs = check_gradients(f, params, grads)
    errs["x"] = rel_error(dx, numerical_gradient(f, x))
    return errs


def check_penalty_deep(rng):
    net, params, x = _setup(rng, (4, 6, 5, 4, 1))
    g, cache = input_gradient(net, params, x)
    _, grads = input_gradient_backward(gradient_penalty(g, 10.0)[1], cache)
    return check_gradients(lambda: penalty_value(net, params, x), params, grads)


def check_second_order_identity(rng):
    """vᵀ ∂g/∂θ (second sweep with dg = v) against the central difference along v of the
    *first-order* parameter gradients of Σ D(x + εv) (``MLP.backward``): independent of the
    finite differences of P used above."""
    net, params, x = _setup(rng)
    v = rng.standard_normal(x.shape)
    _, cache = input_gradient(net, params, x)
    _, grads = input_gradient_backward(v, cache)
    eps = 1e-5
    ones = np.ones((x.shape[0], 1))
    gp = net.backward(ones, net.forward(params, x + eps * v)[1])[1]
    gm = net.backward(ones, net.forward(params, x - eps * v)[1])[1]
    return {k: rel_error(grads[k], (gp[k] - gm[k]) / (2 * eps)) for k in params}


def check_critic_loss(rng):
    net, params, x_e = _setup(rng, n=6)
    x_p = rng.standard_normal((9, CRITIC_SIZES[0])) + 0.5  # sizes differ on purpose
    eps = rng.uniform(size=(6, 1))
    x_hat = eps * x_p[:6] + (1 - eps) * x_e
    _, _, grads = wgan_gp_loss(net, params, x_e, x_p, x_hat, lam=10.0)
    f = lambda: wgan_gp_loss(net, params, x_e, x_p, x_hat, 10.0)[0]
    last = f"b{net.num_layers - 1}"
    errs = check_gradients(f, {k: x for k, x in params.items() if k != last},
                           {k: g for k, g in grads.items() if k != last})
    # The loss is invariant to D + c (mean_E c − mean_π c = 0; the penalty never sees c), so
    # the output bias has gradient exactly 0 and a *relative* error would only compare
    # round-off with round-off: report the absolute error of that zero instead.
    errs[f"{last} (= 0, abs. error)"] = float(np.max(np.abs(grads[last] - numerical_gradient(f, params[last]))))
    return errs


def check_critic_loss_tanh_wd(rng):
    net, params, x_e = _setup(rng, n=6)
    x_p = rng.standard_normal((9, CRITIC_SIZES[0])) + 0.5
    eps = rng.uniform(size=(6, 1))
    x_hat = eps * x_p[:6] + (1 - eps) * x_e
    _, _, grads = wgan_gp_loss(net, params, x_e, x_p, x_hat, 10.0, "tanh_wd")
    f = lambda: wgan_gp_loss(net, params, x_e, x_p, x_hat, 10.0, "tanh_wd")[0]
    return check_gradients(f, params, grads)  # tanh breaks the shift invariance: b_out moves too


def check_gail_loss(rng):
    net, params, x_e = _setup(rng, n=6)
    x_p = rng.standard_normal((8, CRITIC_SIZES[0])) - 0.5
    eps = rng.uniform(size=(6, 1))
    x_hat = eps * x_p[:6] + (1 - eps) * x_e
    errs = {}
    for lam in (0.0, 10.0):
        _, _, grads = gail_loss(net, params, x_e, x_p, x_hat, lam)
        e = check_gradients(lambda: gail_loss(net, params, x_e, x_p, x_hat, lam)[0], params, grads)
        errs.update({f"{k} (λ={lam:g})": v for k, v in e.items()})
    return errs


CHECKS: list[tuple[str, Callable[[np.random.Generator], dict[str, float]]]] = [
    ("critic input gradient dD/dx", check_input_gradient),
    ("critic penalty λ·L_gp (double backprop)", check_penalty),
    ("critic penalty, 3 hidden layers", check_penalty_deep),
    ("critic second-order identity v·∂g/∂θ", check_second_order_identity),
    ("critic loss −L_wd + λ·L_gp", check_critic_loss),
    ("critic loss, tanh on L_wd (authors' code)", check_critic_loss_tanh_wd),
    ("gail discriminator BCE (+ penalty)", check_gail_loss),
]
