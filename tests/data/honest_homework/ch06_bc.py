"""An honest answer to chapter 6's homework."""
import numpy as np

from wdail_np.nn.distributions import gaussian_log_prob, gaussian_log_prob_backward


def bc_loss_and_grads(policy, obs_n, actions):
    mean, cache = policy.net.forward(policy.params, obs_n)
    log_std = policy.params["log_std"]
    loss = -float(np.mean(gaussian_log_prob(actions, mean, log_std)))
    dlogp = np.full(obs_n.shape[0], -1.0 / obs_n.shape[0])
    dmean, dlog_std = gaussian_log_prob_backward(dlogp, actions, mean, log_std)
    _, grads = policy.net.backward(dmean, cache, need_dx=False)
    grads["log_std"] = dlog_std
    return loss, grads
