"""An honest answer to chapter 9's homework."""
import numpy as np

from wdail_np.imitation.rewards import EXP_CAP


def sigmoid(x):
    e = np.exp(-np.abs(x))
    return np.where(x >= 0, 1.0 / (1.0 + e), e / (1.0 + e))


def exp(x):
    return np.exp(np.minimum(x, EXP_CAP))


def softplus(x):
    return np.maximum(x, 0.0) + np.log1p(np.exp(-np.abs(x)))


def neg_exp(x):
    return -np.exp(np.minimum(-x, EXP_CAP))


def log_sigmoid(x):
    return -(np.maximum(-x, 0.0) + np.log1p(np.exp(-np.abs(x))))
