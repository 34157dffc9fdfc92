"""The package's own implementations that the homework is graded against, in one place.

Every import of the rest of ``wdail_np`` made by the homework subpackage is here (the templates
only import what a student needs), so a move of the package's modules is a few lines to fix.

``REFERENCE`` maps each graded function's name, as the student's workspace spells it, to the
package's implementation with the same signature: a workspace function can take its place.
``TRAINING_FUNCTIONS`` are the names a training run takes in place of the package's.
"""
from __future__ import annotations

from wdail_np.experiments.overrides import (HOMEWORK_FUNCTIONS as TRAINING_FUNCTIONS, StudentExit, TimeLimitExceeded,
                                            exit_raises, time_limit)
from wdail_np.imitation import rewards
from wdail_np.imitation.bc import bc_loss_and_grads
from wdail_np.imitation.adversary_losses import wgan_gp_loss
from wdail_np.imitation.double_backprop import InputGradCache, gradient_penalty, input_gradient, input_gradient_backward
from wdail_np.checks.nn import random_params
from wdail_np.nn.distributions import gaussian_log_prob, gaussian_log_prob_backward
from wdail_np.checks.gradcheck import TOLERANCE, numerical_gradient, numerical_vjp, rel_error
from wdail_np.nn.layers import Activation, activation_backward, activation_forward, linear_backward, linear_forward
from wdail_np.nn.mlp import MLP
from wdail_np.rl.policy import GaussianPolicy
from wdail_np.io.files import write_csv, write_text_atomic
from wdail_np.rl.ppo import clipped_surrogate
from wdail_np.rl.rollout import gae

__all__ = ["Activation", "REFERENCE", "TRAINING_FUNCTIONS", "MLP", "GaussianPolicy", "InputGradCache", "TOLERANCE", "activation_forward",
           "clipped_surrogate", "gaussian_log_prob", "linear_forward", "numerical_gradient", "numerical_vjp",
           "random_params", "rel_error", "rewards", "StudentExit", "TimeLimitExceeded", "exit_raises", "time_limit",
           "write_csv", "write_text_atomic"]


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
