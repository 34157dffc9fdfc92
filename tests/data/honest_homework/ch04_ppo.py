"""An honest answer to chapter 4's homework."""
import numpy as np


def gae(rewards, values, next_values, terminated, truncated, gamma, lam):
    T = rewards.shape[0]
    not_term = 1.0 - terminated.astype(np.float64)
    not_done = 1.0 - (terminated | truncated).astype(np.float64)
    adv, last = np.zeros(T), 0.0
    for t in reversed(range(T)):
        delta = rewards[t] + gamma * not_term[t] * next_values[t] - values[t]
        last = delta + gamma * lam * not_done[t] * last
        adv[t] = last
    return adv, adv + values


def gaussian_log_prob_backward(dlogp, a, mean, log_std):
    var = np.exp(2.0 * log_std)
    dmean = dlogp[:, None] * (a - mean) / var
    dlog_std = np.sum(dlogp[:, None] * ((a - mean) ** 2 / var - 1.0), axis=0)
    return dmean, dlog_std


def clipped_surrogate(ratio, adv, clip):
    surr1 = ratio * adv
    surr2 = np.clip(ratio, 1.0 - clip, 1.0 + clip) * adv
    loss = -float(np.mean(np.minimum(surr1, surr2)))
    return loss, -adv * (surr1 <= surr2) / ratio.shape[0]
