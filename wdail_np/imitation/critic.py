"""The WDAIL critic (WGAN-GP) and the GAIL discriminator as the training loop uses them.

Their losses (paper Eq. 11–13: ``wgan_gp_loss``, ``gail_loss``) are in ``adversary_losses``;
here are

- the interpolates x̂ of Eq. 12 (``interpolate``) and the minibatch helpers;
- containers for the training loop: ``Critic`` (WDAIL) and ``Discriminator`` (GAIL), each
  holding the MLP spec, its parameters, an Adam optimiser and the settings, with
  ``loss_and_grads``, ``step`` (one Adam step on given rows), ``update`` (one step on rows it
  draws), ``fit`` (epochs over a policy buffer), ``values``, ``reward`` and ``state_dict`` /
  ``load_state_dict``.
"""
from __future__ import annotations

import numpy as np

from ..nn.mlp import MLP
from ..nn.optim import Adam, global_norm
from ..io.limits import check_choice
from .adversary_losses import clip_weights, CRITIC_LOSSES, gail_loss, wgan_gp_loss
from .rewards import compute_reward


# ---------------------------------------------------------------------------------------------
# The interpolates (paper Eq. 12) and the minibatches
# ---------------------------------------------------------------------------------------------
def interpolate(x_expert: np.ndarray, x_policy: np.ndarray, rng: np.random.Generator):
    """x̂ = ε x_π + (1 − ε) x_E, one ε ~ U[0, 1] per row (paper Eq. 12; Algorithm 1
    draws one ε per minibatch, one per row is WGAN-GP's and the authors' code: departure one-eps-per-row).

    Rows are paired in order, so both batches must have the same shape (``pair_batches``).
    Returns (x̂, ε) with ε shaped (N, 1).
    """
    assert x_expert.shape == x_policy.shape, f"pairs needed: {x_expert.shape} vs {x_policy.shape}"
    eps = rng.uniform(0.0, 1.0, size=(x_expert.shape[0], 1)).astype(x_expert.dtype)
    return eps * x_policy + (1.0 - eps) * x_expert, eps


def sample_rows(x: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n rows of x: without replacement if x has at least n rows, else with replacement.

    The second case is the paper's smallest setting (1 expert trajectory subsampled every
    20th step gives ~50 pairs, fewer than a batch of 128), where the authors' code crashes.
    """
    m = x.shape[0]
    if m == 0:
        raise ValueError("cannot sample from an empty batch")
    idx = rng.choice(m, size=n, replace=False) if m >= n else rng.integers(0, m, size=n)
    return x[idx]


def pair_batches(x_expert: np.ndarray, x_policy: np.ndarray, rng: np.random.Generator):
    """Bring two batches to the same size max(N_E, N_π) for the interpolates: the larger one is
    kept in order, the smaller one resampled with replacement."""
    n = max(x_expert.shape[0], x_policy.shape[0])
    xe = x_expert if x_expert.shape[0] == n else x_expert[rng.integers(0, x_expert.shape[0], size=n)]
    xp = x_policy if x_policy.shape[0] == n else x_policy[rng.integers(0, x_policy.shape[0], size=n)]
    return xe, xp


OVERRIDABLE = ("input_gradient", "input_gradient_backward", "gradient_penalty", "wgan_gp_loss")
"""What the critic and the discriminator can be given in place of this module's functions
(``overrides``, e.g. a student's homework); ``ops`` of the losses takes the first three."""


# ---------------------------------------------------------------------------------------------
# Containers used by the training loop
# ---------------------------------------------------------------------------------------------
class _Adversary:
    """What the critic and the discriminator share: MLP spec, parameters, Adam, settings."""

    kind = ""

    def __init__(self, input_dim: int, rng: np.random.Generator, hidden=(100, 100),
                 activation: str = "tanh", lr: float = 1e-3, batch_size: int = 128,
                 gp_lambda: float = 10.0, zero_output: bool = False, dtype=np.float64,
                 overrides: dict | None = None):
        self.overrides = dict(overrides or {})  # {name of OVERRIDABLE: function}: used in place of ours
        self.net = MLP((int(input_dim), *hidden, 1), activation=activation)
        # U(±1/√fan_in) for W and b: the PyTorch nn.Linear default the authors' critic uses
        self.dtype = np.dtype(dtype)
        self.params = self.net.init(rng, init="uniform", dtype=self.dtype)
        if zero_output:  # D ≡ 0 at the start (see Critic)
            last = self.net.num_layers - 1
            self.params[f"W{last}"][...] = 0.0
            self.params[f"b{last}"][...] = 0.0
        self.adam = Adam(self.params, lr=lr)
        self.batch_size = int(batch_size)
        self.gp_lambda = float(gp_lambda)

    # -- the loss (subclasses) --------------------------------------------------------------
    def loss_and_grads(self, x_expert, x_policy, rng):
        raise NotImplementedError

    def _after_step(self) -> None:
        pass

    # -- training ---------------------------------------------------------------------------
    def step(self, x_expert: np.ndarray, x_policy: np.ndarray, rng: np.random.Generator) -> dict[str, float]:
        """One Adam step on these expert and policy rows (fresh interpolates from ``rng``). Returns
        the metrics of that minibatch, measured before the step: ``loss``, ``w_estimate``, ``gp``
        (L_gp, unscaled), ``grad_norm`` (global norm of the parameter gradient),
        ``input_grad_norm`` and the loss-specific parts."""
        loss, parts, grads = self.loss_and_grads(x_expert, x_policy, rng)
        metrics = {"loss": loss, **parts, "grad_norm": global_norm(grads)}
        self.adam.step(self.params, grads)
        self._after_step()
        return metrics

    def update(self, x_expert: np.ndarray, x_policy: np.ndarray, rng: np.random.Generator,
               batch_size: int | None = None) -> dict[str, float]:
        """``step`` on ``batch_size`` expert and ``batch_size`` policy rows drawn from the given
        arrays (``sample_rows``: without replacement, or with replacement for a side that has
        fewer rows than the batch)."""
        bs = self.batch_size if batch_size is None else int(batch_size)
        xe = sample_rows(np.asarray(x_expert, dtype=self.dtype), bs, rng)
        xp = sample_rows(np.asarray(x_policy, dtype=self.dtype), bs, rng)
        return self.step(xe, xp, rng)

    def fit(self, x_expert: np.ndarray, x_policy: np.ndarray, rng: np.random.Generator,
            epochs: int = 1, batch_size: int | None = None) -> dict[str, float]:
        """``epochs`` passes over the policy buffer in shuffled minibatches of ``batch_size``, each
        paired with as many expert rows drawn afresh: one Adam step per minibatch, so
        J = epochs · ⌈T / batch_size⌉ steps (Algorithm 1's J critic updates, lines 7–13). Returns
        the metrics averaged over all steps."""
        bs = self.batch_size if batch_size is None else int(batch_size)
        x_expert = np.asarray(x_expert, dtype=self.dtype)
        x_policy = np.asarray(x_policy, dtype=self.dtype)
        history = []
        for _ in range(int(epochs)):
            perm = rng.permutation(x_policy.shape[0])
            for start in range(0, len(perm), bs):
                xp = x_policy[perm[start:start + bs]]
                n = xp.shape[0]
                history.append(self.step(sample_rows(x_expert, n, rng), xp, rng))
        return {k: float(np.mean([h[k] for h in history])) for k in history[0]} if history else {}

    # -- inference --------------------------------------------------------------------------
    def values(self, x: np.ndarray) -> np.ndarray:
        """D(x) (critic) or the logit z(x) (discriminator) for x (N, d) -> (N,); no cache."""
        return self.net.predict(self.params, np.asarray(x, dtype=self.dtype))[:, 0].astype(np.float64)

    def reward(self, x: np.ndarray, shape: str) -> np.ndarray:
        """f(D(x)) for a reward shape of ``wdail_np.imitation.rewards`` -> (N,)."""
        return compute_reward(shape, self.values(x))

    # -- checkpoints ------------------------------------------------------------------------
    def state_dict(self, prefix: str | None = None) -> dict[str, np.ndarray]:
        """Flat dict of arrays (for ``np.savez``): sizes, parameters, Adam state."""
        p = f"{self.kind}/" if prefix is None else prefix
        out = {f"{p}sizes": np.array(self.net.sizes)}
        out.update({f"{p}params/{k}": v.copy() for k, v in self.params.items()})
        out.update(self.adam.state_dict(prefix=f"{p}adam/"))
        return out

    def load_state_dict(self, state: dict, prefix: str | None = None) -> None:
        p = f"{self.kind}/" if prefix is None else prefix
        sizes = tuple(int(s) for s in state[f"{p}sizes"])
        if sizes != self.net.sizes:
            raise ValueError(f"checkpoint has sizes {sizes}, this {self.kind} has {self.net.sizes}")
        for k in self.params:
            self.params[k][...] = state[f"{p}params/{k}"]
        self.adam.load_state_dict(state, prefix=f"{p}adam/")


class Critic(_Adversary):
    """The WDAIL critic D_w(s, a): an MLP (default 100-100 tanh, linear output) trained with
    Adam (lr 1e-3) on minibatches of 128 expert and 128 policy pairs to maximise
    L_wd − λ L_gp (paper Eq. 11–13, λ = 10): the authors' settings.

    Two options serve chapter 3's one-dimensional experiments and no run: ``lipschitz`` "clip"
    (the original WGAN's weight clipping to ±``clip_value`` after each step, no penalty) or
    "none" instead of "gp" (the penalty, the paper); ``zero_output=True`` starts from D ≡ 0 (the
    output layer zeroed), which chapter 3 explains.
    """

    kind = "critic"

    def __init__(self, input_dim: int, rng: np.random.Generator, hidden=(100, 100),
                 activation: str = "tanh", lr: float = 1e-3, gp_lambda: float = 10.0,
                 batch_size: int = 128, lipschitz: str = "gp", clip_value: float = 0.01,
                 zero_output: bool = False, dtype=np.float64, wd_loss: str = "wd", overrides: dict | None = None):
        if lipschitz not in ("gp", "clip", "none"):
            raise ValueError(f"unknown lipschitz {lipschitz!r}; valid: ['gp', 'clip', 'none']")
        check_choice("critic loss (wd_loss)", wd_loss, CRITIC_LOSSES)
        self.wd_loss = wd_loss
        super().__init__(input_dim, rng, hidden, activation, lr, batch_size, gp_lambda, zero_output, dtype, overrides)
        self.lipschitz = lipschitz
        self.clip_value = float(clip_value)
        if lipschitz == "clip":
            clip_weights(self.params, self.clip_value)

    def loss_and_grads(self, x_expert: np.ndarray, x_policy: np.ndarray, rng: np.random.Generator):
        """``(loss, parts, grads)`` of ``wgan_gp_loss`` with fresh interpolates drawn from rng
        (batches of different sizes are paired by resampling the smaller one)."""
        x_expert = np.asarray(x_expert, dtype=self.dtype)
        x_policy = np.asarray(x_policy, dtype=self.dtype)
        lam = self.gp_lambda if self.lipschitz == "gp" else 0.0
        x_hat = None
        if lam > 0.0:
            x_hat, _ = interpolate(*pair_batches(x_expert, x_policy, rng), rng)
        loss = self.overrides.get("wgan_gp_loss")
        if loss is not None:  # a replacement of the whole loss brings its own double backprop
            return loss(self.net, self.params, x_expert, x_policy, x_hat, lam, self.wd_loss)
        return wgan_gp_loss(self.net, self.params, x_expert, x_policy, x_hat, lam, self.wd_loss, self.overrides)

    def _after_step(self) -> None:
        if self.lipschitz == "clip":
            clip_weights(self.params, self.clip_value)


class Discriminator(_Adversary):
    """The GAIL discriminator: the same MLP as the critic, read as a logit z(s, a) with
    σ(z) = P(expert | s, a) (label expert = 1, policy = 0; see ``gail_loss``). Trained with
    BCE, with the critic's gradient penalty on the logit, weighted by ``gp_lambda`` (10 in every
    run, ``ImitationConfig.gp_lambda``; 0 is classic GAIL: departure gail-penalty).
    ``values`` returns the logit; ``reward(x, "gail")`` = −log(1 − σ(z))."""

    kind = "discriminator"

    def __init__(self, input_dim: int, rng: np.random.Generator, hidden=(100, 100),
                 activation: str = "tanh", lr: float = 1e-3, gp_lambda: float = 0.0,
                 batch_size: int = 128, zero_output: bool = False, dtype=np.float64, overrides: dict | None = None):
        super().__init__(input_dim, rng, hidden, activation, lr, batch_size, gp_lambda, zero_output, dtype, overrides)

    def loss_and_grads(self, x_expert: np.ndarray, x_policy: np.ndarray, rng: np.random.Generator):
        """``(loss, parts, grads)`` of ``gail_loss`` (interpolates only if gp_lambda > 0)."""
        x_expert = np.asarray(x_expert, dtype=self.dtype)
        x_policy = np.asarray(x_policy, dtype=self.dtype)
        x_hat = None
        if self.gp_lambda > 0.0:
            x_hat, _ = interpolate(*pair_batches(x_expert, x_policy, rng), rng)
        return gail_loss(self.net, self.params, x_expert, x_policy, x_hat, self.gp_lambda, self.overrides)


def critic_inputs(norm, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """x = (norm(s), a) through the normaliser ``norm`` (``critic_normalizer``). (N, obs_dim + act_dim)."""
    return np.concatenate([norm(obs), actions], axis=1)


def critic_normalizer(policy, demos, expert_count: float = 0):
    """The normaliser the critic reads: the policy's, or, when ``expert_count`` > 0, a frozen copy
    of its current statistics with the expert's states merged in, weighed as ``expert_count``
    states (``--obs-norm frozen_critic_expert``). Rebuilt from the policy's statistics each time,
    so it follows them until they freeze and nothing more needs saving."""
    if expert_count <= 0:
        return policy.obs_norm
    return policy.obs_norm.with_states(demos.obs, count=expert_count)
