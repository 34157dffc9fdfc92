"""Every hand-written gradient in the package, checked against central finite differences.

``python -m wdail_np gradcheck`` runs ``run_all`` and prints one row per (component, parameter).
Each check uses float64, tanh and random non-trivial parameters (never zeros: a zero
initialisation could hide a wrong backward pass). Add a component with ``@register("name")``:
the function takes a ``np.random.Generator`` and returns ``{parameter: relative error}``.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from . import distributions as dist
from .gradcheck import TOLERANCE, check_gradients, numerical_gradient, numerical_vjp, rel_error
from .layers import ACTIVATIONS, activation_backward, activation_forward, linear_backward, linear_forward
from .losses import bce_with_logits, mse_loss
from .mlp import MLP

CHECKS: list[tuple[str, Callable[[np.random.Generator], dict[str, float]]]] = []


def register(name: str):
    def deco(fn):
        CHECKS.append((name, fn))
        return fn
    return deco


def random_params(net: MLP, rng: np.random.Generator, scale: float = 0.7) -> dict:
    """Non-trivial parameters: random weights *and* biases, large enough to bend tanh."""
    params = net.init(rng, init="orthogonal", hidden_gain=1.3, out_gain=1.0)
    for k in params:
        params[k] = params[k] + scale * rng.standard_normal(params[k].shape)
    return params


@register("linear")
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


@register("activations")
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


@register("mlp (tanh, 3 layers)")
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


@register("mse_loss")
def check_mse(rng):
    pred, target = rng.standard_normal((7, 2)), rng.standard_normal((7, 2))
    _, dpred = mse_loss(pred, target)
    return {"pred": rel_error(dpred, numerical_gradient(lambda: mse_loss(pred, target)[0], pred))}


@register("bce_with_logits")
def check_bce(rng):
    logits = 3.0 * rng.standard_normal(9)
    labels = (rng.random(9) < 0.5).astype(np.float64)
    _, dlogits = bce_with_logits(logits, labels)
    num = numerical_gradient(lambda: bce_with_logits(logits, labels)[0], logits)
    return {"logits": rel_error(dlogits, num)}


@register("gaussian log_prob")
def check_gaussian_log_prob(rng):
    mean = rng.standard_normal((6, 3))
    log_std = 0.5 * rng.standard_normal(3)
    a = dist.gaussian_sample(mean, log_std, rng)
    dlogp = rng.standard_normal(6)
    dmean, dlog_std = dist.gaussian_log_prob_backward(dlogp, a, mean, log_std)
    f = lambda: dist.gaussian_log_prob(a, mean, log_std)
    return {"mean": rel_error(dmean, numerical_vjp(f, mean, dlogp)),
            "log_std": rel_error(dlog_std, numerical_vjp(f, log_std, dlogp))}


@register("gaussian entropy")
def check_gaussian_entropy(rng):
    log_std = 0.5 * rng.standard_normal(4)
    g = dist.gaussian_entropy_backward(1.0, log_std)
    return {"log_std": rel_error(g, numerical_gradient(lambda: dist.gaussian_entropy(log_std), log_std))}


def run_all(seed: int = 0) -> list[tuple[str, str, float, bool]]:
    """Run every registered check; rows of (component, parameter, relative error, passed)."""
    _load_components()
    rows = []
    for i, (name, fn) in enumerate(CHECKS):
        rng = np.random.default_rng([seed, i])
        for param, err in fn(rng).items():
            rows.append((name, param, err, bool(err <= TOLERANCE)))
    return rows


def _load_components():
    """Import the modules whose checks register themselves (added by later components)."""
    import importlib
    for mod in ("critic_checks", "ppo_checks"):
        try:
            importlib.import_module(f"{__package__}.{mod}")
        except ModuleNotFoundError as e:
            if e.name != f"{__package__}.{mod}":
                raise


def main(seed: int = 0) -> int:
    rows = run_all(seed)
    w = max(len(r[0]) for r in rows)
    pw = max(len(r[1]) for r in rows)
    print(f"{'component':<{w}}  {'parameter':<{pw}}  {'max rel. error':>14}  result")
    for comp, param, err, ok in rows:
        print(f"{comp:<{w}}  {param:<{pw}}  {err:>14.2e}  {'pass' if ok else 'FAIL'}")
    worst = max(rows, key=lambda r: r[2])
    failed = sum(not r[3] for r in rows)
    print(f"\n{len(rows)} checks, {failed} failed; worst {worst[2]:.2e} ({worst[0]} / {worst[1]}), "
          f"tolerance {TOLERANCE:.0e}")
    return 1 if failed else 0
