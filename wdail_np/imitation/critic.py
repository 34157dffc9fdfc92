"""The WDAIL critic (WGAN-GP) and the GAIL discriminator: their losses and their training.

Paper equations (numbering of the compiled paper):

    L_wd = mean_E D(x) − mean_π D(x)                               (paper Eq. 11)
    L_gp = mean_n (‖∇_x D(x̂_n)‖₂ − 1)²,  x̂ = ε x_π + (1−ε) x_E,  ε ~ U[0,1] per sample  (Eq. 12)
    max_w  L_wd − λ L_gp   (the critic);  min_θ L_wd  (the policy, through the reward)   (Eq. 13)

Here x = (s, a) concatenated and already normalised. The critic *minimises*
``loss = −L_wd + λ L_gp``; the penalty's parameter gradient is the double backprop of
``double_backprop`` (``input_gradient``, ``gradient_penalty``, ``input_gradient_backward``).

- functional core: ``interpolate`` (and the minibatch helpers), ``wgan_gp_loss``, ``gail_loss``,
  ``clip_weights``;
- containers for the training loop: ``Critic`` (WDAIL) and ``Discriminator`` (GAIL), each
  holding the MLP spec, its parameters, an Adam optimiser and the settings, with
  ``loss_and_grads``, ``update`` (one minibatch step), ``fit`` (epochs over a policy buffer),
  ``values``, ``reward`` and ``state_dict`` / ``load_state_dict``.
"""
from __future__ import annotations

import numpy as np

from ..nn.losses import bce_with_logits
from ..nn.mlp import MLP
from ..nn.optim import Adam, global_norm
from ..rl.limits import check_choice
from .double_backprop import gradient_penalty, input_gradient, input_gradient_backward
from .rewards import compute_reward

# ---------------------------------------------------------------------------------------------
# The interpolates (paper Eq. 12) and the minibatches
# ---------------------------------------------------------------------------------------------
def interpolate(x_expert: np.ndarray, x_policy: np.ndarray, rng: np.random.Generator):
    """x̂ = ε x_π + (1 − ε) x_E, one ε ~ U[0, 1] per row (paper Eq. 12, Algorithm 1).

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


# ---------------------------------------------------------------------------------------------
# The two losses (deterministic given x̂, so they can be gradient-checked)
# ---------------------------------------------------------------------------------------------
def _add(total: dict, grads: dict, scale: float = 1.0) -> None:
    for k, g in grads.items():
        total[k] += scale * g


OVERRIDABLE = ("input_gradient", "input_gradient_backward", "gradient_penalty", "wgan_gp_loss")
"""What the critic and the discriminator can be given in place of this module's functions
(``overrides``, e.g. a student's homework); ``ops`` of the losses takes the first three."""


def _penalty_terms(net: MLP, params: dict, x_hat, lam: float, grads: dict, ops: dict | None = None):
    """λ L_gp on x̂, its parameter gradients added into ``grads``; returns (L_gp, mean ‖g‖).
    ``ops`` may replace ``input_gradient``, ``gradient_penalty``, ``input_gradient_backward``."""
    if x_hat is None or lam == 0.0:
        return 0.0, float("nan")
    ops = ops or {}
    g, cache = ops.get("input_gradient", input_gradient)(net, params, x_hat)  # first sweep   (N, d)
    gp, dg = ops.get("gradient_penalty", gradient_penalty)(g)  # L_gp, ∂L_gp/∂g
    _, gp_grads = ops.get("input_gradient_backward", input_gradient_backward)(dg, cache)  # second sweep
    _add(grads, gp_grads, lam)
    return gp, float(np.mean(np.linalg.norm(g, axis=1)))


CRITIC_LOSSES = ("wd", "tanh_wd")


def wgan_gp_loss(net: MLP, params: dict, x_expert: np.ndarray, x_policy: np.ndarray,
                 x_hat: np.ndarray | None, lam: float = 10.0, wd_loss: str = "wd", ops: dict | None = None):
    """The critic's loss −L_wd + λ L_gp (to minimise; the negative of paper Eq. 13's inner max).

    x_expert (N_E, d) and x_policy (N_π, d) may differ in size; x_hat (M, d) are the
    interpolates (``None`` or λ = 0: no penalty, e.g. for weight clipping). Returns
    ``(loss, parts, grads)``, parts = {"w_estimate": L_wd (Eq. 11), "gp": L_gp (Eq. 12),
    "input_grad_norm": mean ‖∇_x D(x̂)‖, "d_expert", "d_policy"}.

    One forward pass on [x_E; x_π]; ∂(−L_wd)/∂D is −1/N_E on expert rows, +1/N_π on policy rows.

    ``wd_loss="tanh_wd"`` is what the authors' code does: the Wasserstein term is taken on
    tanh(D), L = mean_E tanh D − mean_π tanh D, while the penalty and the reward keep the raw D
    (notes §2.2 lists it among their code's inconsistencies). The term saturates once the two
    sides are separated by a few units, so it stops pushing D_E and D_π apart; the penalty
    still keeps |∇D| near 1 between them. ``w_estimate`` is then that tanh gap (at most 2), not
    a W1 estimate. "wd" (default) is the paper's Eq. 11 as written.

    ``ops`` ({name: function}) may replace the double backprop's ``input_gradient``,
    ``input_gradient_backward`` and ``gradient_penalty`` (same signatures).
    """
    check_choice("critic loss (wd_loss)", wd_loss, CRITIC_LOSSES)
    nE, nP = x_expert.shape[0], x_policy.shape[0]
    D, cache = net.forward(params, np.concatenate([x_expert, x_policy]))  # (N_E + N_π, 1)
    d_expert, d_policy = float(np.mean(D[:nE])), float(np.mean(D[nE:]))
    dD = np.concatenate([np.full((nE, 1), -1.0 / nE, dtype=D.dtype), np.full((nP, 1), 1.0 / nP, dtype=D.dtype)])
    if wd_loss == "tanh_wd":
        T = np.tanh(D)
        w = float(np.mean(T[:nE]) - np.mean(T[nE:]))
        dD = dD * (1.0 - T * T)  # d tanh(D)/dD
    else:
        w = d_expert - d_policy  # L_wd, Eq. 11
    _, grads = net.backward(dD, cache)
    gp, gnorm = _penalty_terms(net, params, x_hat, lam, grads, ops)
    parts = {"w_estimate": w, "gp": gp, "input_grad_norm": gnorm, "d_expert": d_expert,
             "d_policy": d_policy}
    return -w + lam * gp, parts, grads


def gail_loss(net: MLP, params: dict, x_expert: np.ndarray, x_policy: np.ndarray,
              x_hat: np.ndarray | None = None, lam: float = 0.0, ops: dict | None = None):
    """GAIL discriminator loss: BCE(z_E, 1) + BCE(z_π, 0) [+ λ L_gp], z = net(x) the logit.

    Label convention: **expert = 1, policy = 0**, so σ(z) = D(s, a) is the probability that a
    pair is expert's, and the policy's reward −log(1 − D) = softplus(z) (``rewards.gail``)
    grows towards the expert. (The paper's Eq. 3 writes the opposite convention, D → 1 on
    the policy, whose reward is then −log D; the two are the same with D ↔ 1 − D.) Each side
    is averaged separately, so the classes weigh the same whatever N_E and N_π are. The
    optional penalty is the same L_gp on the logit's input gradient (λ = 0: off), its double
    backprop replaceable through ``ops`` as in ``wgan_gp_loss``.

    Returns ``(loss, parts, grads)``, parts = {"bce", "gp", "w_estimate" (mean logit gap
    z_E − z_π, for logging alongside the critic), "expert_acc", "policy_acc", "input_grad_norm",
    "d_expert", "d_policy"}.
    """
    nE = x_expert.shape[0]
    z, cache = net.forward(params, np.concatenate([x_expert, x_policy]))  # (N_E + N_π, 1)
    zE, zP = z[:nE], z[nE:]
    lE, dzE = bce_with_logits(zE, np.ones_like(zE))  # expert = 1
    lP, dzP = bce_with_logits(zP, np.zeros_like(zP))  # policy = 0
    _, grads = net.backward(np.concatenate([dzE, dzP]), cache)
    gp, gnorm = _penalty_terms(net, params, x_hat, lam, grads, ops)
    parts = {"bce": lE + lP, "gp": gp, "w_estimate": float(np.mean(zE) - np.mean(zP)),
             "expert_acc": float(np.mean(zE > 0)), "policy_acc": float(np.mean(zP < 0)),
             "input_grad_norm": gnorm, "d_expert": float(np.mean(zE)), "d_policy": float(np.mean(zP))}
    return lE + lP + lam * gp, parts, grads


def clip_weights(params: dict, c: float) -> None:
    """The original WGAN's Lipschitz device (Arjovsky et al. 2017): every parameter to [−c, c]."""
    for p in params.values():
        np.clip(p, -c, c, out=p)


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
    def update(self, x_expert: np.ndarray, x_policy: np.ndarray, rng: np.random.Generator,
               batch_size: int | None = None) -> dict[str, float]:
        """One Adam step on ``batch_size`` expert and ``batch_size`` policy rows drawn from the
        given arrays (without replacement, or with replacement for a side that has fewer rows
        than the batch). Returns the metrics of that minibatch, measured before the step:
        ``loss``, ``w_estimate``, ``gp`` (L_gp, unscaled), ``grad_norm`` (global norm of the
        parameter gradient), ``input_grad_norm`` and the loss-specific parts."""
        bs = self.batch_size if batch_size is None else int(batch_size)
        xe = sample_rows(np.asarray(x_expert, dtype=self.dtype), bs, rng)
        xp = sample_rows(np.asarray(x_policy, dtype=self.dtype), bs, rng)
        loss, parts, grads = self.loss_and_grads(xe, xp, rng)
        metrics = {"loss": loss, **parts, "grad_norm": global_norm(grads)}
        self.adam.step(self.params, grads)
        self._after_step()
        return metrics

    def fit(self, x_expert: np.ndarray, x_policy: np.ndarray, rng: np.random.Generator,
            epochs: int = 1, batch_size: int | None = None) -> dict[str, float]:
        """``epochs`` passes over the policy buffer in shuffled minibatches, each paired with a
        fresh expert minibatch (Algorithm 1's J critic updates; the authors use 5 epochs, 100
        in the first 10 iterations). Returns the metrics averaged over all steps."""
        bs = self.batch_size if batch_size is None else int(batch_size)
        x_expert = np.asarray(x_expert, dtype=self.dtype)
        x_policy = np.asarray(x_policy, dtype=self.dtype)
        history = []
        for _ in range(int(epochs)):
            perm = rng.permutation(x_policy.shape[0])
            for start in range(0, len(perm), bs):
                xp = x_policy[perm[start:start + bs]]
                xe = sample_rows(x_expert, xp.shape[0], rng)
                history.append(self.update(xe, xp, rng, batch_size=xp.shape[0]))
        return {k: float(np.mean([h[k] for h in history])) for k in history[0]} if history else {}

    # -- inference --------------------------------------------------------------------------
    def values(self, x: np.ndarray) -> np.ndarray:
        """D(x) (critic) or the logit z(x) (discriminator) for x (N, d) -> (N,); no cache."""
        return self.net.predict(self.params, np.asarray(x, dtype=self.dtype))[:, 0].astype(np.float64)

    def reward(self, x: np.ndarray, shape: str) -> np.ndarray:
        """f(D(x)) for a reward shape of ``wdail_np.rewards`` -> (N,)."""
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

    ``lipschitz`` chooses how the 1-Lipschitz constraint is approximated:
    "gp" (gradient penalty, the paper), "clip" (weight clipping to [−clip_value, clip_value]
    after each step, the original WGAN; no penalty) or "none".

    ``zero_output=True`` zeroes the output layer, so training starts from D ≡ 0: then g = 0,
    the penalty's gradient is 0 (the ‖g‖ = 0 guard) and the first step follows L_wd alone,
    giving D the right orientation (higher on the expert). This matters in 1-D: there the
    penalty cannot turn the slope D′ around without crossing D′ = 0, a barrier of height λ,
    so from a random start with the wrong sign the critic settles at |D′| ≈ 1 − W/2λ,
    pointing the wrong way, and reports w ≈ −W(1 − W/2λ) (notebook 03). In higher
    dimensions g can rotate around 0. The default (False) keeps the authors' PyTorch
    initialisation, where every parameter moves from the first step on.

    The estimate is biased upwards: with the penalty the optimum trades a little slope for
    L_wd. For a 1-D shift by W the best critic has |D′| = 1 + W/2λ, so w ≈ W(1 + W/2λ):
    5 % high at W = 1, λ = 10.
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
    BCE; ``gp_lambda`` > 0 adds the critic's gradient penalty on the logit (default off).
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
