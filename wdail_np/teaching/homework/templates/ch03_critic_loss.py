"""Homework, chapter 03: the WGAN-GP critic loss (paper Eq. 11-13).

Replace each ``raise NotImplementedError(...)`` with your code, then grade it:

    python -m wdail_np grade ch03

    L_wd = mean_E D(x) − mean_π D(x)                                          (Eq. 11)
    L_gp = mean_n (‖∇_x D(x̂_n)‖ − 1)²,  x̂ = ε x_π + (1 − ε) x_E,  ε ~ U[0, 1]  (Eq. 12)
    the critic maximises L_wd − λ L_gp, i.e. minimises −L_wd + λ L_gp          (Eq. 13)

Once these pass, ``train --homework`` uses them for the critic in a real run.
"""
import numpy as np

# the two sweeps of chapter 02: the package's (or paste yours here once they pass)
from wdail_np.imitation.double_backprop import input_gradient, input_gradient_backward


def gradient_penalty(g, lam=1.0):
    """P = λ · mean_n (‖g_n‖ − 1)² and its gradient dP/dg.  g (N, d) -> (P float, dg (N, d)).

    A row with ‖g_n‖ = 0 (the norm has no derivative there) adds λ/N to P and a row of zeros to dg;
    nothing is NaN. Hints: notebooks/solutions/03_wasserstein_critic.md#hints-gradient-penalty.
    """
    raise NotImplementedError("gradient_penalty: Eq. 12, one norm per row; differentiate the norm first "
                              "(hint: guard the rows whose norm is 0)")


def wgan_gp_loss(net, params, x_expert, x_policy, x_hat, lam=10.0, wd_loss="wd"):
    """The critic's loss −L_wd + λ L_gp and its gradient for every parameter.

    net, params       the critic, an ``MLP`` with a scalar output, and its parameters
    x_expert (N_E, d), x_policy (N_π, d)   the two batches (their sizes may differ)
    x_hat (M, d)      the interpolates, where the penalty is taken; None or λ = 0: no penalty
                      (then parts["gp"] is 0.0 and parts["input_grad_norm"] NaN: nothing was measured)
    wd_loss           "wd" (Eq. 11, means for its sums) is what is graded; "tanh_wd" (the authors'
                      Wasserstein term on tanh D, chapter 07) is not graded, but a run that asks for it
                      calls yours with it: if you skip it, raise a ValueError that says so

    Returns ``(loss, parts, grads)``: loss a float, grads keyed like params, and parts a dict
    with "w_estimate" (L_wd), "gp" (L_gp, without λ), "input_grad_norm" (mean ‖∇_x D(x̂)‖),
    "d_expert" and "d_policy" (mean D on each side).

    The penalty's gradient comes from chapter 02's sweeps (imported above) and your
    ``gradient_penalty``. Hints: notebooks/solutions/03_wasserstein_critic.md#hints-wgan-gp-loss.
    """
    raise NotImplementedError("wgan_gp_loss: Eq. 11-13, one forward pass on both batches, then add the penalty's "
                              "gradient (hint: mind which side gets the minus)")
