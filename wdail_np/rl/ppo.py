"""Proximal Policy Optimisation (Schulman et al. 2017), every gradient by hand.

The policy step of WDAIL (paper Eq. 10, L^CLIP):

    r_t(θ) = π_θ(a_t|s_t) / π_θold(a_t|s_t)
    L^CLIP = E[ min(r_t Â_t, clip(r_t, 1−ε, 1+ε) Â_t) ]               (maximised)

We minimise  L = −L^CLIP + c_v L^V − c_H H  with, when ``clip_value_loss`` is on,

    L^V = ½ E[ max((V − R)², (V_old + clip(V − V_old, −ε, ε) − R)²) ].

Backward, per sample (n = minibatch size):
    ∂L/∂r   = −Â · 1[r Â ≤ clip(r) Â] / n     (zero exactly where the clip is active)
    ∂L/∂logπ = r · ∂L/∂r,   then the Gaussian's ∂logπ/∂μ, ∂logπ/∂ℓ (``distributions``)
    ∂L/∂V   = c_v (V − R)/n where the unclipped term is the larger, else
              c_v (V_clip − R) 1[|V − V_old| < ε] / n
    ∂L/∂ℓ  −= c_H   (H = Σ ℓ + const)
"""
from __future__ import annotations

import numpy as np

from ..nn.distributions import gaussian_entropy, gaussian_entropy_backward, gaussian_log_prob, gaussian_log_prob_backward
from ..nn.mlp import MLP
from ..nn.optim import Adam, linear_schedule
from .normalizers import ReturnNormalizer
from .evaluation import explained_variance
from .config import PPOConfig
from .policy import GaussianPolicy
from .rollout import gae, Rollout, Streams


OVERRIDABLE = ("gae", "clipped_surrogate", "gaussian_log_prob_backward")
"""What ``PPO`` can be given in place of this package's functions (``overrides``, e.g. a student's
homework): GAE, the clipped surrogate with its backward, the Gaussian log-probability's backward."""


def clipped_surrogate(ratio: np.ndarray, adv: np.ndarray, clip: float):
    """L = −L^CLIP = −mean_t min(r_t Â_t, clip(r_t, 1−ε, 1+ε) Â_t) (paper Eq. 10) and ∂L/∂r.

    ratio, adv (n,) -> (loss, dratio (n,)), with ∂L/∂r_t = −Â_t 1[r_t Â_t ≤ clip(r_t) Â_t] / n:
    zero exactly where the clipped term is the smaller one (the clip binds).
    """
    clipped = np.clip(ratio, 1.0 - clip, 1.0 + clip)
    surr1, surr2 = ratio * adv, clipped * adv
    loss = -float(np.mean(np.minimum(surr1, surr2)))
    dratio = -adv * (surr1 <= surr2) / ratio.shape[0]                  # zero where the clip binds
    return loss, dratio


def ppo_loss_and_grads(policy: GaussianPolicy, vnet: MLP, vparams: dict, mb: dict, cfg: PPOConfig,
                       surrogate=clipped_surrogate, log_prob_backward=gaussian_log_prob_backward):
    """Loss L = −L^CLIP + c_v L^V − c_H H on one minibatch, and its gradient.

    ``mb`` holds obs_n (n, D), actions (n, A), logp_old (n,), adv (n,), returns (n,),
    values_old (n,). Returns (metrics, grads) with grads keyed "pi/<k>" and "vf/<k>".
    ``surrogate`` and ``log_prob_backward`` may replace ``clipped_surrogate`` and
    ``gaussian_log_prob_backward`` (same signatures).
    """
    obs_n, actions, adv = mb["obs_n"], mb["actions"], mb["adv"]
    n = obs_n.shape[0]
    eps = cfg.clip
    log_std = policy.params["log_std"]
    # policy forward
    mu, pcache = policy.net.forward(policy.params, obs_n)              # (n, A)
    logp = gaussian_log_prob(actions, mu, log_std)                     # (n,)
    log_ratio = logp - mb["logp_old"]
    ratio = np.exp(log_ratio)                                          # r_t (Eq. 10)
    policy_loss, dratio = surrogate(ratio, adv, eps)                   # −L^CLIP and ∂/∂r
    entropy = gaussian_entropy(log_std)
    # value forward
    v, vcache = vnet.forward(vparams, obs_n)
    v = v[:, 0]                                                        # (n,)
    R = mb["returns"]
    if cfg.clip_value_loss:
        v_old = mb["values_old"]
        v_clip = v_old + np.clip(v - v_old, -eps, eps)
        l1, l2 = (v - R) ** 2, (v_clip - R) ** 2
        value_loss = 0.5 * np.mean(np.maximum(l1, l2))
        use1 = l1 >= l2
        dv = np.where(use1, v - R, (v_clip - R) * (np.abs(v - v_old) < eps)) / n
    else:
        value_loss = 0.5 * np.mean((v - R) ** 2)
        dv = (v - R) / n
    loss = policy_loss + cfg.vf_coef * value_loss - cfg.ent_coef * entropy

    # backward: surrogate -> ratio -> log π -> (μ, ℓ)
    dlogp = dratio * ratio
    dmu, dlog_std = log_prob_backward(dlogp, actions, mu, log_std)
    _, gpi = policy.net.backward(dmu, pcache, need_dx=False)
    gpi["log_std"] = dlog_std + gaussian_entropy_backward(-cfg.ent_coef, log_std)  # ∂(−c_H H)/∂ℓ = −c_H
    _, gvf = vnet.backward((cfg.vf_coef * dv)[:, None], vcache, need_dx=False)
    grads = {f"pi/{k}": g for k, g in gpi.items()}
    grads.update({f"vf/{k}": g for k, g in gvf.items()})
    metrics = {"loss": float(loss), "policy_loss": float(policy_loss), "value_loss": float(value_loss),
               "entropy": float(entropy), "approx_kl": float(np.mean((ratio - 1.0) - log_ratio)),  # k3 estimator
               "clip_frac": float(np.mean(np.abs(ratio - 1.0) > eps))}
    return metrics, grads


class PPO:
    """Policy, value network, one Adam, and the update of Algorithm 1's policy step.

    Order (Spinning Up): networks → optimiser → ``collect`` → ``update``. The reward used for
    learning is passed to ``update`` explicitly, so WDAIL can hand in f(D(s, a)) instead of the
    environment's reward. ``collect`` and ``update`` are made of the steps that
    ``imitation.wdail.algorithm_1`` calls one by one: ``Runner.collect`` and
    ``update_obs_statistics``; ``theta_old``, ``scale_rewards``, ``advantages`` and ``optimise``.
    """

    def __init__(self, obs_dim: int, act_dim: int, cfg: PPOConfig, rng: np.random.Generator, total_iters: int,
                 overrides: dict | None = None):
        self.cfg = cfg
        self.overrides = dict(overrides or {})  # {name of OVERRIDABLE: function}: used in place of ours
        self.policy = GaussianPolicy(obs_dim, act_dim, cfg.hidden, cfg.activation, rng, init=cfg.init,
                                     log_std_init=cfg.log_std_init, obs_clip=cfg.obs_clip,
                                     obs_eps=cfg.norm_eps, count_init=cfg.norm_count_init)
        self.vnet = MLP((obs_dim, *cfg.hidden, 1), activation=cfg.activation)
        self.vparams = self.vnet.init(rng, init=cfg.init, out_gain=1.0)
        self.opt = Adam(self.all_params(), lr=cfg.lr, eps=cfg.adam_eps)
        self.ret_norm = ReturnNormalizer(cfg.gamma, clip=cfg.return_clip, eps=cfg.norm_eps,
                                         count_init=cfg.norm_count_init) if cfg.norm_reward else None
        self.total_iters = max(int(total_iters), 1)
        self.iteration = 0

    def all_params(self) -> dict:
        """One flat view ("pi/…", "vf/…") over the same arrays, for the optimiser and clipping."""
        d = {f"pi/{k}": v for k, v in self.policy.params.items()}
        d.update({f"vf/{k}": v for k, v in self.vparams.items()})
        return d

    def collect(self, runner: Streams) -> Rollout:
        """Roll out T steps with the current policy, then ``update_obs_statistics``."""
        ro = runner.collect(self.policy, self.cfg.rollout_steps)
        self.update_obs_statistics(ro.obs)
        return ro

    def update_obs_statistics(self, obs: np.ndarray, freeze: bool = False) -> None:
        """Take a rollout's states into the observation statistics, unless they are frozen;
        ``freeze`` freezes them first, for good (the flag is saved with them)."""
        if freeze:
            self.policy.obs_norm.frozen = True
        self.policy.obs_norm.update(obs)

    def values(self, obs_n: np.ndarray) -> np.ndarray:
        return self.vnet.predict(self.vparams, obs_n)[:, 0]

    def update(self, ro: Rollout, rewards: np.ndarray, rng: np.random.Generator) -> dict:
        """The policy step on ``rewards``: ``theta_old``, ``scale_rewards``, ``advantages`` (GAE),
        ``optimise`` (K epochs). Returns debug metrics."""
        old = self.theta_old(ro)
        adv, returns = self.advantages(ro, self.scale_rewards(rewards, ro.dones), old)
        return self.optimise(ro, old, adv, returns, rng)

    def theta_old(self, ro: Rollout) -> dict:
        """θ_old, fixed: the policy and value net that collected ``ro`` (nothing has changed them
        since), read once for the K epochs: log π_θold(a_t|s_t) (the ratio's denominator, Eq. 10),
        V(s_t) (the value clip's V_old) and V(s'_t) (GAE's bootstrap)."""
        return {"logp": self.policy.log_prob(ro.obs_n, ro.actions), "values": self.values(ro.obs_n),
                "next_values": self.values(ro.next_obs_n)}

    def scale_rewards(self, rewards: np.ndarray, dones: np.ndarray) -> np.ndarray:
        """With ``norm_reward``: r_t divided by a running std of its discounted return
        (``ReturnNormalizer.scale``, whose statistics take this rollout in); else r_t."""
        return rewards if self.ret_norm is None else self.ret_norm.scale(rewards, dones)

    def advantages(self, ro: Rollout, rewards: np.ndarray, old: dict):
        """(Â, R): GAE on ``rewards`` with θ_old's values (``rollout.gae``), Â standardised over
        the rollout when ``norm_adv`` is 'batch'; R = Â + V before that standardisation."""
        cfg = self.cfg
        adv, returns = self.overrides.get("gae", gae)(rewards, old["values"], old["next_values"], ro.terminated,
                                                      ro.truncated, cfg.gamma, cfg.gae_lambda)
        if cfg.norm_adv == "batch":
            adv = (adv - adv.mean()) / (adv.std() + cfg.adv_eps)
        return adv, returns

    def optimise(self, ro: Rollout, old: dict, adv: np.ndarray, returns: np.ndarray, rng: np.random.Generator) -> dict:
        """K epochs of shuffled minibatch Adam steps on L = −L^CLIP + c_v L^V − c_H H
        (``ppo_loss_and_grads``), the learning rate annealed from the iteration count; then the
        iteration count moves on. Returns the metrics averaged over the steps."""
        cfg = self.cfg
        logp_old, values = old["logp"], old["values"]
        lr = linear_schedule(cfg.lr, self.iteration / self.total_iters) if cfg.anneal_lr else cfg.lr
        T, mbs = cfg.rollout_steps, cfg.minibatch_size
        params = self.all_params()
        sums: dict[str, float] = {}
        count = 0
        for _ in range(cfg.epochs):
            perm = rng.permutation(T)
            for start in range(0, cfg.num_minibatches * mbs, mbs):
                idx = perm[start:start + mbs]
                a = adv[idx]
                if cfg.norm_adv == "minibatch":
                    a = (a - a.mean()) / (a.std() + cfg.adv_eps)
                mb = {"obs_n": ro.obs_n[idx], "actions": ro.actions[idx], "logp_old": logp_old[idx],
                      "adv": a, "returns": returns[idx], "values_old": values[idx]}
                m, grads = ppo_loss_and_grads(self.policy, self.vnet, self.vparams, mb, cfg,
                                              self.overrides.get("clipped_surrogate", clipped_surrogate),
                                              self.overrides.get("gaussian_log_prob_backward",
                                                                 gaussian_log_prob_backward))
                m["grad_norm"] = self.opt.step(params, grads, lr=lr, max_grad_norm=cfg.max_grad_norm)
                for k, val in m.items():
                    sums[k] = sums.get(k, 0.0) + val
                count += 1
        self.iteration += 1
        metrics = {k: v / count for k, v in sums.items()}
        metrics["explained_variance"] = explained_variance(values, returns)
        metrics["lr"] = lr
        metrics["log_std_mean"] = float(np.mean(self.policy.params["log_std"]))
        return metrics

    # -- checkpoint --------------------------------------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray]:
        out = self.policy.state_dict()
        out.update({f"vf/{k}": v.copy() for k, v in self.vparams.items()})
        out.update(self.opt.state_dict(prefix="ppo_adam/"))
        if self.ret_norm is not None:
            out.update(self.ret_norm.state_dict())
        out["ppo/iteration"] = np.array(self.iteration)
        return out

    def load_state_dict(self, state: dict) -> None:
        self.policy.load_state_dict(state)
        for k in self.vparams:
            self.vparams[k][...] = state[f"vf/{k}"]
        self.opt.load_state_dict(state, prefix="ppo_adam/")
        if self.ret_norm is not None:
            self.ret_norm.load_state_dict(state)
        self.iteration = int(state["ppo/iteration"])
