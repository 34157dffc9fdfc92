"""The graded functions of every chapter: their public cases and how their outputs are read.

Every public case is float64, built from a fixed seed (the hidden ones, drawn afresh for every
run, are in ``hidden``); networks are tanh with random non-trivial
weights *and* biases (``random_params``), so a missing f′ or f″ cannot hide behind zeros or ReLU.
Gradient outputs are compared with central finite differences (``numerical_gradient``,
``numerical_vjp``), every output with the package's own implementation (``reference.REFERENCE``).
The known-wrong variants each task is tested against live in ``mistakes``.
"""
from __future__ import annotations

import numpy as np

from . import mistakes as M
from .engine import BadOutput, Case, Task
from .hidden import HIDDEN
from .inputs import RAISE_ON_OVERFLOW, penalty_value, stream
from .wire import Opaque, Record
from .reference import (MLP, GaussianPolicy, InputGradCache, activation_forward, clipped_surrogate, gaussian_log_prob,
                        gradient_penalty, input_gradient, input_gradient_backward, linear_forward, numerical_gradient,
                        numerical_vjp, random_params, wgan_gp_loss)

def _rng(name: str, k: int = 0) -> np.random.Generator:
    return np.random.default_rng([14, sum(map(ord, name)), k])


# -- reading outputs -------------------------------------------------------------------------
def _kind(x) -> str:
    return x.type if isinstance(x, Opaque) else "named tuple " + x.type if isinstance(x, Record) else type(x).__name__


def _array(x, what: str) -> np.ndarray:
    """``x`` if it is a float64 numpy array; else a BadOutput saying what it is instead."""
    if x is None:
        raise BadOutput(f"{what} is None")
    if not isinstance(x, np.ndarray) or type(x) is not np.ndarray:
        raise BadOutput(f"{what} is a {_kind(x)}, not a numpy array")
    if x.dtype != np.float64:
        raise BadOutput(f"{what} has dtype {x.dtype}; the grader works in float64 (and so does training)")
    return x


def _scalar(x, what: str) -> np.ndarray:
    """``x`` if it is one float64 number (a Python float or int, a numpy float64, an array of one)."""
    if x is None:
        raise BadOutput(f"{what} is None")
    if isinstance(x, (float, int)) and not isinstance(x, bool):
        return np.asarray(float(x))
    if isinstance(x, np.generic):
        x = np.asarray(x)
    a = _array(x, what)
    if a.size != 1:
        raise BadOutput(f"{what} has shape {a.shape}; it must be a single number")
    return a.reshape(())


def _tuple(out, n: int, what: str) -> tuple:
    if not isinstance(out, tuple) or len(out) != n:
        raise BadOutput(f"it must return a tuple {what}, got {type(out).__name__}"
                        + (f" of length {len(out)}" if isinstance(out, tuple) else ""))
    return out


def _grads(grads, keys, what: str = "grads") -> dict:
    if not isinstance(grads, dict):
        raise BadOutput(f"{what} must be a dict keyed like the parameters, got {type(grads).__name__}")
    missing = [k for k in keys if k not in grads]
    if missing:
        raise BadOutput(f"{what} has no {', '.join(map(repr, missing))}")
    return {f"d{k}": _array(grads[k], f"{what}[{k!r}]") for k in keys}


def _dx_and_grads(keys):
    def read(out, args):
        dx, grads = _tuple(out, 2, "(dx, grads)")
        return {"dx": _array(dx, "dx"), **_grads(grads, keys)}
    return read


def _net_keys(sizes) -> list[str]:
    return [f"{p}{i}" for i in range(len(sizes) - 1) for p in ("W", "b")]


# -- ch01: backprop ----------------------------------------------------------------------------
def _linear_cases():
    cases = []
    for k, (n, d_in, d_out) in enumerate(((5, 4, 3), (3, 4, 4))):
        rng = _rng("linear_backward", k)
        x, W, b = rng.standard_normal((n, d_in)), rng.standard_normal((d_in, d_out)), rng.standard_normal(d_out)
        dz = rng.standard_normal((n, d_out))
        _, cache = linear_forward(x, W, b)
        f = lambda: linear_forward(x, W, b)[0]
        fd = {"dx": numerical_vjp(f, x, dz), "dW": numerical_vjp(f, W, dz), "db": numerical_vjp(f, b, dz)}
        cases.append(Case(f"x ({n}, {d_in}), W ({d_in}, {d_out})", (dz, cache), fd))
    return cases


def _tanh_cases():
    rng = _rng("tanh_backward")
    z, dy = 1.5 * rng.standard_normal((6, 3)), rng.standard_normal((6, 3))
    _, cache = activation_forward(z, "tanh")
    return [Case("z (6, 3)", (dy, cache), {"dz": numerical_vjp(lambda: np.tanh(z), z, dy)})]


def _read_tanh(out, args):
    dz, grads = _tuple(out, 2, "(dz, grads) (grads = {}: tanh has no parameters)")
    return {"dz": _array(dz, "dz")}


MLP_SIZES = ((4, 7, 5, 2), (3, 6, 1))


def _mlp_cases():
    cases = []
    for k, sizes in enumerate(MLP_SIZES):
        rng = _rng("mlp_backward", k)
        net = MLP(sizes, activation="tanh")
        params = random_params(net, rng)
        x, dy = rng.standard_normal((6, sizes[0])), rng.standard_normal((6, sizes[-1]))
        _, cache = net.forward(params, x)
        loss = lambda: float(np.sum(net.forward(params, x)[0] * dy))
        fd = {f"d{p}": numerical_gradient(loss, params[p]) for p in params}
        fd["dx"] = numerical_gradient(loss, x)
        cases.append(Case(f"tanh MLP {sizes}", (net, dy, cache), fd))
    return cases


def _read_mlp(out, args):
    net = args[0]
    return _dx_and_grads(_net_keys(net.sizes))(out, args)


# -- ch02: double backprop ----------------------------------------------------------------------
CRITIC_SIZES = ((5, 8, 6, 1), (4, 6, 5, 4, 1))


def _critic_problem(name, k, sizes, n):
    rng = _rng(name, k)
    net = MLP(sizes, activation="tanh")
    return net, random_params(net, rng), rng.standard_normal((n, sizes[0])), rng


def _input_gradient_cases():
    cases = []
    for k, (sizes, n) in enumerate(zip(CRITIC_SIZES, (7, 5))):
        net, params, x, _ = _critic_problem("input_gradient", k, sizes, n)
        fd = {"g": numerical_gradient(lambda: float(np.sum(net.forward(params, x)[0])), x)}
        cases.append(Case(f"tanh critic {sizes}", (net, params, x), fd))
    return cases


def _read_input_gradient(out, args):
    """g, and what the package's second sweep makes of the returned cache (so a workspace's
    ``input_gradient`` can feed the package's ``input_gradient_backward`` in training)."""
    g, cache = _tuple(out, 2, "(g, cache)")
    g = _array(g, "g")
    if isinstance(cache, Record) and cache.type == "InputGradCache":  # sent by a grading child: the
        # arrays by value; the activations, which the network fixes, are the case's own
        fields = {**cache.fields, "acts": input_gradient(*args)[1].acts}
        try:
            cache = InputGradCache(**{k: v for k, v in fields.items() if k in InputGradCache._fields})
        except TypeError as e:
            raise BadOutput(f"the cache is not an InputGradCache(hs, zs, ss, us, params, acts, D): {e}") from None
    dg = np.random.default_rng(0).standard_normal(g.shape)
    try:
        dx, grads = input_gradient_backward(dg, cache)
    except Exception as e:
        raise BadOutput(f"the package's second sweep cannot read the cache ({type(e).__name__}: {e}); "
                        "return an InputGradCache(hs, zs, ss, us, params, acts, D)") from None
    out = {"g": g, "cache → second sweep dx": dx}
    out.update({f"cache → second sweep d{k}": v for k, v in grads.items()})
    return out


def _second_sweep_cases():
    cases = []
    for k, (sizes, n) in enumerate(zip(CRITIC_SIZES, (7, 5))):
        net, params, x, _ = _critic_problem("input_gradient_backward", k, sizes, n)
        g, cache = input_gradient(net, params, x)
        _, dg = gradient_penalty(g, 10.0)
        f = lambda: penalty_value(net, params, x)
        fd = {f"d{p}": numerical_gradient(f, params[p]) for p in params}
        fd["dx"] = numerical_gradient(f, x)
        cases.append(Case(f"λ L_gp, tanh critic {sizes}", (dg, cache), fd))
    return cases


def _read_second_sweep(out, args):
    cache = args[1]
    return _dx_and_grads(list(cache.params))(out, args)


# -- ch03: the critic's loss --------------------------------------------------------------------
def _penalty_cases():
    rng = _rng("gradient_penalty")
    g = rng.standard_normal((7, 5)) * np.linspace(0.1, 0.8, 7)[:, None]  # norms on both sides of 1
    edge = rng.standard_normal((4, 3))
    edge[1] = 0.0  # ‖g‖ = 0: the norm has no gradient there (central differences give 0 too)
    edge[2] /= np.linalg.norm(edge[2])  # ‖g‖ = 1: no penalty, no gradient
    cases = []
    for label, gg in (("g (7, 5), ‖g‖ from 0.2 to 2", g), ("a row with ‖g‖ = 0 and one with ‖g‖ = 1", edge)):
        f = lambda: gradient_penalty(gg, 10.0)[0]
        cases.append(Case(label, (gg, 10.0), {"dg": numerical_gradient(f, gg)}))
    return cases


def _read_penalty(out, args):
    P, dg = _tuple(out, 2, "(P, dg)")
    return {"P": _scalar(P, "P"), "dg": _array(dg, "dg")}


def _wgan_cases():
    cases = []
    for k, (sizes, nE, nP) in enumerate(((CRITIC_SIZES[0], 6, 9), ((3, 9, 1), 5, 5))):
        net, params, x_e, rng = _critic_problem("wgan_gp_loss", k, sizes, nE)
        x_p = rng.standard_normal((nP, sizes[0])) + 0.5
        eps = rng.uniform(size=(nE, 1))
        x_hat = eps * x_p[:nE] + (1 - eps) * x_e
        f = lambda: wgan_gp_loss(net, params, x_e, x_p, x_hat, 10.0)[0]
        last = f"b{net.num_layers - 1}"  # D + c leaves the loss unchanged: its gradient is 0 (reference only)
        fd = {f"d{p}": numerical_gradient(f, params[p]) for p in params if p != last}
        cases.append(Case(f"tanh critic {sizes}, N_E = {nE}, N_π = {nP}, λ = 10", (net, params, x_e, x_p, x_hat, 10.0),
                          fd))
    return cases


def _read_wgan(out, args):
    loss, parts, grads = _tuple(out, 3, "(loss, parts, grads)")
    if not isinstance(parts, dict) or not {"w_estimate", "gp"} <= set(parts):
        raise BadOutput("parts must be a dict with at least 'w_estimate' (L_wd) and 'gp' (L_gp)")
    return {"loss": _scalar(loss, "loss"), "w_estimate": _scalar(parts["w_estimate"], "parts['w_estimate']"),
            "gp": _scalar(parts["gp"], "parts['gp']"), **_grads(grads, list(args[1]))}


# -- ch04: PPO ----------------------------------------------------------------------------------
def _gae_cases():
    rng = _rng("gae")
    a = stream(rng, 40, {9: "terminated", 24: "truncated", 33: "terminated"})
    b = stream(rng, 12, {5: "truncated", 11: "terminated"})
    return [Case("T = 40: terminated at 9 and 33, truncated at 24, the stream ends at 39", (*a, 0.99, 0.95)),
            Case("T = 12: truncated at 5, the stream ends terminated", (*b, 0.99, 0.95))]


def _read_gae(out, args):
    adv, ret = _tuple(out, 2, "(advantages, returns)")
    return {"advantages": _array(adv, "advantages"), "returns": _array(ret, "returns")}


def _log_prob_cases():
    rng = _rng("gaussian_log_prob_backward")
    mean, log_std = rng.standard_normal((6, 3)), 0.5 * rng.standard_normal(3)
    a = mean + np.exp(log_std) * rng.standard_normal((6, 3))
    dlogp = rng.standard_normal(6)
    f = lambda: gaussian_log_prob(a, mean, log_std)
    fd = {"dmean": numerical_vjp(f, mean, dlogp), "dlog_std": numerical_vjp(f, log_std, dlogp)}
    return [Case("N = 6, A = 3", (dlogp, a, mean, log_std), fd)]


def _read_log_prob(out, args):
    dmean, dlog_std = _tuple(out, 2, "(dmean, dlog_std)")
    return {"dmean": _array(dmean, "dmean"), "dlog_std": _array(dlog_std, "dlog_std")}


def _surrogate_cases():
    rng = _rng("clipped_surrogate")
    # every side of the clip with both signs of Â, and no ratio at a kink (1 ± ε)
    ratio = np.array([0.5, 0.7, 0.9, 1.0, 1.1, 1.3, 1.5, 0.6, 1.4, 0.95, 1.05, 1.25, 0.75, 1.15])
    adv = rng.uniform(0.3, 2.0, ratio.size) * np.resize([1.0, -1.0, -1.0, 1.0], ratio.size)
    f = lambda: clipped_surrogate(ratio, adv, 0.2)[0]
    return [Case("14 ratios on both sides of [0.8, 1.2], Â of both signs, ε = 0.2", (ratio, adv, 0.2),
                 {"dratio": numerical_gradient(f, ratio)})]


def _read_surrogate(out, args):
    loss, dratio = _tuple(out, 2, "(loss, dratio)")
    return {"loss": _scalar(loss, "loss"), "dratio": _array(dratio, "dratio")}


# -- ch06: behavioural cloning -----------------------------------------------------------------
def _bc_cases():
    rng = _rng("bc_loss_and_grads")
    pol = GaussianPolicy(4, 2, (6, 5), "tanh", rng)
    pol.params.update(random_params(pol.net, rng))
    pol.params["log_std"] = 0.3 * rng.standard_normal(2)
    obs_n = rng.standard_normal((8, 4))
    actions = pol.mean(obs_n) + 0.7 * rng.standard_normal((8, 2))
    f = lambda: -float(np.mean(pol.log_prob(obs_n, actions)))
    fd = {f"d{k}": numerical_gradient(f, pol.params[k]) for k in pol.params}
    return [Case("tanh policy (4, 6, 5, 2), 8 pairs", (pol, obs_n, actions), fd)]


def _read_bc(out, args):
    loss, grads = _tuple(out, 2, "(loss, grads)")
    return {"loss": _scalar(loss, "loss"), **_grads(grads, list(args[0].params))}


# -- ch09: reward shapes ---------------------------------------------------------------------
def _shape_cases():
    moderate = np.linspace(-30.0, 30.0, 121) + 0.05
    extreme = np.array([-1e3, -745.0, -100.0, -51.0, -50.0, -1.0, 0.0, 1.0, 50.0, 51.0, 100.0, 745.0, 1e3])
    return [Case("x from −30 to 30", (moderate,)),
            Case("|x| up to 1000, overflow raises", (extreme,), errstate=RAISE_ON_OVERFLOW)]


def _read_shape(out, args):
    return {"f(x)": _array(out, "the reward")}


# -- the table ---------------------------------------------------------------------------------
TABLE = [
    ("ch01", "linear_backward", "dx = dz Wᵀ, dW = xᵀ dz, db = Σ_n dz", _linear_cases, _dx_and_grads(["W", "b"])),
    ("ch01", "tanh_backward", "dz = dy ⊙ (1 − tanh² z)", _tanh_cases, _read_tanh),
    ("ch01", "mlp_backward", "dz = dh ⊙ f′(z), dW = hᵀ dz, db = Σ dz, dh = dz Wᵀ per layer", _mlp_cases, _read_mlp),
    ("ch02", "input_gradient", "s_ℓ = u_ℓ₊₁ ⊙ f′(z_ℓ), u_ℓ = s_ℓ W_ℓᵀ, g = u_0", _input_gradient_cases,
     _read_input_gradient),
    ("ch02", "input_gradient_backward", "s̄ = ū W, W̄ += ūᵀ s, ū ← s̄ ⊙ f′(z), z̄ = s̄ ⊙ u ⊙ f″(z), then backprop",
     _second_sweep_cases, _read_second_sweep),
    ("ch03", "gradient_penalty", "Eq. 12: λ mean (‖g‖ − 1)², (2λ/N)(‖g‖ − 1) g/‖g‖", _penalty_cases, _read_penalty),
    ("ch03", "wgan_gp_loss", "Eq. 11–13: −L_wd + λ L_gp at x̂", _wgan_cases, _read_wgan),
    ("ch04", "gae", "δ = r + γ(1 − term) V(s′) − V(s), Â = δ + γλ(1 − done) Â′", _gae_cases, _read_gae),
    ("ch04", "gaussian_log_prob_backward", "(a − μ)/σ² and (a − μ)²/σ² − 1", _log_prob_cases, _read_log_prob),
    ("ch04", "clipped_surrogate", "Eq. 10: −mean min(r Â, clip(r, 1−ε, 1+ε) Â), ∂/∂r", _surrogate_cases,
     _read_surrogate),
    ("ch06", "bc_loss_and_grads", "−mean log π(a|s) through the Gaussian and the MLP", _bc_cases, _read_bc),
    ("ch09", "sigmoid", "σ(x) = 1 / (1 + e^{−x})", _shape_cases, _read_shape),
    ("ch09", "exp", "e^{min(x, EXP_CAP)}", _shape_cases, _read_shape),
    ("ch09", "softplus", "log(1 + e^x)", _shape_cases, _read_shape),
    ("ch09", "neg_exp", "−e^{min(−x, EXP_CAP)}", _shape_cases, _read_shape),
    ("ch09", "log_sigmoid", "log σ(x)", _shape_cases, _read_shape),
]
"""(chapter, name, equation, cases, how to read the output) of every graded function."""

TASKS: dict[str, Task] = {name: Task(chapter, name, eq, cases, read, M.MISTAKES[name], HIDDEN[name])
                          for chapter, name, eq, cases, read in TABLE}
"""Every graded function by name, in the chapters' order."""
