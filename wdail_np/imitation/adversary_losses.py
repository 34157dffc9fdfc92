"""The losses of WDAIL's critic (WGAN-GP) and GAIL's discriminator, deterministic given the
interpolates x̂ so that they can be gradient-checked (``critic_checks``); the containers that
train with them are in ``critic``.

    L_wd = mean_E D(x) − mean_π D(x)                               (paper Eq. 11)
    L_gp = mean_n (‖∇_x D(x̂_n)‖₂ − 1)²,  x̂ = ε x_π + (1−ε) x_E,  ε ~ U[0,1] per sample  (Eq. 12)
    max_w  L_wd − λ L_gp   (the critic);  min_θ L_wd  (the policy, through the reward)   (Eq. 13)

Here x = (s, a) concatenated and already normalised. The critic *minimises*
``loss = −L_wd + λ L_gp``; the penalty's parameter gradient is the double backprop of
``double_backprop`` (``input_gradient``, ``gradient_penalty``, ``input_gradient_backward``).
"""
from __future__ import annotations

import numpy as np

from ..nn.losses import bce_with_logits
from ..nn.mlp import MLP
from .double_backprop import gradient_penalty, input_gradient, input_gradient_backward


def _add(total: dict, grads: dict, scale: float = 1.0) -> None:
    for k, g in grads.items():
        total[k] += scale * g


def _penalty_terms(net: MLP, params: dict, x_hat, lam: float, grads: dict, overrides: dict | None = None):
    """λ L_gp on x̂, its parameter gradients added into ``grads``; returns (L_gp, mean ‖g‖).
    ``overrides`` may replace ``input_gradient``, ``gradient_penalty``, ``input_gradient_backward``."""
    if x_hat is None or lam == 0.0:
        return 0.0, float("nan")
    overrides = overrides or {}
    g, cache = overrides.get("input_gradient", input_gradient)(net, params, x_hat)  # first sweep   (N, d)
    gp, dg = overrides.get("gradient_penalty", gradient_penalty)(g)  # L_gp, ∂L_gp/∂g
    _, gp_grads = overrides.get("input_gradient_backward", input_gradient_backward)(dg, cache)  # second sweep
    _add(grads, gp_grads, lam)
    return gp, float(np.mean(np.linalg.norm(g, axis=1)))


CRITIC_LOSSES = ("wd", "tanh_wd")


def wgan_gp_loss(net: MLP, params: dict, x_expert: np.ndarray, x_policy: np.ndarray,
                 x_hat: np.ndarray | None, lam: float = 10.0, wd_loss: str = "wd", overrides: dict | None = None):
    """The critic's loss −L_wd + λ L_gp (to minimise; the negative of paper Eq. 13's inner max).

    x_expert (N_E, d) and x_policy (N_π, d) may differ in size; x_hat (M, d) are the
    interpolates (``None`` or λ = 0: no penalty, e.g. for weight clipping). Returns
    ``(loss, parts, grads)``, parts = {"w_estimate": L_wd (Eq. 11), "gp": L_gp (Eq. 12),
    "input_grad_norm": mean ‖∇_x D(x̂)‖, "d_expert", "d_policy"}.

    One forward pass on [x_E; x_π]; ∂(−L_wd)/∂D is −1/N_E on expert rows, +1/N_π on policy rows.

    ``wd_loss="tanh_wd"`` is what the authors' code does: the Wasserstein term is taken on
    tanh(D), L = mean_E tanh D − mean_π tanh D, while the penalty and the reward keep the raw D
    (notes §2.2 lists it among their code's inconsistencies). The term saturates once the two
    sides are separated by a few units, so it stops pushing D_E and D_π apart; the penalty
    still keeps |∇D| near 1 between them. ``w_estimate`` is then that tanh gap (at most 2), not
    a W1 estimate. "wd" (default) is the paper's Eq. 11, with means for its sums.

    ``overrides`` ({name: function}) may replace the double backprop's ``input_gradient``,
    ``input_gradient_backward`` and ``gradient_penalty`` (same signatures). ``wd_loss`` is checked
    where it is set (``ImitationConfig``, ``critic.Critic``), not here at every minibatch.
    """
    nE, nP = x_expert.shape[0], x_policy.shape[0]
    D, cache = net.forward(params, np.concatenate([x_expert, x_policy]))  # (N_E + N_π, 1)
    d_expert, d_policy = float(np.mean(D[:nE])), float(np.mean(D[nE:]))
    dD = np.concatenate([np.full((nE, 1), -1.0 / nE, dtype=D.dtype), np.full((nP, 1), 1.0 / nP, dtype=D.dtype)])
    if wd_loss == "tanh_wd":
        T = np.tanh(D)
        w = float(np.mean(T[:nE]) - np.mean(T[nE:]))
        dD = dD * (1.0 - T * T)  # d tanh(D)/dD
    else:
        w = d_expert - d_policy  # L_wd, Eq. 11
    _, grads = net.backward(dD, cache, need_dx=False)
    gp, gnorm = _penalty_terms(net, params, x_hat, lam, grads, overrides)
    parts = {"w_estimate": w, "gp": gp, "input_grad_norm": gnorm, "d_expert": d_expert,
             "d_policy": d_policy}
    return -w + lam * gp, parts, grads


def gail_loss(net: MLP, params: dict, x_expert: np.ndarray, x_policy: np.ndarray,
              x_hat: np.ndarray | None = None, lam: float = 0.0, overrides: dict | None = None):
    """GAIL discriminator loss: BCE(z_E, 1) + BCE(z_π, 0) [+ λ L_gp], z = net(x) the logit.

    Label convention: **expert = 1, policy = 0**, so σ(z) = D(s, a) is the probability that a
    pair is expert's, and the policy's reward −log(1 − D) = softplus(z) (``rewards.gail``)
    grows towards the expert. (The paper's Eq. 3 writes the opposite convention, D → 1 on
    the policy, whose reward is then −log D; the two are the same with D ↔ 1 − D.) Each side
    is averaged separately, so the classes weigh the same whatever N_E and N_π are. The
    optional penalty is the same L_gp on the logit's input gradient (λ = 0: off), its double
    backprop replaceable through ``overrides`` as in ``wgan_gp_loss``.

    Returns ``(loss, parts, grads)``, parts = {"bce", "gp", "w_estimate" (mean logit gap
    z_E − z_π, for logging alongside the critic), "expert_acc", "policy_acc", "input_grad_norm",
    "d_expert", "d_policy"}.
    """
    nE = x_expert.shape[0]
    z, cache = net.forward(params, np.concatenate([x_expert, x_policy]))  # (N_E + N_π, 1)
    zE, zP = z[:nE], z[nE:]
    lE, dzE = bce_with_logits(zE, np.ones_like(zE))  # expert = 1
    lP, dzP = bce_with_logits(zP, np.zeros_like(zP))  # policy = 0
    _, grads = net.backward(np.concatenate([dzE, dzP]), cache, need_dx=False)
    gp, gnorm = _penalty_terms(net, params, x_hat, lam, grads, overrides)
    parts = {"bce": lE + lP, "gp": gp, "w_estimate": float(np.mean(zE) - np.mean(zP)),
             "expert_acc": float(np.mean(zE > 0)), "policy_acc": float(np.mean(zP < 0)),
             "input_grad_norm": gnorm, "d_expert": float(np.mean(zE)), "d_policy": float(np.mean(zP))}
    return lE + lP + lam * gp, parts, grads


def clip_weights(params: dict, c: float) -> None:
    """The original WGAN's Lipschitz device (Arjovsky et al. 2017): every parameter to [−c, c]."""
    for p in params.values():
        np.clip(p, -c, c, out=p)
