"""WDAIL (paper Algorithm 1) and GAIL on one loop.

One iteration::

    collect T transitions with π_θold                         (Algorithm 1, lines 2–6)
    J critic updates on minibatches of policy and expert pairs,
        fresh interpolates every time (``critic.Critic.fit``)   (lines 7–13, Eq. 11–13)
    relabel every stored reward r_t = f(D(s_t, a_t))           (lines 14–18)
    GAE, then K PPO epochs (``ppo.PPO.update``)                 (lines 19–24, Eq. 10)

The critic sees x = (norm(s), a): the learner's observation normaliser is applied to the
expert's states too (notes §3.4), recomputed every iteration while the statistics move (with
``--obs-norm frozen_expert`` the statistics take in the expert's states as well; with
``frozen_critic_expert`` only the critic's copy of them does, ``critic_normalizer``); the
actions are those the env executed (clipped to the bounds; the expert's are too). The env's
reward is never used for learning, only reported. GAIL swaps the critic for a BCE
discriminator and the shape for −log(1 − D).
"""
from __future__ import annotations

import json
import time
from contextlib import contextmanager, nullcontext

import numpy as np

from ..nn.optim import linear_schedule
from ..rl.envs import env_dims, make_env
from ..rl.evaluation import evaluate_policy, normalized_score
from ..rl.files import rng_state, set_rng_state
from ..rl.ppo import PPO
from ..rl.rollout import Runner
from ..rl.workers import make_runner
from .config import ImitationConfig
from .critic import Critic, Discriminator
from .demos import Demos, leave_out_weak, load_demos, shipped_demos_path, with_random_return
from .rewards import compute_reward, reward_input


def critic_inputs(policy, obs: np.ndarray, actions: np.ndarray, norm=None) -> np.ndarray:
    """x = (norm(s), a) through the learner's current normaliser, or ``norm`` if given (the
    critic's own, ``critic_normalizer``). (N, obs_dim + act_dim)."""
    return np.concatenate([(norm or policy.obs_norm)(obs), actions], axis=1)


def critic_normalizer(policy, demos: Demos, expert_count: float = 0):
    """The normaliser the critic reads: the policy's, or, when ``expert_count`` > 0, a frozen copy
    of its current statistics with the expert's states merged in, weighed as ``expert_count``
    states (``--obs-norm frozen_critic_expert``). Rebuilt from the policy's statistics each time,
    so it follows them until they freeze and nothing more needs saving."""
    if expert_count <= 0:
        return policy.obs_norm
    return policy.obs_norm.with_states(demos.obs, count=expert_count)


def algorithm_1(agent: PPO, adversary, runner: Runner, demos: Demos, shape: str, critic_epochs: int,
                rng: np.random.Generator, low: np.ndarray, high: np.ndarray, clock=None, x_input: str = "raw",
                critic_expert_count: float = 0):
    """One pass of the paper's Algorithm 1: WDAIL with ``adversary`` a ``Critic``, GAIL with a
    ``Discriminator`` and ``shape`` 'gail'. Returns (rollout, rewards, critic metrics, PPO metrics).

    ``x_input`` says what the shape reads: D itself ('raw', the paper) or D standardised over
    the rollout ('standardized', ``rewards.reward_input``). ``critic_expert_count`` > 0 gives the
    critic statistics with the expert's states in them (``critic_normalizer``). ``clock(part)``, if given, is a
    context manager timing the 'rollout', 'critic' and 'ppo' parts.
    """
    clock = clock or (lambda part: nullcontext())
    with clock("rollout"):                                      # lines 2-6: T steps with π_θold
        ro = agent.collect(runner, rng)
    with clock("critic"):
        norm = critic_normalizer(agent.policy, demos, critic_expert_count)  # the statistics after this rollout
        x_pi = critic_inputs(agent.policy, ro.obs, np.clip(ro.actions, low, high), norm)  # x = (norm(s), a)
        x_E = critic_inputs(agent.policy, demos.obs, demos.actions, norm)
        # lines 7-13: J = critic_epochs · T / batch updates of L = −L_wd (Eq. 11) + λ L_gp (Eq. 12),
        # i.e. the inner max of Eq. 13, each on a minibatch of policy and expert pairs with fresh interpolates
        cm = adversary.fit(x_E, x_pi, rng, epochs=critic_epochs) if critic_epochs > 0 else {}
        # lines 14-18: r_t = f(x_t), x_t = D(s_t, a_t) (or D standardised over the rollout), every step
        rewards = compute_reward(shape, reward_input(adversary.values(x_pi), x_input))
    with clock("ppo"):                                          # lines 19-24: GAE, then K epochs of L^CLIP (Eq. 10)
        pm = agent.update(ro, rewards, rng)
    return ro, rewards, cm, pm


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


class AdversarialImitation:
    """State of a WDAIL / GAIL run (seed → env → demos → networks → optimisers) and its
    ``iteration``; ``train`` drives it. ``overrides`` ({name: function}, e.g. a student's
    homework) go to PPO and the critic, which use them in place of the package's functions
    (``ppo.OVERRIDABLE``, ``critic.OVERRIDABLE``)."""

    def __init__(self, cfg: ImitationConfig, demos: Demos | None = None, overrides: dict | None = None):
        self.cfg = cfg
        self.rng = np.random.default_rng(cfg.seed)
        self.env = make_env(cfg.env_id, seed=cfg.seed, fixed_horizon=cfg.fixed_horizon)
        od, ad = env_dims(self.env)
        self.low, self.high = self.env.action_space.low, self.env.action_space.high
        path = cfg.demos or shipped_demos_path(cfg.env_id)
        self.demos = demos or leave_out_weak(with_random_return(load_demos(path, cfg.num_trajs, cfg.subsample,
                                                                           self.rng, env=self.env), cfg.env_id),
                                             cfg.leave_out_weak)
        self.agent = PPO(od, ad, cfg.ppo, self.rng, cfg.iterations, overrides)
        if cfg.obs_norm_expert:  # the expert's states, as many as the learner's before the freeze (--obs-norm frozen_expert)
            self.agent.policy.obs_norm.update(self.demos.obs, count=cfg.expert_obs_count)
        common = dict(hidden=cfg.critic_hidden, lr=cfg.critic_lr, batch_size=cfg.critic_batch, dtype=cfg.critic_dtype)
        if cfg.algo == "wdail":
            self.adversary = Critic(od + ad, self.rng, gp_lambda=cfg.gp_lambda, wd_loss=cfg.critic_loss,
                                    overrides=overrides, **common)
        else:
            self.adversary = Discriminator(od + ad, self.rng, gp_lambda=cfg.gp_lambda, overrides=overrides, **common)
        self.runner = make_runner(self.env, cfg.workers, cfg.env_id, cfg.seed, cfg.ppo.rollout_steps, self.agent.policy,
                                  cfg.fixed_horizon)  # Runner(env), or cfg.workers worker processes
        self.next_eval = cfg.eval_every
        self.timing = {"rollout": 0.0, "critic": 0.0, "ppo": 0.0, "eval": 0.0}

    def close(self) -> None:
        """Stop the rollout workers, if any (``rl.workers``)."""
        close = getattr(self.runner, "close", None)
        if close is not None:
            close()

    @property
    def env_steps(self) -> int:
        return self.agent.iteration * self.cfg.ppo.rollout_steps

    @property
    def critic_expert_count(self) -> float:
        """The weight of the expert's states in the critic's statistics: the learner states up to the
        freeze with ``critic_norm_expert``, else 0 (the critic reads the policy's)."""
        return self.cfg.expert_obs_count if self.cfg.critic_norm_expert else 0

    def critic_norm(self):
        """The normaliser the critic reads now (``critic_normalizer``)."""
        return critic_normalizer(self.agent.policy, self.demos, self.critic_expert_count)

    def expert_inputs(self) -> np.ndarray:
        return critic_inputs(self.agent.policy, self.demos.obs, self.demos.actions, self.critic_norm())

    @property
    def iterations_done(self) -> int:
        return self.agent.iteration

    @contextmanager
    def clock(self, part: str):
        """Adds the wall time of the block to ``timing[part]``."""
        t = time.perf_counter()
        yield
        self.timing[part] += time.perf_counter() - t

    def iteration(self) -> dict:
        """One pass of Algorithm 1 (``algorithm_1``), then its progress row and, when due, an
        evaluation; returns the row (without wall time)."""
        cfg, agent = self.cfg, self.agent
        epochs = cfg.warmup_epochs if agent.iteration < cfg.warmup_iters else cfg.critic_epochs
        if cfg.anneal_critic_lr:  # from the iteration count, so a resumed run agrees
            self.adversary.adam.lr = linear_schedule(cfg.critic_lr, agent.iteration / cfg.iterations)
        ro, rewards, cm, pm = algorithm_1(agent, self.adversary, self.runner, self.demos, cfg.reward_shape, epochs,
                                          self.rng, self.low, self.high, self.clock, cfg.reward_input,
                                          self.critic_expert_count)
        row = progress_row(agent.iteration, self.env_steps, ro, rewards, epochs, cm, pm)
        self.check_finite(row, rewards)
        if self.env_steps >= self.next_eval or agent.iteration >= cfg.iterations:
            while self.next_eval <= self.env_steps:
                self.next_eval += cfg.eval_every
            row.update(self.evaluate())
        return row

    def check_finite(self, row: dict, rewards: np.ndarray) -> None:
        """Stop with a message naming where training diverged."""
        where = None
        if not np.all(np.isfinite(rewards)) or not np.isfinite(row["critic_loss"] if row["critic_epochs"] else 0.0):
            where = "critic"
        elif not all(np.all(np.isfinite(v)) for v in self.adversary.params.values()):
            where = "critic"
        elif not np.isfinite(row["policy_loss"]) or not all(np.all(np.isfinite(v)) for v in self.agent.policy.params.values()):
            where = "policy"
        elif not np.isfinite(row["value_loss"]) or not all(np.all(np.isfinite(v)) for v in self.agent.vparams.values()):
            where = "value"
        if where:
            flag = "--critic-lr" if where == "critic" else "--lr"
            raise FloatingPointError(f"non-finite values in the {where} at iteration {self.agent.iteration} "
                                     f"(env step {self.env_steps}); lower the learning rate ({flag}) or check the inputs")

    # -- checkpoint --------------------------------------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray]:
        """Everything the next ``iteration`` reads, as plain arrays (for ``checkpoint.npz``):

        PPO (policy, log-std, observation normaliser, value net, Adam, return normaliser,
        iteration), the critic or discriminator (parameters, Adam), the Generator, the Runner
        (current observation, episode return and length, the simulator and env RNG states),
        the evaluation schedule, the timing totals, and the expert pairs this run picked (so a
        resumed run does not depend on the demo file still being there, unchanged)."""
        out = self.agent.state_dict()
        out.update(self.adversary.state_dict())
        out.update(self.runner.state_dict())
        d = self.demos
        out.update({"rng": rng_state(self.rng), "trainer/next_eval": np.array(self.next_eval),
                    "trainer/timing": np.array(json.dumps(self.timing)),
                    "demos/obs": d.obs, "demos/actions": d.actions, "demos/traj_ids": d.traj_ids,
                    "demos/picked": d.picked, "demos/picked_returns": d.picked_returns,
                    "demos/meta": np.array(json.dumps({"num_trajs": d.num_trajs, "env_id": d.env_id,
                                                       "expert_return": d.expert_return,
                                                       "random_return": d.random_return,
                                                       "random_return_measured": d.random_return_measured,
                                                       "left_out": list(d.left_out)}))})
        return out

    def load_state_dict(self, state: dict) -> None:
        """Restore ``state_dict`` into a trainer built from the same config (made with
        ``demos=demos_from_state(state)``); afterwards ``iteration`` continues exactly where
        the saved trainer would have."""
        self.agent.load_state_dict(state)
        self.adversary.load_state_dict(state)
        self.runner.load_state_dict(state)
        set_rng_state(self.rng, state["rng"])
        self.next_eval = int(state["trainer/next_eval"])
        self.timing = {k: float(v) for k, v in json.loads(str(state["trainer/timing"])).items()}

    def evaluate(self) -> dict:
        t = time.perf_counter()
        ev = evaluate_policy(self.cfg.env_id, self.agent.policy, self.cfg.eval_episodes, seed=self.cfg.seed + 10_000)
        self.timing["eval"] += time.perf_counter() - t
        out = {"eval_return": ev["mean_return"], "eval_return_std": ev["std_return"],
               "eval_episode_length": ev["mean_length"]}
        if self.demos.expert_return is not None and self.demos.random_return is not None:
            out["normalized_score"] = normalized_score(ev["mean_return"], self.demos.random_return,
                                                       self.demos.expert_return)
        return out


def demos_from_state(state: dict) -> Demos:
    """The expert pairs stored in a checkpoint (``AdversarialImitation.state_dict``)."""
    meta = json.loads(str(state["demos/meta"]))
    return Demos(obs=np.array(state["demos/obs"]), actions=np.array(state["demos/actions"]),
                 traj_ids=np.array(state["demos/traj_ids"]), num_trajs=int(meta["num_trajs"]),
                 env_id=meta["env_id"], expert_return=meta["expert_return"], random_return=meta["random_return"],
                 picked=np.array(state["demos/picked"]), picked_returns=np.array(state["demos/picked_returns"]),
                 random_return_measured=bool(meta.get("random_return_measured", False)),
                 left_out=tuple(int(j) for j in meta.get("left_out", ())))
