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
from .reference import REFERENCE
from .variants import (F_PRIME_AT_OUTPUT, NO_F_PRIME, bc_change, first_sweep_with, gae_gamma, gae_inputs, gae_loop,
                       log_prob_change, mlp_backward_with, naive, outputs, penalty_no_guard, penalty_one_sided,
                       penalty_squared_norm, surrogate, transposed, wgan_combine, wgan_one_n, wgan_wd_summed,
                       with_grads, without_direct_w, without_second_derivative)

R = REFERENCE

MISTAKES: dict[str, tuple[Mistake, ...]] = {
    "linear_backward": (
        Mistake("transposed W", "dW = dzᵀ x has the shape of Wᵀ; dW = xᵀ dz (D_in, D_out)",
                with_grads(R["linear_backward"], transposed)),
        Mistake("dx = dz W", "the adjoint of x W is dz Wᵀ (W transposed)",
                outputs(R["linear_backward"], lambda out, dz, cache: (dz @ cache[1], out[1]))),
        Mistake("db not summed over the batch", "b is added to every row, so db = Σ_n dz (shape (D_out,))",
                with_grads(R["linear_backward"], lambda g, dz, cache: {**g, "b": dz})),
        Mistake("db averaged", "db = Σ_n dz, a sum: the loss already carries any 1/N",
                with_grads(R["linear_backward"], lambda g, dz, cache: {**g, "b": dz.mean(axis=0)})),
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
                mlp_backward_with(F_PRIME_AT_OUTPUT)),
        Mistake("missing f′", "dz = dh ⊙ f′(z) at every tanh layer", mlp_backward_with(NO_F_PRIME)),
        Mistake("tanh′ at the output layer", "the output layer is linear (identity, f′ = 1): tanh′ belongs to "
                "the hidden layers only", mlp_backward_with(lambda act, z: 1.0 - np.tanh(z) ** 2)),
        Mistake("transposed W", "dW_ℓ = h_ℓᵀ dz_ℓ has W_ℓ's shape", with_grads(R["mlp_backward"], transposed)),
    ),
    "input_gradient": (
        Mistake("missing f′", "s_ℓ = u_ℓ₊₁ ⊙ f′(z_ℓ) at every layer", first_sweep_with(NO_F_PRIME)),
        Mistake("f′ at the output", "f′ at the pre-activation z, not at y = f(z)",
                first_sweep_with(F_PRIME_AT_OUTPUT)),
        Mistake("transposed W", "u_ℓ = s_ℓ W_ℓᵀ (N, n_ℓ)", first_sweep_with(transpose=True)),
    ),
    "input_gradient_backward": (
        Mistake("missing f″ term", "z̄_ℓ = s̄_ℓ ⊙ u_ℓ₊₁ ⊙ f″(z_ℓ) enters the ordinary backward at every layer "
                "(it vanishes for ReLU, not for tanh)",
                without_second_derivative),
        Mistake("missing the direct W term", "u_ℓ = s_ℓ W_ℓᵀ reads W_ℓ itself: W̄_ℓ += ū_ℓᵀ s_ℓ",
                without_direct_w),
    ),
    "gradient_penalty": (
        Mistake("no guard at ‖g‖ = 0", "g/‖g‖ is 0/0 there: divide by max(‖g‖, tiny)", penalty_no_guard),
        Mistake("missing the 1/N", "L_gp is a mean over the N rows",
                outputs(R["gradient_penalty"], lambda out, g, lam=1.0: (out[0] * len(g), out[1] * len(g)))),
        Mistake("λ missing from dg", "dP/dg = (2λ/N)(‖g‖ − 1) g/‖g‖",
                outputs(R["gradient_penalty"], lambda out, g, lam=1.0: (out[0], out[1] / lam))),
        Mistake("penalty on ‖g‖²", "Eq. 12 penalises (‖g‖ − 1)², the norm itself", penalty_squared_norm),
        Mistake("one-sided penalty", "Eq. 12 penalises ‖g‖ < 1 as well as ‖g‖ > 1", penalty_one_sided),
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
        Mistake("one N for both means", "L_wd = mean_E D − mean_π D: each side's mean has its own N (N_E, N_π), "
                "not N_E + N_π", wgan_one_n),
        Mistake("Wasserstein gradient summed", "L_wd is a difference of means (Eq. 11): its gradient carries "
                "1/N_E and 1/N_π, not a sum over the rows", wgan_wd_summed),
        Mistake("λ ignored", "the loss is −L_wd + λ L_gp (Eq. 13)",
                lambda net, p, x_e, x_p, x_hat, lam=10.0, wd_loss="wd": R["wgan_gp_loss"](net, p, x_e, x_p, x_hat,
                                                                                        1.0, wd_loss)),
        Mistake("λ missing from the penalty's gradient", "the gradient of λ L_gp is λ times the second sweep's",
                wgan_combine(lam_in_grad=False)),
        Mistake("sign of the penalty", "the critic minimises −L_wd + λ L_gp: the penalty is added",
                wgan_combine(gp_sign=-1.0)),
    ),
    "gae": (
        Mistake("bootstrapping after termination", "a terminated step has no future: δ = r − V(s)",
                gae_inputs(lambda r, v, nv, te, tr: (r, v, nv, np.zeros_like(te), te | tr))),
        Mistake("not bootstrapping after truncation", "a truncated step (time limit) still has a future: "
                "δ = r + γ V(s′) − V(s), with s′ the true final state",
                gae_inputs(lambda r, v, nv, te, tr: (r, v, nv, te | tr, np.zeros_like(tr)))),
        Mistake("advantage not reset at a truncation", "Â_t = δ_t + γλ (1 − done_t) Â_t+1 with done = terminated ∨ "
                "truncated: the next row belongs to a new episode",
                gae_inputs(lambda r, v, nv, te, tr: (r, v, nv, te, np.zeros_like(tr)))),
        Mistake("bootstrapping from the next row", "V(s′) of the true next state, not V of the next row "
                "(after an episode end that row is the reset state)",
                gae_inputs(lambda r, v, nv, te, tr: (r, v, np.append(v[1:], nv[-1]), te, tr))),
        Mistake("λ inside δ", "δ_t = r_t + γ (1 − term_t) V(s′_t) − V(s_t) has γ alone; λ enters only the trace "
                "Â_t = δ_t + γλ (1 − done_t) Â_t+1", gae_loop(lam_in_delta=True)),
        Mistake("done mask shifted by one step", "the trace is cut by step t's own end: (1 − done_t), not "
                "(1 − done_t+1)", gae_loop(mask_shift=True)),
        Mistake("γ missing from the trace", "Â_t = δ_t + γλ (1 − done_t) Â_t+1: the trace decays by γλ, not λ",
                gae_gamma),
        Mistake("λ missing from the trace", "Â_t = δ_t + γλ (1 − done_t) Â_t+1",
                lambda r, v, nv, te, tr, gamma, lam: R["gae"](r, v, nv, te, tr, gamma, 1.0)),
        Mistake("returns with V(s′)", "the value target is Â_t + V(s_t), the value of the state the step starts "
                "from", lambda r, v, nv, te, tr, gamma, lam: (lambda adv: (adv, adv + nv))(
                    R["gae"](r, v, nv, te, tr, gamma, lam)[0])),
        Mistake("returns without V", "the value target is Â + V(s)",
                outputs(R["gae"], lambda out, *args: (out[0], out[0]))),
    ),
    "gaussian_log_prob_backward": (
        Mistake("log-std gradient missing the −1", "∂logπ/∂ℓ = (a − μ)²/σ² − 1: the −ℓ term of log π",
                log_prob_change(dlog_std_shift=True)),
        Mistake("log-std gradient with σ for σ²", "∂logπ/∂ℓ = (a − μ)²/σ² − 1", log_prob_change(dlog_std_sigma=True)),
        Mistake("log-std gradient not summed over the batch", "ℓ is one vector shared by every state: dℓ = Σ_n (A,)",
                log_prob_change(per_sample=True)),
        Mistake("mean gradient missing 1/σ", "∂logπ/∂μ = (a − μ)/σ²: σ squared, not (a − μ)/σ",
                log_prob_change(dmean_sigma=True)),
        Mistake("sign of the mean gradient", "∂logπ/∂μ = (a − μ)/σ², not (μ − a)/σ²",
                log_prob_change(dmean_scale=-1.0)),
        Mistake("upstream gradient dropped", "multiply by the incoming dlogπ (N,)",
                lambda dlogp, a, mean, log_std: R["gaussian_log_prob_backward"](np.ones_like(dlogp), a, mean, log_std)),
    ),
    "clipped_surrogate": (
        Mistake("max instead of min", "L^CLIP is the pessimistic bound min(r Â, clip(r) Â)",
                surrogate(np.maximum, lambda s1, s2, inside: s1 >= s2)),
        Mistake("clip on both sides whatever the sign of Â", "min(r Â, clip(r) Â) clips only where the change helps",
                surrogate(lambda s1, s2: s2, lambda s1, s2, inside: inside)),
        Mistake("gradient mask on the wrong side", "∂L/∂r = −Â where r Â is the smaller term, 0 where the clip binds",
                surrogate(np.minimum, lambda s1, s2, inside: s1 > s2)),
        Mistake("sign", "L^CLIP is maximised: the loss to minimise is −L^CLIP",
                outputs(R["clipped_surrogate"], lambda out, *args: (-out[0], -out[1]))),
        Mistake("missing the 1/N", "L is a mean over the minibatch",
                outputs(R["clipped_surrogate"], lambda out, r, *args: (out[0] * r.size, out[1] * r.size))),
    ),
    "bc_loss_and_grads": (
        Mistake("missing the 1/N", "L = −mean log π", bc_change(times_n=True)),
        Mistake("sign", "minimise −log π: the gradient of +mean log π points uphill", bc_change(grad_sign=-1.0)),
        Mistake("log-std gradient wrong", "∂(−mean logπ)/∂ℓ = −mean((a − μ)²/σ² − 1)",
                bc_change(log_std=lambda g: g - 1.0)),
        Mistake("log-std not learned", "ℓ is a parameter too: grads['log_std']", bc_change(log_std=np.zeros_like)),
    ),
    "sigmoid": (
        Mistake("overflow", "1/(1 + e^{−x}) overflows for x ≪ 0: use e^{−|x|}",
                naive(lambda x: 1.0 / (1.0 + np.exp(-x)))),
        Mistake("σ(−x)", "σ(x) = 1/(1 + e^{−x}) grows with x", lambda x: R["sigmoid"](-np.asarray(x))),
    ),
    "exp": (
        Mistake("no cap", "e^x overflows beyond x ≈ 709: cap the exponent at EXP_CAP = 50", naive(np.exp)),
        Mistake("e^{−x}", "the exp shape is e^x: it grows with the critic's output",
                naive(lambda x: np.exp(np.minimum(-x, 50.0)))),
    ),
    "softplus": (
        Mistake("overflow", "log(1 + e^x) overflows for x ≫ 0: max(x, 0) + log1p(e^{−|x|})",
                naive(lambda x: np.log(1.0 + np.exp(x)))),
        Mistake("e^{−x} for e^{−|x|}", "max(x, 0) + log1p(e^{−|x|}): the absolute value keeps the exponent ≤ 0",
                naive(lambda x: np.maximum(x, 0.0) + np.log1p(np.exp(-x)))),
    ),
    "neg_exp": (
        Mistake("overflow", "−e^{−x} overflows for x ≪ 0: cap the exponent at EXP_CAP = 50",
                naive(lambda x: -np.exp(-x))),
        Mistake("sign of the exponent", "−e^{−x}: negative and increasing",
                naive(lambda x: -np.exp(np.minimum(x, 50.0)))),
    ),
    "log_sigmoid": (
        Mistake("log of σ", "log σ(x) = −log(1 + e^{−x}) computed as log of a σ that rounds to 0 for x ≪ 0: "
                "−(max(−x, 0) + log1p(e^{−|x|}))", naive(lambda x: np.log(R["sigmoid"](x)))),
        Mistake("−softplus(x)", "log σ(x) = −softplus(−x)", naive(lambda x: -R["softplus"](x))),
    ),
}
"""name -> its known-wrong variants."""
