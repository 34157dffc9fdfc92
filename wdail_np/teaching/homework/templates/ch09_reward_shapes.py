"""Homework, chapter 09: the paper's reward shapes r = f(D(s, a)) in a form that stays finite.

Replace each ``raise NotImplementedError(...)`` with your code, then grade it:

    python -m wdail_np grade ch09

Each function takes the critic's outputs x (any shape) and returns f(x) (same shape, float64).
The grader also calls them at |x| up to 1000 with numpy set to *raise* on overflow, division
by zero and invalid values: the textbook formulas overflow there; a critic that drifts reaches
such values, and one inf in a reward ruins the whole PPO update. (The linear shape f(x) = x
needs nothing.) Underflow to 0 is fine. Derive each stable form on paper first: which term of the
textbook formula grows without bound, and for which sign of x? Hints, one at a time:
notebooks/solutions/09_reward_shapes.md#hints-shapes.
"""
import numpy as np

from wdail_np.imitation.rewards import EXP_CAP  # 50: exp and neg_exp cap their exponent here


def sigmoid(x):
    """σ(x) = 1 / (1 + e^{−x}) ∈ (0, 1).  x (any shape) -> (same shape), float64."""
    raise NotImplementedError("sigmoid: find for which x the textbook formula overflows, and rewrite it there "
                              "(hint: the two halves of the axis)")


def exp(x):
    """e^x up to x = EXP_CAP; beyond it the reward stops growing and stays at its value there.
    x (any shape) -> (same shape), float64, without an overflow at any |x| ≤ 1000."""
    raise NotImplementedError("exp: never let numpy see an exponent above EXP_CAP")


def softplus(x):
    """−log(1 − σ(x)) = log(1 + e^x) > 0.  x (any shape) -> (same shape), float64."""
    raise NotImplementedError("softplus: for which sign of x does the textbook formula overflow, and what is the "
                              "function close to there? (hint: np.log1p is exact for a small argument)")


def neg_exp(x):
    """−e^{−x} < 0 for x ≥ −EXP_CAP; below it the reward stops falling and stays at its value there.
    x (any shape) -> (same shape), float64, without an overflow at any |x| ≤ 1000."""
    raise NotImplementedError("neg_exp: mirror exp (hint: which x makes the exponent large?)")


def log_sigmoid(x):
    """log σ(x) = −log(1 + e^{−x}) < 0.  x (any shape) -> (same shape), float64."""
    raise NotImplementedError("log_sigmoid: relate it to softplus (hint: never take the log of a σ that rounded to 0)")
