"""The known-wrong variants' building blocks (``mistakes`` lists them): a change of the package's
own implementation's inputs or outputs, or the function written out with the mistake in it."""
from __future__ import annotations

import numpy as np

from .reference import REFERENCE, input_gradient, input_gradient_backward

R = REFERENCE


def outputs(fn, transform):
    """A variant that calls ``fn`` and changes its outputs with ``transform(out, *args)``."""
    return lambda *args, **kw: transform(fn(*args, **kw), *args)


def with_grads(fn, change):
    """A variant of a (dx, grads) function whose grads are changed by ``change(grads, *args)``."""
    def variant(*args, **kw):
        dx, grads = fn(*args, **kw)
        return dx, change(dict(grads), *args)
    return variant


def transposed(grads, *args):
    return {k: (g.T if k.startswith("W") else g) for k, g in grads.items()}


# -- ch01 --------------------------------------------------------------------------------------
def _weight(cache, i: int):
    """W_i from an ``MLPCache``: layers[i] = ((h_i, W_i), activation cache)."""
    return cache.layers[i][0][1]


def mlp_backward_with(fprime):
    """MLP.backward with f′(z) replaced by ``fprime(act, z)``."""
    def backward(net, dy, cache, need_dx=True):
        hs, zs = cache.hs, cache.zs
        grads, dh = {}, dy
        for i, act in reversed(list(enumerate(net.activations()))):
            dz = dh * fprime(act, zs[i])
            grads[f"W{i}"], grads[f"b{i}"] = hs[i].T @ dz, dz.sum(axis=0)
            dh = dz @ _weight(cache, i).T
        return dh, grads
    return backward


F_PRIME_AT_OUTPUT = lambda act, z: act.df(act.f(z))  # f′(f(z)): evaluated at y instead of z
NO_F_PRIME = lambda act, z: 1.0

# -- ch02 --------------------------------------------------------------------------------------
def first_sweep_with(fprime=None, transpose=False):
    """input_gradient with s = u ⊙ fprime(act, z), or with u = s W (W not transposed)."""
    def variant(net, params, x):
        _, cache = input_gradient(net, params, x)  # the forward pass is not the point here
        L = len(cache.zs)
        us, ss = [None] * L + [np.ones((x.shape[0], 1))], [None] * L
        for l in reversed(range(L)):
            act, W = cache.acts[l], params[f"W{l}"]
            ss[l] = us[l + 1] * (act.df(cache.zs[l]) if fprime is None else fprime(act, cache.zs[l]))
            us[l] = ss[l] @ (W if transpose else W.T)
        return us[0], cache._replace(ss=ss, us=us, dfs=None, d2fs=None)
    return variant


def _direct_w_terms(dg, cache) -> dict:
    """Sweep (a)'s W̄_ℓ += ū_ℓᵀ s_ℓ terms alone."""
    du, terms = dg, {}
    for l, (act, z) in enumerate(zip(cache.acts, cache.zs)):
        terms[f"W{l}"] = du.T @ cache.ss[l]
        du = (du @ cache.params[f"W{l}"]) * act.df(z)
    return terms


def without_second_derivative(dg, cache):
    """The second sweep with its f″ terms dropped (z̄_ℓ = 0, numpy-ml's WGAN-GP): f″ read as 0 at
    every layer. Exact for ReLU, tens of percent off for tanh (chapter 2)."""
    return input_gradient_backward(dg, cache._replace(d2fs=[np.zeros_like(z) for z in cache.zs]))


def without_direct_w(dg, cache):
    dx, grads = input_gradient_backward(dg, cache)
    direct = _direct_w_terms(dg, cache)
    return dx, {k: g - direct.get(k, 0.0) for k, g in grads.items()}


# -- ch03 --------------------------------------------------------------------------------------
def penalty_no_guard(g, lam=1.0):
    norm = np.sqrt(np.sum(g * g, axis=1, keepdims=True))
    return lam * float(np.mean((norm - 1.0) ** 2)), (2.0 * lam / g.shape[0]) * (norm - 1.0) * g / norm


def penalty_squared_norm(g, lam=1.0):
    sq = np.sum(g * g, axis=1, keepdims=True)
    return lam * float(np.mean((sq - 1.0) ** 2)), (2.0 * lam / g.shape[0]) * (sq - 1.0) * 2.0 * g


def penalty_one_sided(g, lam=1.0):
    P, dg = R["gradient_penalty"](g, lam)
    above = np.linalg.norm(g, axis=1) > 1.0
    return lam * float(np.mean(np.maximum(np.linalg.norm(g, axis=1) - 1.0, 0.0) ** 2)), dg * above[:, None]


def _wgan_split(net, params, x_e, x_p, x_hat, lam=10.0, wd_loss="wd"):
    """(w, gp, grads of −L_wd, grads of L_gp) from the package's loss at λ = 0 and λ."""
    _, parts, g0 = R["wgan_gp_loss"](net, params, x_e, x_p, None, 0.0, wd_loss)
    _, parts_l, gl = R["wgan_gp_loss"](net, params, x_e, x_p, x_hat, lam, wd_loss)
    return parts_l, g0, {k: (gl[k] - g0[k]) / lam for k in gl}


def wgan_combine(wd_sign=1.0, gp_sign=1.0, lam_in_grad=True):
    """−wd_sign·L_wd + gp_sign·λ L_gp, the penalty's gradient scaled by λ only if ``lam_in_grad``."""
    def variant(net, params, x_e, x_p, x_hat, lam=10.0, wd_loss="wd"):
        parts, g0, ggp = _wgan_split(net, params, x_e, x_p, x_hat, lam, wd_loss)
        loss = -wd_sign * parts["w_estimate"] + gp_sign * lam * parts["gp"]
        scale = gp_sign * (lam if lam_in_grad else 1.0)
        return loss, parts, {k: wd_sign * g0[k] + scale * ggp[k] for k in g0}
    return variant


def wgan_wd_summed(net, params, x_e, x_p, x_hat, lam=10.0, wd_loss="wd"):
    """The critic's loss with the gradient of −L_wd summed over the rows instead of averaged."""
    loss, parts, grads = R["wgan_gp_loss"](net, params, x_e, x_p, x_hat, lam, wd_loss)
    _, _, mean_wd = R["wgan_gp_loss"](net, params, x_e, x_p, None, 0.0, wd_loss)
    summed = {k: 0.0 for k in grads}
    for x, sign in ((x_e, -1.0), (x_p, 1.0)):
        y, cache = net.forward(params, x)
        _, g = R["mlp_backward"](net, sign * np.ones_like(y), cache, False)
        summed = {k: summed[k] + g[k] for k in summed}
    return loss, parts, {k: grads[k] - mean_wd[k] + summed[k] for k in grads}


def wgan_one_n(net, params, x_e, x_p, x_hat, lam=10.0, wd_loss="wd"):
    """The critic's loss with both of L_wd's means taken over N_E + N_π rows."""
    loss, parts, grads = R["wgan_gp_loss"](net, params, x_e, x_p, x_hat, lam, wd_loss)
    _, _, mean_wd = R["wgan_gp_loss"](net, params, x_e, x_p, None, 0.0, wd_loss)
    n = x_e.shape[0] + x_p.shape[0]
    y, cache = net.forward(params, np.concatenate([x_e, x_p]))
    dD = np.concatenate([np.full((x_e.shape[0], 1), -1.0 / n), np.full((x_p.shape[0], 1), 1.0 / n)])
    _, one = R["mlp_backward"](net, dD, cache, False)
    w = float(np.sum(y[:x_e.shape[0]]) - np.sum(y[x_e.shape[0]:])) / n
    return -w + lam * parts["gp"], {**parts, "w_estimate": w}, {k: grads[k] - mean_wd[k] + one[k] for k in grads}


# -- ch04 --------------------------------------------------------------------------------------
def gae_loop(lam_in_delta=False, mask_shift=False):
    """GAE written out, with λ also discounting δ's V(s′) (``lam_in_delta``), or with the
    episode mask read one step late: (1 − done_{t+1}) for (1 − done_t) (``mask_shift``)."""
    def variant(r, v, nv, term, trunc, gamma, lam):
        T = r.shape[0]
        not_term = 1.0 - term.astype(np.float64)
        not_done = 1.0 - (term | trunc).astype(np.float64)
        if mask_shift:
            not_done = np.append(not_done[1:], 1.0)
        deltas = r + gamma * (lam if lam_in_delta else 1.0) * not_term * nv - v
        adv, last = np.empty(T), 0.0
        for t in range(T - 1, -1, -1):
            last = deltas[t] + gamma * lam * not_done[t] * last
            adv[t] = last
        return adv, adv + v
    return variant


def gae_gamma(r, v, nv, term, trunc, gamma, lam):
    """GAE whose trace decays by λ alone: Â_t = δ_t + λ (1 − done_t) Â_t+1."""
    return R["gae"](r, v, nv, term, trunc, gamma, lam / gamma)


def gae_inputs(change):
    """gae on inputs changed by ``change(r, v, nv, term, trunc) -> the same five``."""
    return lambda r, v, nv, term, trunc, gamma, lam: R["gae"](*change(r, v, nv, term, trunc), gamma, lam)


def log_prob_change(dmean_scale=1.0, dlog_std_shift=False, per_sample=False, dlog_std_sigma=False,
                     dmean_sigma=False):
    def variant(dlogp, a, mean, log_std):
        dmean, dlog_std = R["gaussian_log_prob_backward"](dlogp, a, mean, log_std)
        if dmean_sigma:  # (a − μ)/σ: one 1/σ missing
            dmean = dmean * np.exp(log_std)
        q = (a - mean) ** 2 * np.exp(-2.0 * log_std)
        if dlog_std_sigma:  # (a − μ)²/σ − 1
            dlog_std = np.sum(dlogp[:, None] * ((a - mean) ** 2 * np.exp(-log_std) - 1.0), axis=0)
        if dlog_std_shift:  # the −1 forgotten
            dlog_std = dlog_std + np.sum(dlogp)
        if per_sample:
            dlog_std = dlogp[:, None] * (q - 1.0)
        return dmean * dmean_scale, dlog_std
    return variant


def surrogate(objective, mask):
    """−mean objective(r Â, clip(r) Â) with ∂/∂r = −Â·mask(r, surr1, surr2)/n."""
    def variant(ratio, adv, clip):
        clipped = np.clip(ratio, 1.0 - clip, 1.0 + clip)
        surr1, surr2 = ratio * adv, clipped * adv
        inside = (ratio > 1.0 - clip) & (ratio < 1.0 + clip)
        return -float(np.mean(objective(surr1, surr2))), -adv * mask(surr1, surr2, inside) / ratio.size
    return variant


# -- ch06 --------------------------------------------------------------------------------------
def bc_change(times_n=False, grad_sign=1.0, log_std=None):
    """The package's BC loss and gradient, summed instead of averaged (``times_n``), with the
    gradient's sign flipped, or with the log-std gradient changed by ``log_std(g)``."""
    def variant(policy, obs_n, actions):
        loss, grads = R["bc_loss_and_grads"](policy, obs_n, actions)
        n = obs_n.shape[0] if times_n else 1.0
        grads = {k: grad_sign * n * g for k, g in grads.items()}
        if log_std is not None:
            grads["log_std"] = log_std(grads["log_std"])
        return n * loss, grads
    return variant


# -- ch09 --------------------------------------------------------------------------------------
def naive(f):
    return lambda x: f(np.asarray(x, dtype=np.float64))


