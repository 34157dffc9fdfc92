"""The double backprop behind the gradient penalty: ∂L_gp/∂w for an MLP critic, by hand.

    L_gp = mean_n (‖∇_x D(x̂_n)‖₂ − 1)²                                       (paper Eq. 12)

∂L_gp/∂w needs the derivative of the input gradient ∇_x D with respect to the weights:
``input_gradient`` is the first sweep (it computes g = ∂D/∂x), ``gradient_penalty`` the penalty
and its gradient ∂P/∂g, ``input_gradient_backward`` the second sweep (it pushes ∂P/∂g back to
every parameter). Both sweeps are written out by hand; the second is exact for smooth
activations (tanh), where f″ ≠ 0. Chapter 2 derives them; the losses of ``adversary_losses`` use
them for the penalty.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..nn.mlp import MLP

# ---------------------------------------------------------------------------------------------
# First sweep: the input gradient g = ∂D/∂x
# ---------------------------------------------------------------------------------------------


class InputGradCache(NamedTuple):
    """Everything the second sweep reads. Per layer ℓ = 0 … L−1 of the MLP:

    hs[ℓ] (N, n_ℓ)     input of layer ℓ (hs[0] = x)
    zs[ℓ] (N, n_ℓ₊₁)   pre-activation z_ℓ = h_ℓ W_ℓ + b_ℓ
    ss[ℓ] (N, n_ℓ₊₁)   s_ℓ = u_ℓ₊₁ ⊙ f′_ℓ(z_ℓ)
    us[ℓ] (N, n_ℓ)     u_ℓ = ∂D/∂h_ℓ; us[L] = 1 is the seed, us[0] = g
    """

    hs: list
    zs: list
    ss: list
    us: list
    params: dict
    acts: list
    D: np.ndarray  # (N,) the critic values D(x)
    dfs: list = None   # f′_ℓ(z_ℓ), computed once in the first sweep and reused by the second
    d2fs: list = None  # f″_ℓ(z_ℓ)


def input_gradient(net: MLP, params: dict, x: np.ndarray):
    """g = ∂D/∂x for every row of x, by hand. x (N, d) -> g (N, d), cache.

    D must be scalar (``net.sizes[-1] == 1``). Forward: z_ℓ = h_ℓ W_ℓ + b_ℓ, h_ℓ₊₁ = f_ℓ(z_ℓ),
    D = h_L. Backward from the seed u_L = ∂D/∂h_L = 1 (samples do not interact, so one
    batched sweep gives every per-sample gradient):

        s_ℓ = u_ℓ₊₁ ⊙ f′_ℓ(z_ℓ)        (N, n_ℓ₊₁)
        u_ℓ = s_ℓ W_ℓᵀ                (N, n_ℓ)      =  ∂D/∂h_ℓ
        g   = u_0

    This is ``MLP.backward`` with dy = 1, keeping s_ℓ and u_ℓ (and skipping dW, db).
    """
    assert net.sizes[-1] == 1, f"the input gradient needs a scalar critic, got sizes {net.sizes}"
    x = np.asarray(x, dtype=params["W0"].dtype)
    assert x.ndim == 2 and x.shape[1] == net.sizes[0], f"x {x.shape} vs input size {net.sizes[0]}"
    D, (hs, zs, _) = net.forward(params, x)  # D (N, 1)
    acts = net.activations()
    L = net.num_layers
    us = [None] * (L + 1)
    ss = [None] * L
    us[L] = np.ones_like(D)  # u_L = ∂D/∂D = 1                       (N, 1)
    # f′(z), f″(z) from the layer outputs h_ℓ₊₁ = f(z_ℓ) where we have them (cheaper than f(z) again)
    outs = hs[1:] + [D]
    dfs = [acts[l].df_y(outs[l]) for l in range(L)]
    d2fs = [acts[l].d2f_y(outs[l]) for l in range(L)]
    for l in reversed(range(L)):
        ss[l] = us[l + 1] * dfs[l]  # s = u ⊙ f′(z)                     (N, n_ℓ₊₁)
        us[l] = ss[l] @ params[f"W{l}"].T  # u_ℓ = s Wᵀ              (N, n_ℓ)
    return us[0], InputGradCache(hs, zs, ss, us, params, acts, D[:, 0], dfs, d2fs)


# ---------------------------------------------------------------------------------------------
# Second sweep: double backprop of a scalar P(g)
# ---------------------------------------------------------------------------------------------
def input_gradient_backward(dg: np.ndarray, cache: InputGradCache):
    """Gradient of a scalar P(g) with respect to every parameter (and x), given dg = ∂P/∂g.

    Returns ``(dx, grads)``, grads keyed like the parameters. The first sweep (see
    ``input_gradient``) is a computation graph z_ℓ → s_ℓ → u_ℓ built on top of the forward
    pass; the second sweep runs its adjoints, bars denoting ∂P/∂(·):

    (a) up the layers, ℓ = 0 … L−1, starting from ū_0 = ∂P/∂g (notes §7):

        s̄_ℓ   = ū_ℓ W_ℓ                     from u_ℓ = s_ℓ W_ℓᵀ     (N, n_ℓ₊₁)
        W̄_ℓ  += ū_ℓᵀ s_ℓ                    (same product, the W factor)
        ū_ℓ₊₁ = s̄_ℓ ⊙ f′_ℓ(z_ℓ)             from s_ℓ = u_ℓ₊₁ ⊙ f′_ℓ(z_ℓ), the u factor
        z̄_ℓ   = s̄_ℓ ⊙ u_ℓ₊₁ ⊙ f″_ℓ(z_ℓ)     the same product, the f′(z) factor

       ū_L is the adjoint of the constant seed u_L = 1 and is dropped.

    (b) down the layers, ℓ = L−1 … 0: an ordinary backward pass through the forward graph
        z_ℓ = h_ℓ W_ℓ + b_ℓ, h_ℓ₊₁ = f_ℓ(z_ℓ), with z̄_ℓ injected at every layer:

        dz_ℓ  = z̄_ℓ + dh_ℓ₊₁ ⊙ f′_ℓ(z_ℓ)     (dh_L = 0: P does not read D itself)
        W̄_ℓ  += h_ℓᵀ dz_ℓ;   b̄_ℓ += Σ_n dz_ℓ;   dh_ℓ = dz_ℓ W_ℓᵀ;   dx = dh_0

    The z̄ terms carry f″. They vanish for ReLU (f″ = 0 almost everywhere), which is why an
    implementation that forgets them passes every ReLU test and is wrong for tanh (that mistake
    is in the homework's catalogue, ``teaching.homework.mistakes.without_second_derivative``).
    """
    hs, zs, ss, us, params, acts = cache.hs, cache.zs, cache.ss, cache.us, cache.params, cache.acts
    dfs = cache.dfs if cache.dfs is not None else [a.df(z) for a, z in zip(acts, zs)]
    d2fs = cache.d2fs if cache.d2fs is not None else [a.d2f(z) for a, z in zip(acts, zs)]
    assert dg.shape == us[0].shape, f"dg {dg.shape} vs g {us[0].shape}"
    L = len(zs)
    grads = {k: np.zeros_like(p) for k, p in params.items()}

    # (a) the adjoint of the first sweep, bottom to top
    dz_direct = [None] * L
    du = dg  # ū_0 = ∂P/∂g                                             (N, n_0)
    for l in range(L):
        W = params[f"W{l}"]
        ds = du @ W  # s̄ = ū W                                         (N, n_ℓ₊₁)
        grads[f"W{l}"] += du.T @ ss[l]  # W̄ += ūᵀ s                      (n_ℓ, n_ℓ₊₁)
        dz_direct[l] = ds * us[l + 1] * d2fs[l]  # z̄ = s̄ ⊙ u ⊙ f″(z)
        du = ds * dfs[l]  # ū_ℓ₊₁ = s̄ ⊙ f′(z)                           (N, n_ℓ₊₁)

    # (b) ordinary backward through the forward pass, top to bottom
    dh = np.zeros_like(us[L])  # dh_L = ∂P/∂D = 0                         (N, 1)
    for l in reversed(range(L)):
        dz = dz_direct[l] + dh * dfs[l]  # (N, n_ℓ₊₁)
        grads[f"W{l}"] += hs[l].T @ dz
        grads[f"b{l}"] += dz.sum(axis=0)
        dh = dz @ params[f"W{l}"].T  # (N, n_ℓ)
    return dh, grads


# ---------------------------------------------------------------------------------------------
# The penalty
# ---------------------------------------------------------------------------------------------
def gradient_penalty(g: np.ndarray, lam: float = 1.0, tiny: float = 1e-12):
    """P = λ · mean_n (‖g_n‖ − 1)² and dP/dg = (2λ/N)(‖g_n‖ − 1) g_n / ‖g_n‖.  g (N, d).

    With λ = 1 this is L_gp (paper Eq. 12). At ‖g_n‖ = 0 the norm has no gradient; g_n/‖g_n‖
    is then taken as 0 (the guard ``max(‖g‖, tiny)``), so the row contributes P but no
    gradient and nothing is NaN.
    """
    assert g.ndim == 2, f"g must be (N, d), got {g.shape}"
    norm = np.sqrt(np.sum(g * g, axis=1, keepdims=True))  # (N, 1)
    gap = norm - 1.0
    P = lam * float(np.mean(gap * gap))
    dg = (2.0 * lam / g.shape[0]) * gap * g / np.maximum(norm, tiny)  # (N, d); 0 where ‖g‖ = 0
    return P, dg
