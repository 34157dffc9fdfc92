"""WDAIL (paper Algorithm 1) and GAIL: one iteration as the default run makes it (``algorithm_1``).

One iteration::

    collect T transitions with π_θold                          (Algorithm 1, lines 2–6)
    J critic steps on minibatches of policy and expert pairs,
        fresh interpolates every time (``critic.Critic.fit``)   (lines 7–13, Eq. 11–13)
    relabel every stored reward r_t = f(D(s_t, a_t))            (lines 14–18)
    GAE, then K PPO epochs (``ppo.PPO``)                        (lines 19–24, Eq. 10)

and every step of the default run that the paper does not have, each marked in ``algorithm_1``
with a comment "not in the paper: …" and the section of ``notebooks/00_notes_on_the_paper.md``
that explains it. The env's reward is never used for learning, only reported. GAIL swaps the
critic for a BCE discriminator and the shape for −log(1 − D). The whole run (seed, env,
demonstrations, networks, then the iterations) is ``imitation.loop.train``.
"""
from __future__ import annotations

import json
from contextlib import nullcontext

import numpy as np

from ..rl.envs import clip_action
from ..rl.ppo import PPO
from ..rl.rollout import Runner
from .config import expert_obs_count, freeze_after, ImitationConfig
from .demos import Demos
from .rewards import compute_reward, reward_input


def critic_inputs(norm, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """x = (norm(s), a) through the normaliser ``norm`` (``critic_normalizer``). (N, obs_dim + act_dim)."""
    return np.concatenate([norm(obs), actions], axis=1)


def critic_normalizer(policy, demos: Demos, expert_count: float = 0):
    """The normaliser the critic reads: the policy's, or, when ``expert_count`` > 0, a frozen copy
    of its current statistics with the expert's states merged in, weighed as ``expert_count``
    states (``--obs-norm frozen_critic_expert``). Rebuilt from the policy's statistics each time,
    so it follows them until they freeze and nothing more needs saving."""
    if expert_count <= 0:
        return policy.obs_norm
    return policy.obs_norm.with_states(demos.obs, count=expert_count)


def critic_epochs(cfg: ImitationConfig, iteration: int) -> int:
    """The critic's passes over the rollout at ``iteration`` (0-based): ``warmup_epochs`` during the
    first ``warmup_iters`` iterations, then ``critic_epochs``."""
    return cfg.warmup_epochs if iteration < cfg.warmup_iters else cfg.critic_epochs


def algorithm_1(agent: PPO, adversary, runner: Runner, demos: Demos, cfg: ImitationConfig,
                rng: np.random.Generator, clock=None):
    """One pass of the paper's Algorithm 1 with the settings ``cfg``: WDAIL with ``adversary`` a
    ``Critic``, GAIL with a ``Discriminator`` (``cfg.reward_shape`` 'gail'). Returns (rollout,
    rewards f(x) before their return normalisation, critic epochs, critic metrics, PPO metrics).
    ``clock(part)``, if given, is a context manager timing the 'rollout', 'critic' and 'ppo' parts.
    """
    clock = clock or (lambda part: nullcontext())
    iteration = agent.iteration                                 # 0-based: the iterations done before this one
    with clock("rollout"):
        # lines 2-6: T steps with π_θold; not in the paper: π reads s normalised by running
        # statistics of the learner's states, clipped to ±10 (notes §3.4)
        ro = runner.collect(agent.policy, cfg.ppo.rollout_steps, rng)
        # not in the paper: the statistics take the rollout in only during the first 10 iterations (notes §3.4)
        after = freeze_after(cfg.obs_norm)
        agent.update_obs_statistics(ro.obs, freeze=after is not None and iteration >= after)
    old = agent.theta_old(ro)  # θ_old ← θ: log π_θold(a_t|s_t), V(s_t), V(s'_t) fixed for the K epochs below
    with clock("critic"):
        # not in the paper: the critic's statistics hold the expert's states as well (notes §2.3)
        norm = critic_normalizer(agent.policy, demos, critic_expert_count(cfg))
        # x = (norm(s), a), a as the env executed it: clipped to the action bounds (notes §2.1)
        x_pi = critic_inputs(norm, ro.obs, clip_action(runner.env, ro.actions))
        x_E = critic_inputs(norm, demos.obs, demos.actions)
        # lines 7-13: J steps of L = −L_wd (Eq. 11) + λ L_gp (Eq. 12), the inner max of Eq. 13, each on a
        # minibatch of policy and expert pairs with fresh interpolates; not in the paper: J counts passes
        # over the rollout, 5 (J = 5 · T/128 steps), 100 during the first 10 iterations (notes §2.1)
        epochs = critic_epochs(cfg, iteration)
        cm = adversary.fit(x_E, x_pi, rng, epochs=epochs) if epochs > 0 else {}
        # lines 14-18: r_t = f(x_t) at every step; not in the paper: x_t = D(s_t, a_t) standardised over
        # the rollout (notes §2.3; cfg.reward_input 'raw' is the paper's x_t = D)
        rewards = compute_reward(cfg.reward_shape, reward_input(adversary.values(x_pi), cfg.reward_input))
    with clock("ppo"):
        # not in the paper: r_t divided by a running std of its discounted return (notes §2.3)
        scaled = agent.scale_rewards(rewards, ro.dones)
        adv, returns = agent.advantages(ro, scaled, old)          # line 19: GAE (Â standardised over the rollout)
        # lines 20-24: K epochs of L^CLIP (Eq. 10) against θ_old; not in the paper: the authors' PPO adds the
        # clipped value loss, the gradient-norm clip and a learning rate annealed to 0 (notes §2.1)
        pm = agent.optimise(ro, old, adv, returns, rng)
    return ro, rewards, epochs, cm, pm


def critic_expert_count(cfg: ImitationConfig) -> float:
    """The weight of the expert's states in the critic's own copy of the statistics: the learner
    states up to the freeze with ``obs_norm`` 'frozen_critic_expert', else 0 (the critic reads the policy's)."""
    return expert_obs_count(cfg) if cfg.obs_norm == "frozen_critic_expert" else 0


def progress_row(iteration: int, env_steps: int, ro, rewards: np.ndarray, critic_epochs: int, cm: dict,
                 pm: dict) -> dict:
    """The progress.csv row of one iteration (evaluation columns NaN until an evaluation fills them)."""
    row = {"iteration": iteration, "env_steps": env_steps,
           "train_return": float(np.mean(ro.episode_returns)) if ro.episode_returns else float("nan"),
           "train_episode_length": float(np.mean(ro.episode_lengths)) if ro.episode_lengths else float("nan"),
           "eval_return": float("nan"), "normalized_score": float("nan"),
           "reward_mean": float(np.mean(rewards)), "reward_std": float(np.std(rewards)),
           "critic_epochs": critic_epochs}
    row.update({k: cm.get(k, float("nan")) for k in ("w_estimate", "gp", "loss", "grad_norm",
                                                      "input_grad_norm", "d_expert", "d_policy")})
    row["critic_loss"] = row.pop("loss")
    row["critic_grad_norm"] = row.pop("grad_norm")
    row.update({k: pm[k] for k in ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_frac",
                                   "explained_variance", "lr", "log_std_mean")})
    return row


def demos_from_state(state: dict) -> Demos:
    """The expert pairs stored in a checkpoint (``loop.AdversarialImitation.state_dict``)."""
    meta = json.loads(str(state["demos/meta"]))
    return Demos(obs=np.array(state["demos/obs"]), actions=np.array(state["demos/actions"]),
                 traj_ids=np.array(state["demos/traj_ids"]), num_trajs=int(meta["num_trajs"]),
                 env_id=meta["env_id"], expert_return=meta["expert_return"], random_return=meta["random_return"],
                 picked=np.array(state["demos/picked"]), picked_returns=np.array(state["demos/picked_returns"]),
                 random_return_measured=bool(meta.get("random_return_measured", False)),
                 left_out=tuple(int(j) for j in meta.get("left_out", ())))


def __getattr__(name: str):
    """``AdversarialImitation`` lives in ``loop``, next to the loop that builds and drives it."""
    if name == "AdversarialImitation":
        from .loop import AdversarialImitation
        return AdversarialImitation
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
