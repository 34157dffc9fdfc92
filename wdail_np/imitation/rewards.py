"""Reward shapes r = f(x) of the critic output x = D(s, a) (paper §3.3 and Fig. 1), and GAIL's reward.

The six shapes of the paper, under the names the CLI uses, plus GAIL's:

    name         f(x)                         sign      stable form used here
    linear       x  = log σ(x) − log(1−σ(x))  signed    x
    sigmoid      σ(x)                         positive  e^{−|x|} form (never overflows)
    exp          e^x                          positive  e^{min(x, EXP_CAP)}
    softplus     −log(1 − σ(x)) = log(1+e^x)  positive  max(x, 0) + log1p(e^{−|x|})
    neg_exp      −e^{−x}                      negative  −e^{min(−x, EXP_CAP)}
    log_sigmoid  log σ(x)                     negative  min(x, 0) − log1p(e^{−|x|})
    gail         −log(1 − D), D = σ(x)        positive  as softplus, x = discriminator logit

Every shape is finite and non-decreasing on all of float64 (checked on [−1e3, 1e3]) and
strictly increasing where its value is representable. Two caps, both documented here:

- ``exp`` and ``neg_exp`` clip their exponent at ``EXP_CAP = 50`` (|f| ≤ e^50 ≈ 5.2e21,
  whose square still fits in float64, so return statistics stay finite). Beyond x = 50
  (resp. x < −50) the reward is constant. A critic that far out has drifted (a WGAN critic is
  only defined up to a constant, notes §3.5), and no PPO step survives rewards of that size.
- ``sigmoid``, ``softplus``, ``log_sigmoid`` and ``gail`` need no cap; in float64 they flatten
  only where the true value is below the resolution (σ(x) = 1.0 for x > 37, e^x underflows to
  0 for x < −745).

**GAIL's reward and the label convention.** ``wdail_np.imitation.critic.Discriminator`` labels expert
pairs 1 and policy pairs 0, and outputs a logit z with D = σ(z) = P(expert | s, a). The policy's
reward is the classic −log(1 − D(s, a)) (what the authors' GAIL baseline uses), written on
the logit as −log σ(−z) = softplus(z): so ``gail(z)`` and ``softplus(z)`` are the same function;
what differs is the network that produced the input (a BCE discriminator vs. a WGAN critic).
Pass the logit (``Discriminator.values``), never σ(z), and never log of a probability computed
in floating point: that is where NaN comes from once D saturates.

Signs matter (notes §3.3): a positive reward pays the agent to stay alive, a negative one to
end the episode. ``list_shapes`` gives the sign of each shape for the UI.

Reward normalisation (on in every WDAIL and GAIL run, ``imitation.wdail.algorithm_1``): divide by a
running std of the discounted return with ``ReturnNormalizer`` (re-exported here from
``wdail_np.rl.normalizers``): ``ReturnNormalizer(gamma).scale(compute_reward(name, x), dones)``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..nn.layers import _sigmoid
from ..nn.losses import softplus as _softplus
from ..rl.normalizers import ReturnNormalizer

__all__ = ["EXP_CAP", "SHAPES", "PAPER_SHAPES", "REWARD_INPUTS", "RewardShape", "ReturnNormalizer",
           "compute_reward", "list_shapes", "reward_fn", "reward_input"]

EXP_CAP = 50.0  # largest exponent of exp / neg_exp; |reward| ≤ e^50 ≈ 5.2e21


def linear(x):
    """x: the critic output itself; equals log σ(x) − log(1 − σ(x)) (Kostrikov et al.'s
    'unbiased' reward, paper §3.3)."""
    return np.asarray(x, dtype=np.float64).copy()


def sigmoid(x):
    """σ(x) = 1 / (1 + e^{−x}) ∈ (0, 1)."""
    return _sigmoid(np.asarray(x, dtype=np.float64))


def exp(x):
    """e^x, exponent capped at EXP_CAP."""
    return np.exp(np.minimum(np.asarray(x, dtype=np.float64), EXP_CAP))


def softplus(x):
    """−log(1 − σ(x)) = log(1 + e^x) > 0."""
    return _softplus(np.asarray(x, dtype=np.float64))


def neg_exp(x):
    """−e^{−x} < 0, exponent capped at EXP_CAP."""
    return -np.exp(np.minimum(-np.asarray(x, dtype=np.float64), EXP_CAP))


def log_sigmoid(x):
    """log σ(x) = −log(1 + e^{−x}) < 0."""
    return -_softplus(-np.asarray(x, dtype=np.float64))


def gail(logit):
    """GAIL's −log(1 − D) with D = σ(logit) the discriminator's P(expert): = softplus(logit)."""
    return _softplus(np.asarray(logit, dtype=np.float64))


@dataclass(frozen=True)
class RewardShape:
    name: str
    fn: Callable[[np.ndarray], np.ndarray]
    sign: str  # "positive", "negative" or "signed"
    formula: str


SHAPES: dict[str, RewardShape] = {s.name: s for s in (
    RewardShape("linear", linear, "signed", "x"),
    RewardShape("sigmoid", sigmoid, "positive", "σ(x)"),
    RewardShape("exp", exp, "positive", "e^x"),
    RewardShape("softplus", softplus, "positive", "−log(1−σ(x))"),
    RewardShape("neg_exp", neg_exp, "negative", "−e^(−x)"),
    RewardShape("log_sigmoid", log_sigmoid, "negative", "log σ(x)"),
    RewardShape("gail", gail, "positive", "−log(1−D), D = σ(logit)"),
)}
PAPER_SHAPES = ("linear", "sigmoid", "exp", "softplus", "neg_exp", "log_sigmoid")  # paper Fig. 1, in the order of §3.3


def reward_fn(name: str) -> Callable[[np.ndarray], np.ndarray]:
    """The function f of a shape, by name; unknown names raise a ValueError listing valid ones."""
    try:
        return SHAPES[name].fn
    except KeyError:
        raise ValueError(f"unknown reward shape {name!r}; valid: {list(SHAPES)}") from None


def compute_reward(name: str, x: np.ndarray) -> np.ndarray:
    """r = f_name(x) elementwise, float64, same shape as x."""
    return reward_fn(name)(x)


def list_shapes(include_gail: bool = True) -> list[tuple[str, str]]:
    """[(name, sign), ...] in the paper's order, sign one of "positive", "negative", "signed"."""
    return [(s.name, s.sign) for s in SHAPES.values() if include_gail or s.name != "gail"]


# What the shape is applied to. "standardized" is this project's default for WDAIL, "raw" the
# paper's r = f(D). GAIL always uses "raw" (its reward −log(1 − D) reads a probability).
REWARD_INPUTS = ("standardized", "raw")
STD_EPS = 1e-8  # the default of ImitationConfig.reward_std_eps: a guard against a constant D (σ = 0)


def reward_input(d: np.ndarray, how: str, eps: float = STD_EPS) -> np.ndarray:
    """The x that the shape reads, from the critic's outputs D on the rollout's T pairs (N,):

    - ``"raw"``: x = D, the paper's r = f(D(s, a)).
    - ``"standardized"``: x = (D − μ) / (σ + eps), μ and σ the mean and standard deviation of D
      over the rollout. A WGAN critic is defined only up to an additive constant, and its scale
      is the Wasserstein distance between the policy's pairs and the expert's, which on Hopper
      grows to ~20 when the policy is poor: then e^D is ~1e-7 on almost every step with rare
      spikes, a reward too sparse to learn from. Standardised, x has mean 0 and spread 1 on
      every rollout whatever the critic's offset and scale, and keeps D's order: the shape's sign
      (and with it the survival bias of a positive shape) is unchanged.
    """
    d = np.asarray(d, dtype=np.float64)
    if how == "raw":
        return d.copy()
    if how == "standardized":
        return (d - d.mean()) / (d.std() + eps)
    raise ValueError(f"unknown reward input {how!r}; valid: {list(REWARD_INPUTS)}")
