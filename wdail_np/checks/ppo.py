"""Gradient checks for PPO's loss (listed in ``CHECKS``, run by ``python -m wdail_np gradcheck``)."""
from __future__ import annotations

from typing import Callable

import numpy as np

from .nn import random_params
from .gradcheck import check_gradients
from ..nn.mlp import MLP
from ..rl.policy import GaussianPolicy
from ..rl.ppo import ppo_loss_and_grads
from ..rl.config import PPOConfig


def ppo_problem(rng: np.random.Generator, n: int = 12, obs_dim: int = 4, act_dim: int = 2, clip_value_loss=True):
    """A small PPO minibatch at random tanh parameters where some ratios fall outside [1−ε, 1+ε]
    and some value predictions outside the value clip."""
    cfg = PPOConfig(hidden=(6, 5), clip=0.2, clip_value_loss=clip_value_loss, vf_coef=0.7, ent_coef=0.03,
                    rollout_steps=n, minibatch_size=n)
    pol = GaussianPolicy(obs_dim, act_dim, cfg.hidden, "tanh", rng)
    for k, v in random_params(pol.net, rng).items():
        pol.params[k] = v
    pol.params["log_std"] = 0.3 * rng.standard_normal(act_dim)
    vnet = MLP((obs_dim, *cfg.hidden, 1), activation="tanh")
    vparams = random_params(vnet, rng)
    obs_n = rng.standard_normal((n, obs_dim))
    actions = pol.mean(obs_n) + rng.standard_normal((n, act_dim))
    logp = pol.log_prob(obs_n, actions)
    v = vnet.predict(vparams, obs_n)[:, 0]
    mb = {"obs_n": obs_n, "actions": actions, "logp_old": logp + 0.4 * rng.standard_normal(n),
          "adv": rng.standard_normal(n), "returns": v + rng.standard_normal(n),
          "values_old": v + 0.3 * rng.standard_normal(n)}
    return pol, vnet, vparams, mb, cfg


def _check(rng, clip_value_loss):
    pol, vnet, vparams, mb, cfg = ppo_problem(rng, clip_value_loss=clip_value_loss)
    _, grads = ppo_loss_and_grads(pol, vnet, vparams, mb, cfg)
    flat = {f"pi/{k}": v for k, v in pol.params.items()}
    flat.update({f"vf/{k}": v for k, v in vparams.items()})
    loss = lambda: ppo_loss_and_grads(pol, vnet, vparams, mb, cfg)[0]["loss"]
    return check_gradients(loss, flat, grads)


def check_ppo_loss(rng):
    return _check(rng, True)


def check_ppo_loss_plain(rng):
    return _check(rng, False)


CHECKS: list[tuple[str, Callable[[np.random.Generator], dict[str, float]]]] = [
    ("ppo loss (clipped value loss)", check_ppo_loss),
    ("ppo loss (plain value loss)", check_ppo_loss_plain),
]
