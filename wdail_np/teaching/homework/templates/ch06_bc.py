"""Homework, chapter 06: behavioural cloning, the negative log-likelihood and its gradient.

Replace the ``raise NotImplementedError(...)`` with your code, then grade it:

    python -m wdail_np grade ch06

    min_θ,ℓ  L(θ, ℓ) = −mean_i log π(a_i | s_i),   π(a|s) = N(μ_θ(s), diag(e^{2ℓ}))
"""
import numpy as np

# chapter 04's Gaussian: the package's (or paste yours here once it passes)
from wdail_np.nn.distributions import gaussian_log_prob, gaussian_log_prob_backward


def bc_loss_and_grads(policy, obs_n, actions):
    """L = −mean log π(a|s) over the batch and its gradient for every policy parameter.

    policy   a ``GaussianPolicy``: ``policy.net`` the mean MLP, ``policy.params`` its W*/b* and
             "log_std" (A,)
    obs_n (N, obs_dim)   normalised observations
    actions (N, A)       the expert's actions

    Returns ``(loss float, grads)``, grads keyed like ``policy.params`` (the mean network's
    W*/b* and "log_std" (A,)), each ∂L/∂(that array) with its shape. The mean network's forward
    pass is ``policy.net.forward(policy.params, obs_n)``.
    Hints: notebooks/solutions/06_behavioral_cloning.md#hints-bc-loss-and-grads.
    """
    raise NotImplementedError("bc_loss_and_grads: forward the mean network, then chain the Gaussian's backward "
                              "into the network's (hint: what is ∂L/∂log π for one sample?)")
