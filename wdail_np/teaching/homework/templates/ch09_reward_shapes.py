"""Homework, chapter 09: the paper's reward shapes r = f(D(s, a)) in a form that stays finite.

Replace each ``raise NotImplementedError(...)`` with your code, then grade it:

    python -m wdail_np grade ch09

Each function takes the critic's outputs x (any shape) and returns f(x) (same shape, float64).
The grader also calls them at |x| up to 1000 with numpy set to *raise* on overflow, division
by zero and invalid values: the textbook formulas overflow there; a critic that drifts reaches
such values, and one inf in a reward ruins the whole PPO update. (The linear shape f(x) = x
needs nothing.) Underflow to 0 is fine.
"""
import numpy as np

from wdail_np.imitation.rewards import EXP_CAP  # 50: exp and neg_exp cap their exponent here


def sigmoid(x):
    """σ(x) = 1 / (1 + e^{−x}) ∈ (0, 1).  x (any shape) -> (same shape), float64."""
    raise NotImplementedError("sigmoid: split by the sign of x (hint: compute e^{−|x|}, never e^{+large})")


def exp(x):
    """e^x with the exponent capped at EXP_CAP: e^{min(x, EXP_CAP)}.  x (any shape) -> (same shape)."""
    raise NotImplementedError("exp: cap the exponent at EXP_CAP")


def softplus(x):
    """−log(1 − σ(x)) = log(1 + e^x) > 0.  x (any shape) -> (same shape), float64."""
    raise NotImplementedError("softplus: split off the part that grows linearly (hint: np.log1p)")


def neg_exp(x):
    """−e^{−x} < 0, the exponent capped at EXP_CAP: −e^{min(−x, EXP_CAP)}.  x (any shape) -> (same shape)."""
    raise NotImplementedError("neg_exp: cap the exponent at EXP_CAP")


def log_sigmoid(x):
    """log σ(x) = −log(1 + e^{−x}) < 0.  x (any shape) -> (same shape), float64."""
    raise NotImplementedError("log_sigmoid: relate it to softplus (hint: never take the log of a σ that rounded to 0)")
