"""Homework, chapter 02: the input gradient g = ∂D/∂x and the double backprop behind the penalty.

Replace each ``raise NotImplementedError(...)`` with your code, then grade it:

    python -m wdail_np grade ch02

The critic D is an ``MLP`` with a scalar output. Forward: z_ℓ = h_ℓ W_ℓ + b_ℓ, h_ℓ₊₁ = f_ℓ(z_ℓ),
D = h_L. Both sweeps are graded with tanh, whose f″ is not zero: an implementation that forgets
the f″ terms passes with ReLU and fails here. Once both pass, ``train --homework`` uses them for
the critic's gradient penalty in a real run.
"""
import numpy as np

from wdail_np.imitation.double_backprop import InputGradCache


def input_gradient(net, params, x):
    """First sweep: g = ∂D/∂x for every row of x.  x (N, d) -> g (N, d), cache.

    Run ``net.forward(params, x)`` (it returns D (N, 1) and an ``MLPCache`` whose ``hs`` and ``zs``
    are each layer's input and pre-activation), then go down from the seed u_L = ∂D/∂D = 1 (N, 1):

        s_ℓ = u_ℓ₊₁ ⊙ f′_ℓ(z_ℓ)     (N, n_ℓ₊₁)
        u_ℓ = s_ℓ W_ℓᵀ             (N, n_ℓ)        g = u_0

    Return ``(g, InputGradCache(hs, zs, ss, us, params, acts, D[:, 0]))`` with
    ss = [s_0 … s_L−1], us = [u_0 … u_L] (us[L] the seed) and acts = net.activations(): the
    package's second sweep reads this cache, so yours can feed it (and the other way round).
    """
    raise NotImplementedError("input_gradient: start like MLP.backward with a seed of ones at the output, "
                              "and keep every intermediate adjoint (hint: samples do not interact, one batched sweep)")


def input_gradient_backward(dg, cache):
    """Second sweep: the gradient of a scalar P(g) for every parameter (and x), given dg = ∂P/∂g.

    dg     (N, d)  e.g. the gradient penalty's ∂L_gp/∂g
    cache  the ``InputGradCache`` of ``input_gradient`` (fields hs, zs, ss, us, params, acts;
           ``act.df`` and ``act.d2f`` give f′ and f″)

    Returns ``(dx, grads)``: dx (N, d), grads keyed like ``cache.params``. The first sweep is a
    graph z_ℓ → s_ℓ → u_ℓ on top of the forward pass; run its adjoints, bars for ∂P/∂(·):

    (a) up the layers, ℓ = 0 … L−1, from ū_0 = dg:
        s̄_ℓ = ū_ℓ W_ℓ;   W̄_ℓ += ū_ℓᵀ s_ℓ;   ū_ℓ₊₁ = s̄_ℓ ⊙ f′_ℓ(z_ℓ);   z̄_ℓ = s̄_ℓ ⊙ u_ℓ₊₁ ⊙ f″_ℓ(z_ℓ)
    (b) down the layers, ℓ = L−1 … 0, an ordinary backward pass with z̄_ℓ injected:
        dz_ℓ = z̄_ℓ + dh_ℓ₊₁ ⊙ f′_ℓ(z_ℓ)  (dh_L = 0);   W̄_ℓ += h_ℓᵀ dz_ℓ;   b̄_ℓ += Σ dz_ℓ;   dh_ℓ = dz_ℓ W_ℓᵀ
    """
    raise NotImplementedError("input_gradient_backward: draw the first sweep as a graph on top of the forward pass, "
                              "then backpropagate through it (hint: it runs from the bottom layer up)")
