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

    ``net.forward(params, x)`` returns D (N, 1) and an ``MLPCache`` whose ``hs`` and ``zs`` are each
    layer's input h_ℓ (N, n_ℓ) and pre-activation z_ℓ (N, n_ℓ₊₁).

    Return ``(g, InputGradCache(hs, zs, ss, us, params, acts, D[:, 0]))`` with, per layer ℓ = 0 … L−1,
    ss[ℓ] = ∂D/∂z_ℓ (N, n_ℓ₊₁) and us[ℓ] = ∂D/∂h_ℓ (N, n_ℓ), us[L] = ∂D/∂D = ones (N, 1), g = us[0],
    and acts = net.activations(): the package's second sweep reads this cache, so yours can feed it
    (and the other way round). Hints: notebooks/solutions/02_input_gradients_and_double_backprop.md#hints-input-gradient.
    """
    raise NotImplementedError("input_gradient: which upstream gradient at the output makes chapter 1's backward give "
                              "the gradient of the sum of D over the rows? Keep every intermediate adjoint "
                              "(hint: samples do not interact, one batched sweep)")


def input_gradient_backward(dg, cache):
    """Second sweep: the gradient of a scalar P(g) for every parameter (and x), given dg = ∂P/∂g.

    dg     (N, d)  e.g. the gradient penalty's ∂L_gp/∂g
    cache  the ``InputGradCache`` of ``input_gradient`` (fields hs, zs, ss, us, params, acts;
           ``act.df`` and ``act.d2f`` give f′ and f″)

    Returns ``(dx, grads)``: dx = ∂P/∂x (N, d) and grads keyed like ``cache.params``, each ∂P/∂(that
    array) with its shape (the output bias's is zeros: P reads g only). Chapter 02, section 3, draws
    the graph to differentiate. Hints: notebooks/solutions/02_input_gradients_and_double_backprop.md#hints-input-gradient-backward.
    """
    raise NotImplementedError("input_gradient_backward: draw the first sweep as a graph on top of the forward pass, "
                              "then backpropagate through it (hint: find every edge that reads W_l, and in which "
                              "order each chain of adjoints must run)")
