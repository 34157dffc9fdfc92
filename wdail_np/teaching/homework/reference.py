"""The package's own implementations that the homework is graded against, in one place.

Every import of the rest of ``wdail_np`` made by the homework subpackage is here (the templates
only import what a student needs), so a move of the package's modules is a few lines to fix.

``REFERENCE`` maps each graded function's name, as the student's workspace spells it, to the
package's implementation with the same signature: a workspace function can take its place.
"""
from __future__ import annotations

import numpy as np

from wdail_np.imitation import rewards
from wdail_np.imitation.bc import bc_loss_and_grads
from wdail_np.imitation.critic import (InputGradCache, gradient_penalty, input_gradient, input_gradient_backward,
                                       wgan_gp_loss)
from wdail_np.nn.checks import random_params
from wdail_np.nn.distributions import gaussian_log_prob, gaussian_log_prob_backward
from wdail_np.nn.gradcheck import TOLERANCE, numerical_gradient, numerical_vjp, rel_error
from wdail_np.nn.layers import activation_backward, activation_forward, linear_backward, linear_forward
from wdail_np.nn.mlp import MLP
from wdail_np.rl.policy import GaussianPolicy
from wdail_np.rl.rollout import gae

__all__ = ["REFERENCE", "MLP", "GaussianPolicy", "InputGradCache", "TOLERANCE", "activation_forward",
           "clipped_surrogate", "gaussian_log_prob", "linear_forward", "numerical_gradient", "numerical_vjp",
           "random_params", "rel_error", "rewards"]


def clipped_surrogate(ratio: np.ndarray, adv: np.ndarray, clip: float):
    """L = −L^CLIP = −mean_t min(r_t Â_t, clip(r_t, 1−ε, 1+ε) Â_t) (paper Eq. 10) and ∂L/∂r.

    ratio, adv (n,) -> (loss, dratio (n,)). ∂L/∂r_t = −Â_t 1[r_t Â_t ≤ clip(r_t) Â_t] / n: zero
    exactly where the clipped term is the smaller one (the clip binds).
    PHASE 1: this moves into the package's PPO module, where ``ppo_loss_and_grads`` calls it.
    """
    clipped = np.clip(ratio, 1.0 - clip, 1.0 + clip)
    surr1, surr2 = ratio * adv, clipped * adv
    loss = -float(np.mean(np.minimum(surr1, surr2)))
    dratio = -adv * (surr1 <= surr2) / ratio.shape[0]
    return loss, dratio


REFERENCE = {
    # ch01: backprop
    "linear_backward": linear_backward,
    "tanh_backward": activation_backward,  # graded on caches of activation_forward(z, "tanh")
    "mlp_backward": MLP.backward,  # the method, unbound: mlp_backward(net, dy, cache, need_dx)
    # ch02: double backprop
    "input_gradient": input_gradient,
    "input_gradient_backward": input_gradient_backward,
    # ch03: the critic's loss
    "gradient_penalty": gradient_penalty,
    "wgan_gp_loss": wgan_gp_loss,
    # ch04: PPO
    "gae": gae,
    "gaussian_log_prob_backward": gaussian_log_prob_backward,
    "clipped_surrogate": clipped_surrogate,
    # ch06: behavioural cloning
    "bc_loss_and_grads": bc_loss_and_grads,
    # ch09: reward shapes
    **{name: rewards.SHAPES[name].fn for name in ("sigmoid", "exp", "softplus", "neg_exp", "log_sigmoid")},
}
"""name -> the package's implementation (same signature as the workspace's function)."""
