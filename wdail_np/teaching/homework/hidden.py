"""The hidden cases: drawn afresh from a seed for every grading run, never written down.

``hidden_cases(name, seed)`` builds two cases of the function ``name`` from
``np.random.default_rng([seed, name])``: shapes drawn at random (non-square layers, batch sizes
that are none of the public cases'), inputs as in ``tasks`` (float64, tanh, random non-trivial
parameters), and the finite differences of the gradient outputs. Each case's label names its
shapes and the seed, so that a student can reproduce a failure: ``grade --seed N``.
"""
from __future__ import annotations

import numpy as np

from .engine import Case
from .inputs import RAISE_ON_OVERFLOW, penalty_value, stream
from .reference import (MLP, GaussianPolicy, activation_forward, clipped_surrogate, gaussian_log_prob,
                        gradient_penalty, input_gradient, linear_forward, numerical_gradient, numerical_vjp,
                        random_params, wgan_gp_loss)

PUBLIC_BATCHES = {3, 4, 5, 6, 7, 8, 9, 12, 14, 40}
"""Batch sizes of the public cases: a hidden case takes none of them."""


def _rng(name: str, seed: int, k: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), sum(map(ord, name)), k])


def _batch(rng) -> int:
    return int(rng.choice([n for n in range(2, 20) if n not in PUBLIC_BATCHES]))


def _widths(rng, n: int) -> list[int]:
    """``n`` layer widths, neighbours never equal (no square layer)."""
    out = [int(rng.integers(2, 9))]
    while len(out) < n:
        w = int(rng.integers(2, 9))
        if w != out[-1]:
            out.append(w)
    return out


def _label(seed, text: str) -> str:
    return f"hidden, seed {seed}: {text}"


def _linear(seed):
    cases = []
    for k in range(2):
        rng = _rng("linear_backward", seed, k)
        n, (d_in, d_out) = _batch(rng), _widths(rng, 2)
        x, W, b = rng.standard_normal((n, d_in)), rng.standard_normal((d_in, d_out)), rng.standard_normal(d_out)
        dz = rng.standard_normal((n, d_out))
        _, cache = linear_forward(x, W, b)
        f = lambda: linear_forward(x, W, b)[0]
        fd = {"dx": numerical_vjp(f, x, dz), "dW": numerical_vjp(f, W, dz), "db": numerical_vjp(f, b, dz)}
        cases.append(Case(_label(seed, f"x ({n}, {d_in}), W ({d_in}, {d_out})"), (dz, cache), fd))
    return cases


def _tanh(seed):
    rng = _rng("tanh_backward", seed, 0)
    n, d = _batch(rng), int(rng.integers(2, 9))
    z, dy = 2.0 * rng.standard_normal((n, d)), rng.standard_normal((n, d))
    _, cache = activation_forward(z, "tanh")
    return [Case(_label(seed, f"z ({n}, {d})"), (dy, cache), {"dz": numerical_vjp(lambda: np.tanh(z), z, dy)})]


def _mlp(seed):
    cases = []
    for k, depth in enumerate((4, 3)):
        rng = _rng("mlp_backward", seed, k)
        sizes, n = tuple(_widths(rng, depth)), _batch(rng)
        net = MLP(sizes, activation="tanh")
        params = random_params(net, rng)
        x, dy = rng.standard_normal((n, sizes[0])), rng.standard_normal((n, sizes[-1]))
        _, cache = net.forward(params, x)
        loss = lambda: float(np.sum(net.forward(params, x)[0] * dy))
        fd = {f"d{p}": numerical_gradient(loss, params[p]) for p in params}
        fd["dx"] = numerical_gradient(loss, x)
        cases.append(Case(_label(seed, f"tanh MLP {sizes}, N = {n}"), (net, dy, cache), fd))
    return cases


def _critic(name, seed, k, depth):
    rng = _rng(name, seed, k)
    sizes, n = tuple(_widths(rng, depth)) + (1,), _batch(rng)
    net = MLP(sizes, activation="tanh")
    return net, random_params(net, rng), rng.standard_normal((n, sizes[0])), rng, sizes, n


def _input_gradient(seed):
    cases = []
    for k, depth in enumerate((3, 4)):
        net, params, x, _, sizes, n = _critic("input_gradient", seed, k, depth)
        fd = {"g": numerical_gradient(lambda: float(np.sum(net.forward(params, x)[0])), x)}
        cases.append(Case(_label(seed, f"tanh critic {sizes}, N = {n}"), (net, params, x), fd))
    return cases


def _second_sweep(seed):
    cases = []
    for k, depth in enumerate((3, 4)):
        net, params, x, _, sizes, n = _critic("input_gradient_backward", seed, k, depth)
        g, cache = input_gradient(net, params, x)
        _, dg = gradient_penalty(g, 10.0)
        f = lambda: penalty_value(net, params, x)
        fd = {f"d{p}": numerical_gradient(f, params[p]) for p in params}
        fd["dx"] = numerical_gradient(f, x)
        cases.append(Case(_label(seed, f"λ L_gp, tanh critic {sizes}, N = {n}"), (dg, cache), fd))
    return cases


def _penalty(seed):
    cases = []
    for k in range(2):
        rng = _rng("gradient_penalty", seed, k)
        n, d = _batch(rng), int(rng.integers(2, 9))
        g = rng.standard_normal((n, d))
        g *= (rng.uniform(0.2, 2.0, n) / np.linalg.norm(g, axis=1))[:, None]  # norms on both sides of 1
        lam = float(rng.choice([1.0, 5.0, 10.0]))
        f = lambda: gradient_penalty(g, lam)[0]
        cases.append(Case(_label(seed, f"g ({n}, {d}), λ = {lam:g}"), (g, lam), {"dg": numerical_gradient(f, g)}))
    return cases


def _wgan(seed):
    cases = []
    for k, depth in enumerate((3, 2)):
        net, params, x_e, rng, sizes, n_e = _critic("wgan_gp_loss", seed, k, depth)
        n_p = _batch(rng)
        x_p = rng.standard_normal((n_p, sizes[0])) + 0.5
        m = min(n_e, n_p)
        eps = rng.uniform(size=(m, 1))
        x_hat = eps * x_p[:m] + (1 - eps) * x_e[:m]
        f = lambda: wgan_gp_loss(net, params, x_e, x_p, x_hat, 10.0)[0]
        last = f"b{net.num_layers - 1}"
        fd = {f"d{p}": numerical_gradient(f, params[p]) for p in params if p != last}
        cases.append(Case(_label(seed, f"tanh critic {sizes}, N_E = {n_e}, N_π = {n_p}, λ = 10"),
                          (net, params, x_e, x_p, x_hat, 10.0), fd))
    return cases


def _gae(seed):
    cases = []
    for k in range(2):
        rng = _rng("gae", seed, k)
        T = int(rng.choice([n for n in range(15, 60) if n not in PUBLIC_BATCHES]))
        ends = {int(t): str(rng.choice(["terminated", "truncated"])) for t in rng.choice(T - 1, 3, replace=False)}
        gamma, lam = float(rng.choice([0.9, 0.99])), float(rng.choice([0.8, 0.95]))
        words = ", ".join(f"{how} at {t}" for t, how in sorted(ends.items()))
        cases.append(Case(_label(seed, f"T = {T}: {words}; γ = {gamma:g}, λ = {lam:g}"),
                          (*stream(rng, T, ends), gamma, lam)))
    return cases


def _log_prob(seed):
    rng = _rng("gaussian_log_prob_backward", seed, 0)
    n, A = _batch(rng), int(rng.integers(2, 6))
    mean, log_std = rng.standard_normal((n, A)), 0.7 * rng.standard_normal(A)
    a = mean + np.exp(log_std) * rng.standard_normal((n, A))
    dlogp = rng.standard_normal(n)
    f = lambda: gaussian_log_prob(a, mean, log_std)
    fd = {"dmean": numerical_vjp(f, mean, dlogp), "dlog_std": numerical_vjp(f, log_std, dlogp)}
    return [Case(_label(seed, f"N = {n}, A = {A}"), (dlogp, a, mean, log_std), fd)]


def _surrogate(seed):
    rng = _rng("clipped_surrogate", seed, 0)
    n, clip = _batch(rng) + 10, float(rng.choice([0.1, 0.2, 0.3]))
    ratio = rng.uniform(0.4, 1.6, n)
    near = np.abs(np.abs(ratio - 1.0) - clip) < 0.02  # no ratio at a kink (1 ± ε)
    ratio[near] += 0.05
    adv = rng.uniform(0.3, 2.0, n) * rng.choice([-1.0, 1.0], n)
    f = lambda: clipped_surrogate(ratio, adv, clip)[0]
    return [Case(_label(seed, f"{n} ratios, ε = {clip:g}"), (ratio, adv, clip), {"dratio": numerical_gradient(f, ratio)})]


def _bc(seed):
    rng = _rng("bc_loss_and_grads", seed, 0)
    obs, act, h1, h2 = _widths(rng, 4)
    n = _batch(rng)
    pol = GaussianPolicy(obs, act, (h1, h2), "tanh", rng)
    pol.params.update(random_params(pol.net, rng))
    pol.params["log_std"] = 0.3 * rng.standard_normal(act)
    obs_n = rng.standard_normal((n, obs))
    actions = pol.mean(obs_n) + 0.7 * rng.standard_normal((n, act))
    f = lambda: -float(np.mean(pol.log_prob(obs_n, actions)))
    fd = {f"d{k}": numerical_gradient(f, pol.params[k]) for k in pol.params}
    return [Case(_label(seed, f"tanh policy ({obs}, {h1}, {h2}, {act}), {n} pairs"), (pol, obs_n, actions), fd)]


def _shape(name):
    def build(seed):
        rng = _rng(name, seed, 0)
        moderate = rng.uniform(-40.0, 40.0, _batch(rng) + 20)
        extreme = rng.uniform(700.0, 1000.0, 6) * np.array([-1, 1, -1, 1, -1, 1])
        return [Case(_label(seed, f"{moderate.size} x from −40 to 40"), (moderate,)),
                Case(_label(seed, "6 x with 700 ≤ |x| ≤ 1000, overflow raises"), (extreme,),
                     errstate=RAISE_ON_OVERFLOW)]
    return build


HIDDEN = {"linear_backward": _linear, "tanh_backward": _tanh, "mlp_backward": _mlp,
          "input_gradient": _input_gradient, "input_gradient_backward": _second_sweep, "gradient_penalty": _penalty,
          "wgan_gp_loss": _wgan, "gae": _gae, "gaussian_log_prob_backward": _log_prob,
          "clipped_surrogate": _surrogate, "bc_loss_and_grads": _bc,
          **{n: _shape(n) for n in ("sigmoid", "exp", "softplus", "neg_exp", "log_sigmoid")}}
"""name -> the builder of its hidden cases from a seed."""
