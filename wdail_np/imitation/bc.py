"""Behavioural cloning: maximum likelihood of the Gaussian policy on the expert pairs.

    min_θ,ℓ  L(θ, ℓ) = −mean_i log π(a_i | norm(s_i))

with the observation normaliser fitted once on the expert states and frozen. A random 10 % of
the pairs (at least one) is held out for a validation loss; training keeps the parameters with
the best validation loss. The policy is saved in the same ``policy.npz`` format as PPO's.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..nn.distributions import gaussian_log_prob, gaussian_log_prob_backward
from ..nn.layers import ACTIVATIONS
from ..nn.optim import Adam
from ..rl.policy import GaussianPolicy
from .demos import Demos


@dataclass
class BCConfig:
    """Behavioural-cloning settings."""

    hidden: tuple = (64, 64)
    """Hidden widths of the policy mean network (as the PPO policy, so checkpoints match)."""
    activation: str = "tanh"
    """Hidden activation."""
    lr: float = 1e-3
    """Adam learning rate."""
    batch_size: int = 64
    """Expert pairs per gradient step (with replacement when fewer pairs exist)."""
    updates: int = 10_000
    """Gradient steps."""
    val_fraction: float = 0.1
    """Share of pairs held out for the validation loss."""
    log_every: int = 500
    """Gradient steps between progress rows."""

    def __post_init__(self):
        self.hidden = tuple(int(h) for h in self.hidden)
        for name in ("updates", "batch_size", "log_every"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
                flag = " (--steps for bc)" if name == "updates" else ""
                raise ValueError(f"BCConfig.{name}{flag} must be a positive integer; got {v!r}")
        if not (np.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"BCConfig.lr must be a positive finite number; got {self.lr}")
        if not 0.0 <= self.val_fraction < 1.0:
            raise ValueError(f"BCConfig.val_fraction must be in [0, 1); got {self.val_fraction}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"BCConfig.activation must be one of {sorted(ACTIVATIONS)}; got {self.activation!r}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d


def bc_loss_and_grads(policy: GaussianPolicy, obs_n: np.ndarray, actions: np.ndarray):
    """L = −mean log π(a|s) and its gradient for every policy parameter (mean net and ℓ)."""
    mu, cache = policy.net.forward(policy.params, obs_n)
    logp = gaussian_log_prob(actions, mu, policy.params["log_std"])
    n = obs_n.shape[0]
    dmu, dlog_std = gaussian_log_prob_backward(np.full(n, -1.0 / n), actions, mu, policy.params["log_std"])
    _, grads = policy.net.backward(dmu, cache)
    grads["log_std"] = dlog_std
    return float(-np.mean(logp)), grads


def split_pairs(n: int, val_fraction: float, rng: np.random.Generator):
    perm = rng.permutation(n)
    n_val = max(1, int(round(val_fraction * n))) if n > 1 else 0
    return perm[n_val:], perm[:n_val]


OVERRIDABLE = ("bc_loss_and_grads",)
"""What ``train_bc`` can be given in place of this module's functions (``overrides``)."""


def train_bc(demos: Demos, cfg: BCConfig, rng: np.random.Generator, on_log=None, overrides: dict | None = None):
    """Fit a policy to ``demos``. ``on_log(update, policy)`` is called every ``log_every`` steps
    (after the row's train and validation losses are computed) and may return extra columns.
    ``overrides`` may replace ``bc_loss_and_grads`` (e.g. by a student's). Returns (best policy, rows)."""
    loss_and_grads = (overrides or {}).get("bc_loss_and_grads", bc_loss_and_grads)
    od, ad = demos.obs.shape[1], demos.actions.shape[1]
    policy = GaussianPolicy(od, ad, cfg.hidden, cfg.activation, rng)
    policy.obs_norm.update(demos.obs)
    policy.obs_norm.frozen = True
    obs_n = policy.obs_norm(demos.obs)
    tr, va = split_pairs(len(demos), cfg.val_fraction, rng)
    opt = Adam(policy.params, lr=cfg.lr)
    best_val, best, rows, run_loss = np.inf, None, [], []
    for u in range(1, cfg.updates + 1):
        idx = tr[rng.integers(0, tr.size, size=cfg.batch_size)]
        loss, grads = loss_and_grads(policy, obs_n[idx], demos.actions[idx])
        opt.step(policy.params, grads)
        run_loss.append(loss)
        if u % cfg.log_every == 0 or u == cfg.updates:
            val = (float(-np.mean(policy.log_prob(obs_n[va], demos.actions[va]))) if va.size else float("nan"))
            if not np.isfinite(loss):
                raise FloatingPointError(f"non-finite BC loss in the policy at update {u}; lower --lr")
            if va.size == 0 or val < best_val:
                best_val, best = val, {k: v.copy() for k, v in policy.params.items()}
            row = {"updates": u, "train_loss": float(np.mean(run_loss)), "val_loss": val}
            run_loss = []
            if on_log is not None:
                row.update(on_log(u, policy) or {})
            rows.append(row)
    policy.params = best
    return policy, rows
