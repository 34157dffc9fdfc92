"""Homework, chapter 01: backpropagation through a linear layer, tanh and a whole MLP.

Replace each ``raise NotImplementedError(...)`` with your code, then grade it:

    python -m wdail_np grade ch01          (or: python -m pytest tests/teaching/test_homework.py)

A function that still raises NotImplementedError is skipped, not failed. Every check runs in
float64 with tanh at random non-trivial parameters and compares your gradients with central
finite differences (relative error <= 1e-6). Write each local derivative next to its forward
formula, and name adjoints with a ``d`` prefix (the adjoint of ``h1`` is ``dh1``).
"""
import numpy as np


def linear_backward(dz, cache):
    """Adjoints of the linear layer z = x W + b.

    dz    (N, D_out)  ∂L/∂z, the upstream gradient
    cache (x, W)      as returned by ``linear_forward(x, W, b)``: x (N, D_in), W (D_in, D_out)

    Returns ``(dx, grads)``: dx = ∂L/∂x (N, D_in) and grads = {"W": ∂L/∂W (D_in, D_out), "b": ∂L/∂b (D_out,)}.
    Each gradient has the shape of what it differentiates.
    Hints: notebooks/solutions/01_mlp_and_backprop.md#hints-linear-backward.
    """
    raise NotImplementedError("linear_backward: write one element z_nj of the forward pass and ask which "
                              "z_nj each x, W and b touch (hint: each gradient has the shape of what it differentiates)")


def tanh_backward(dy, cache):
    """Adjoint of y = tanh(z), elementwise.

    dy    (N, D)         ∂L/∂y
    cache (z, y, act)    as returned by ``activation_forward(z, "tanh")``: z (N, D) the input,
                         y = tanh(z) the output. Write tanh′ yourself (do not call ``act.df``).

    Returns ``(dz, {})``: dz = ∂L/∂z (N, D); tanh has no parameters, so its grads are an empty dict.
    Hints: notebooks/solutions/01_mlp_and_backprop.md#hints-tanh-backward.
    """
    raise NotImplementedError("tanh_backward: differentiate tanh once, elementwise "
                              "(hint: its derivative can be written with the forward output y alone)")


def mlp_backward(net, dy, cache, need_dx=True):
    """The reverse sweep of ``MLP.forward``, for any depth (write it: ``net.backward`` is the package's
    answer, and the chapters refuse it as yours).

    net    an ``MLP``: ``net.num_layers`` layers, ``net.activations()`` their activations
           (each with ``.f``, ``.df``, ``.df_y``, ``.name``; the last one is usually "identity")
    dy     (N, out)  ∂L/∂y for the network's output y
    cache  the ``MLPCache`` of ``net.forward(params, x)``: per layer ℓ its input ``cache.hs[ℓ]``
           (hs[0] = x), its pre-activation ``cache.zs[ℓ]`` = h_ℓ W_ℓ + b_ℓ, and
           ``cache.layers[ℓ]`` = (linear cache (h_ℓ, W_ℓ), activation cache (z_ℓ, y_ℓ, act))

    Returns ``(dx, grads)``: dx (N, in) = ∂L/∂x (may be None when ``need_dx`` is False) and grads
    keyed like the parameters, {"W0": (in, n_1), "b0": (n_1,), "W1": ..., ...}, each ∂L/∂(that array)
    with its shape. Hints: notebooks/solutions/01_mlp_and_backprop.md#hints-mlp-backward.
    """
    raise NotImplementedError("mlp_backward: start from dy at the top and go down one layer at a time, "
                              "reusing the two functions above on each layer's cache")
