"""Known-wrong variants of every graded function: the classic mistakes, written down.

Each ``Mistake`` has the signature of the function it imitates. The graders compare a failing
student's outputs with these variants' to name the mistake, and the self-tests check that every
variant fails its grade and is named (a grader that passed one would be a failing test).
Where a mistake is a change of the inputs or of the outputs, it is built from the package's
own implementation; otherwise it is written out in a few lines.
"""
from __future__ import annotations

import numpy as np

from .engine import Mistake
from .reference import REFERENCE, input_gradient, input_gradient_backward

R = REFERENCE


def _outputs(fn, transform):
    """A variant that calls ``fn`` and changes its outputs with ``transform(out, *args)``."""
    return lambda *args, **kw: transform(fn(*args, **kw), *args)


def _with_grads(fn, change):
    """A variant of a (dx, grads) function whose grads are changed by ``change(grads, *args)``."""
    def variant(*args, **kw):
        dx, grads = fn(*args, **kw)
        return dx, change(dict(grads), *args)
    return variant


def _transposed(grads, *args):
    return {k: (g.T if k.startswith("W") else g) for k, g in grads.items()}


# -- ch01 --------------------------------------------------------------------------------------
def _weight(cache, i: int):
    """W_i from an ``MLPCache``: layers[i] = ((h_i, W_i), activation cache)."""
    return cache.layers[i][0][1]


def _mlp_backward_with(fprime):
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
def _first_sweep_with(fprime=None, transpose=False):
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


def _without_direct_w(dg, cache):
    dx, grads = input_gradient_backward(dg, cache)
    direct = _direct_w_terms(dg, cache)
    return dx, {k: g - direct.get(k, 0.0) for k, g in grads.items()}


# -- ch03 --------------------------------------------------------------------------------------
def _penalty_no_guard(g, lam=1.0):
    norm = np.sqrt(np.sum(g * g, axis=1, keepdims=True))
    return lam * float(np.mean((norm - 1.0) ** 2)), (2.0 * lam / g.shape[0]) * (norm - 1.0) * g / norm


def _penalty_squared_norm(g, lam=1.0):
    sq = np.sum(g * g, axis=1, keepdims=True)
    return lam * float(np.mean((sq - 1.0) ** 2)), (2.0 * lam / g.shape[0]) * (sq - 1.0) * 2.0 * g


def _penalty_one_sided(g, lam=1.0):
    P, dg = R["gradient_penalty"](g, lam)
    above = np.linalg.norm(g, axis=1) > 1.0
    return lam * float(np.mean(np.maximum(np.linalg.norm(g, axis=1) - 1.0, 0.0) ** 2)), dg * above[:, None]


def _wgan_split(net, params, x_e, x_p, x_hat, lam=10.0, wd_loss="wd"):
    """(w, gp, grads of −L_wd, grads of L_gp) from the package's loss at λ = 0 and λ."""
    _, parts, g0 = R["wgan_gp_loss"](net, params, x_e, x_p, None, 0.0, wd_loss)
    _, parts_l, gl = R["wgan_gp_loss"](net, params, x_e, x_p, x_hat, lam, wd_loss)
    return parts_l, g0, {k: (gl[k] - g0[k]) / lam for k in gl}


def _wgan_combine(wd_sign=1.0, gp_sign=1.0, lam_in_grad=True):
    """−wd_sign·L_wd + gp_sign·λ L_gp, the penalty's gradient scaled by λ only if ``lam_in_grad``."""
    def variant(net, params, x_e, x_p, x_hat, lam=10.0, wd_loss="wd"):
        parts, g0, ggp = _wgan_split(net, params, x_e, x_p, x_hat, lam, wd_loss)
        loss = -wd_sign * parts["w_estimate"] + gp_sign * lam * parts["gp"]
        scale = gp_sign * (lam if lam_in_grad else 1.0)
        return loss, parts, {k: wd_sign * g0[k] + scale * ggp[k] for k in g0}
    return variant


def _wgan_wd_summed(net, params, x_e, x_p, x_hat, lam=10.0, wd_loss="wd"):
    """The critic's loss with the gradient of −L_wd summed over the rows instead of averaged."""
    loss, parts, grads = R["wgan_gp_loss"](net, params, x_e, x_p, x_hat, lam, wd_loss)
    _, _, mean_wd = R["wgan_gp_loss"](net, params, x_e, x_p, None, 0.0, wd_loss)
    summed = {k: 0.0 for k in grads}
    for x, sign in ((x_e, -1.0), (x_p, 1.0)):
        y, cache = net.forward(params, x)
        _, g = R["mlp_backward"](net, sign * np.ones_like(y), cache, False)
        summed = {k: summed[k] + g[k] for k in summed}
    return loss, parts, {k: grads[k] - mean_wd[k] + summed[k] for k in grads}


# -- ch04 --------------------------------------------------------------------------------------
def _gae_loop(lam_in_delta=False, mask_shift=False):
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


def _gae_gamma(r, v, nv, term, trunc, gamma, lam):
    """GAE whose trace decays by λ alone: Â_t = δ_t + λ (1 − done_t) Â_t+1."""
    return R["gae"](r, v, nv, term, trunc, gamma, lam / gamma)


def _gae_inputs(change):
    """gae on inputs changed by ``change(r, v, nv, term, trunc) -> the same five``."""
    return lambda r, v, nv, term, trunc, gamma, lam: R["gae"](*change(r, v, nv, term, trunc), gamma, lam)


def _log_prob_change(dmean_scale=1.0, dlog_std_shift=False, per_sample=False, dlog_std_sigma=False,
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


def _surrogate(objective, mask):
    """−mean objective(r Â, clip(r) Â) with ∂/∂r = −Â·mask(r, surr1, surr2)/n."""
    def variant(ratio, adv, clip):
        clipped = np.clip(ratio, 1.0 - clip, 1.0 + clip)
        surr1, surr2 = ratio * adv, clipped * adv
        inside = (ratio > 1.0 - clip) & (ratio < 1.0 + clip)
        return -float(np.mean(objective(surr1, surr2))), -adv * mask(surr1, surr2, inside) / ratio.size
    return variant


# -- ch06 --------------------------------------------------------------------------------------
def _bc_change(times_n=False, grad_sign=1.0, log_std=None):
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
def _naive(f):
    return lambda x: f(np.asarray(x, dtype=np.float64))


MISTAKES: dict[str, tuple[Mistake, ...]] = {
    "linear_backward": (
        Mistake("transposed W", "dW = dzᵀ x has the shape of Wᵀ; dW = xᵀ dz (D_in, D_out)",
                _with_grads(R["linear_backward"], _transposed)),
        Mistake("dx = dz W", "the adjoint of x W is dz Wᵀ (W transposed)",
                _outputs(R["linear_backward"], lambda out, dz, cache: (dz @ cache[1], out[1]))),
        Mistake("db not summed over the batch", "b is added to every row, so db = Σ_n dz (shape (D_out,))",
                _with_grads(R["linear_backward"], lambda g, dz, cache: {**g, "b": dz})),
        Mistake("db averaged", "db = Σ_n dz, a sum: the loss already carries any 1/N",
                _with_grads(R["linear_backward"], lambda g, dz, cache: {**g, "b": dz.mean(axis=0)})),
    ),
    "tanh_backward": (
        Mistake("f′ written with z", "tanh′(z) = 1 − tanh²(z) = 1 − y², not 1 − z²",
                lambda dy, cache: (dy * (1.0 - cache[0] ** 2), {})),
        Mistake("missing the square", "tanh′(z) = 1 − tanh²(z)",
                lambda dy, cache: (dy * (1.0 - np.tanh(cache[0])), {})),
        Mistake("upstream gradient dropped", "dz = dy ⊙ f′(z): multiply by the incoming dy",
                lambda dy, cache: (1.0 - np.tanh(cache[0]) ** 2, {})),
    ),
    "mlp_backward": (
        Mistake("f′ at the output", "f′ is evaluated at the pre-activation z (or written in y: 1 − y²), not at y",
                _mlp_backward_with(F_PRIME_AT_OUTPUT)),
        Mistake("missing f′", "dz = dh ⊙ f′(z) at every tanh layer", _mlp_backward_with(NO_F_PRIME)),
        Mistake("tanh′ at the output layer", "the output layer is linear (identity, f′ = 1): tanh′ belongs to "
                "the hidden layers only", _mlp_backward_with(lambda act, z: 1.0 - np.tanh(z) ** 2)),
        Mistake("transposed W", "dW_ℓ = h_ℓᵀ dz_ℓ has W_ℓ's shape", _with_grads(R["mlp_backward"], _transposed)),
    ),
    "input_gradient": (
        Mistake("missing f′", "s_ℓ = u_ℓ₊₁ ⊙ f′(z_ℓ) at every layer", _first_sweep_with(NO_F_PRIME)),
        Mistake("f′ at the output", "f′ at the pre-activation z, not at y = f(z)",
                _first_sweep_with(F_PRIME_AT_OUTPUT)),
        Mistake("transposed W", "u_ℓ = s_ℓ W_ℓᵀ (N, n_ℓ)", _first_sweep_with(transpose=True)),
    ),
    "input_gradient_backward": (
        Mistake("missing f″ term", "z̄_ℓ = s̄_ℓ ⊙ u_ℓ₊₁ ⊙ f″(z_ℓ) enters the ordinary backward at every layer "
                "(it vanishes for ReLU, not for tanh)",
                without_second_derivative),
        Mistake("missing the direct W term", "u_ℓ = s_ℓ W_ℓᵀ reads W_ℓ itself: W̄_ℓ += ū_ℓᵀ s_ℓ",
                _without_direct_w),
    ),
    "gradient_penalty": (
        Mistake("no guard at ‖g‖ = 0", "g/‖g‖ is 0/0 there: divide by max(‖g‖, tiny)", _penalty_no_guard),
        Mistake("missing the 1/N", "L_gp is a mean over the N rows",
                _outputs(R["gradient_penalty"], lambda out, g, lam=1.0: (out[0] * len(g), out[1] * len(g)))),
        Mistake("λ missing from dg", "dP/dg = (2λ/N)(‖g‖ − 1) g/‖g‖",
                _outputs(R["gradient_penalty"], lambda out, g, lam=1.0: (out[0], out[1] / lam))),
        Mistake("penalty on ‖g‖²", "Eq. 12 penalises (‖g‖ − 1)², the norm itself", _penalty_squared_norm),
        Mistake("one-sided penalty", "Eq. 12 penalises ‖g‖ < 1 as well as ‖g‖ > 1", _penalty_one_sided),
    ),
    "wgan_gp_loss": (
        Mistake("sign of the Wasserstein term", "L_wd = mean_E D − mean_π D (Eq. 11), and the critic minimises −L_wd",
                lambda net, p, x_e, x_p, x_hat, lam=10.0, wd_loss="wd": R["wgan_gp_loss"](net, p, x_p, x_e, x_hat,
                                                                                        lam, wd_loss)),
        Mistake("penalty at the data", "L_gp is taken at the interpolates x̂ (Eq. 12), not at the expert and "
                "policy rows",
                lambda net, p, x_e, x_p, x_hat, lam=10.0, wd_loss="wd": R["wgan_gp_loss"](
                    net, p, x_e, x_p, np.concatenate([x_e, x_p]), lam, wd_loss)),
        Mistake("penalty at the expert's points", "L_gp is taken at the interpolates x̂ = ε x_π + (1 − ε) x_E "
                "(Eq. 12), not at the expert's rows",
                lambda net, p, x_e, x_p, x_hat, lam=10.0, wd_loss="wd": R["wgan_gp_loss"](net, p, x_e, x_p, x_e, lam,
                                                                                        wd_loss)),
        Mistake("penalty at the policy's points", "L_gp is taken at the interpolates x̂ = ε x_π + (1 − ε) x_E "
                "(Eq. 12), not at the policy's rows",
                lambda net, p, x_e, x_p, x_hat, lam=10.0, wd_loss="wd": R["wgan_gp_loss"](net, p, x_e, x_p, x_p, lam,
                                                                                        wd_loss)),
        Mistake("Wasserstein gradient summed", "L_wd is a difference of means (Eq. 11): its gradient carries "
                "1/N_E and 1/N_π, not a sum over the rows", _wgan_wd_summed),
        Mistake("λ ignored", "the loss is −L_wd + λ L_gp (Eq. 13)",
                lambda net, p, x_e, x_p, x_hat, lam=10.0, wd_loss="wd": R["wgan_gp_loss"](net, p, x_e, x_p, x_hat,
                                                                                        1.0, wd_loss)),
        Mistake("λ missing from the penalty's gradient", "the gradient of λ L_gp is λ times the second sweep's",
                _wgan_combine(lam_in_grad=False)),
        Mistake("sign of the penalty", "the critic minimises −L_wd + λ L_gp: the penalty is added",
                _wgan_combine(gp_sign=-1.0)),
    ),
    "gae": (
        Mistake("bootstrapping after termination", "a terminated step has no future: δ = r − V(s)",
                _gae_inputs(lambda r, v, nv, te, tr: (r, v, nv, np.zeros_like(te), te | tr))),
        Mistake("not bootstrapping after truncation", "a truncated step (time limit) still has a future: "
                "δ = r + γ V(s′) − V(s), with s′ the true final state",
                _gae_inputs(lambda r, v, nv, te, tr: (r, v, nv, te | tr, np.zeros_like(tr)))),
        Mistake("advantage not reset at a truncation", "Â_t = δ_t + γλ (1 − done_t) Â_t+1 with done = terminated ∨ "
                "truncated: the next row belongs to a new episode",
                _gae_inputs(lambda r, v, nv, te, tr: (r, v, nv, te, np.zeros_like(tr)))),
        Mistake("bootstrapping from the next row", "V(s′) of the true next state, not V of the next row "
                "(after an episode end that row is the reset state)",
                _gae_inputs(lambda r, v, nv, te, tr: (r, v, np.append(v[1:], nv[-1]), te, tr))),
        Mistake("λ inside δ", "δ_t = r_t + γ (1 − term_t) V(s′_t) − V(s_t) has γ alone; λ enters only the trace "
                "Â_t = δ_t + γλ (1 − done_t) Â_t+1", _gae_loop(lam_in_delta=True)),
        Mistake("done mask shifted by one step", "the trace is cut by step t's own end: (1 − done_t), not "
                "(1 − done_t+1)", _gae_loop(mask_shift=True)),
        Mistake("γ missing from the trace", "Â_t = δ_t + γλ (1 − done_t) Â_t+1: the trace decays by γλ, not λ",
                _gae_gamma),
        Mistake("λ missing from the trace", "Â_t = δ_t + γλ (1 − done_t) Â_t+1",
                lambda r, v, nv, te, tr, gamma, lam: R["gae"](r, v, nv, te, tr, gamma, 1.0)),
        Mistake("returns without V", "the value target is Â + V(s)",
                _outputs(R["gae"], lambda out, *args: (out[0], out[0]))),
    ),
    "gaussian_log_prob_backward": (
        Mistake("log-std gradient missing the −1", "∂logπ/∂ℓ = (a − μ)²/σ² − 1: the −ℓ term of log π",
                _log_prob_change(dlog_std_shift=True)),
        Mistake("log-std gradient with σ for σ²", "∂logπ/∂ℓ = (a − μ)²/σ² − 1", _log_prob_change(dlog_std_sigma=True)),
        Mistake("log-std gradient not summed over the batch", "ℓ is one vector shared by every state: dℓ = Σ_n (A,)",
                _log_prob_change(per_sample=True)),
        Mistake("mean gradient missing 1/σ", "∂logπ/∂μ = (a − μ)/σ²: σ squared, not (a − μ)/σ",
                _log_prob_change(dmean_sigma=True)),
        Mistake("sign of the mean gradient", "∂logπ/∂μ = (a − μ)/σ², not (μ − a)/σ²",
                _log_prob_change(dmean_scale=-1.0)),
        Mistake("upstream gradient dropped", "multiply by the incoming dlogπ (N,)",
                lambda dlogp, a, mean, log_std: R["gaussian_log_prob_backward"](np.ones_like(dlogp), a, mean, log_std)),
    ),
    "clipped_surrogate": (
        Mistake("max instead of min", "L^CLIP is the pessimistic bound min(r Â, clip(r) Â)",
                _surrogate(np.maximum, lambda s1, s2, inside: s1 >= s2)),
        Mistake("clip on both sides whatever the sign of Â", "min(r Â, clip(r) Â) clips only where the change helps",
                _surrogate(lambda s1, s2: s2, lambda s1, s2, inside: inside)),
        Mistake("gradient mask on the wrong side", "∂L/∂r = −Â where r Â is the smaller term, 0 where the clip binds",
                _surrogate(np.minimum, lambda s1, s2, inside: s1 > s2)),
        Mistake("sign", "L^CLIP is maximised: the loss to minimise is −L^CLIP",
                _outputs(R["clipped_surrogate"], lambda out, *args: (-out[0], -out[1]))),
        Mistake("missing the 1/N", "L is a mean over the minibatch",
                _outputs(R["clipped_surrogate"], lambda out, r, *args: (out[0] * r.size, out[1] * r.size))),
    ),
    "bc_loss_and_grads": (
        Mistake("missing the 1/N", "L = −mean log π", _bc_change(times_n=True)),
        Mistake("sign", "minimise −log π: the gradient of +mean log π points uphill", _bc_change(grad_sign=-1.0)),
        Mistake("log-std gradient wrong", "∂(−mean logπ)/∂ℓ = −mean((a − μ)²/σ² − 1)",
                _bc_change(log_std=lambda g: g - 1.0)),
        Mistake("log-std not learned", "ℓ is a parameter too: grads['log_std']", _bc_change(log_std=np.zeros_like)),
    ),
    "sigmoid": (
        Mistake("overflow", "1/(1 + e^{−x}) overflows for x ≪ 0: use e^{−|x|}",
                _naive(lambda x: 1.0 / (1.0 + np.exp(-x)))),
        Mistake("σ(−x)", "σ(x) = 1/(1 + e^{−x}) grows with x", lambda x: R["sigmoid"](-np.asarray(x))),
    ),
    "exp": (
        Mistake("no cap", "e^x overflows beyond x ≈ 709: cap the exponent at EXP_CAP = 50", _naive(np.exp)),
        Mistake("e^{−x}", "the exp shape is e^x: it grows with the critic's output",
                _naive(lambda x: np.exp(np.minimum(-x, 50.0)))),
    ),
    "softplus": (
        Mistake("overflow", "log(1 + e^x) overflows for x ≫ 0: max(x, 0) + log1p(e^{−|x|})",
                _naive(lambda x: np.log(1.0 + np.exp(x)))),
        Mistake("e^{−x} for e^{−|x|}", "max(x, 0) + log1p(e^{−|x|}): the absolute value keeps the exponent ≤ 0",
                _naive(lambda x: np.maximum(x, 0.0) + np.log1p(np.exp(-x)))),
    ),
    "neg_exp": (
        Mistake("overflow", "−e^{−x} overflows for x ≪ 0: cap the exponent at EXP_CAP = 50",
                _naive(lambda x: -np.exp(-x))),
        Mistake("sign of the exponent", "−e^{−x}: negative and increasing",
                _naive(lambda x: -np.exp(np.minimum(x, 50.0)))),
    ),
    "log_sigmoid": (
        Mistake("log of σ", "log σ(x) = −log(1 + e^{−x}) computed as log of a σ that rounds to 0 for x ≪ 0: "
                "−(max(−x, 0) + log1p(e^{−|x|}))", _naive(lambda x: np.log(R["sigmoid"](x)))),
        Mistake("−softplus(x)", "log σ(x) = −softplus(−x)", _naive(lambda x: -R["softplus"](x))),
    ),
}
"""name -> its known-wrong variants."""
