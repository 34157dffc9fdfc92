"""WDAIL (paper Algorithm 1) and GAIL: one iteration as the default run makes it (``algorithm_1``)
and the whole run (``train``).

One iteration::

    collect T transitions with π_θold                          (Algorithm 1, lines 2–6)
    J critic steps on minibatches of policy and expert pairs,
        fresh interpolates every time (``critic.Critic.fit``)   (lines 7–13, Eq. 11–13)
    relabel every stored reward r_t = f(D(s_t, a_t))            (lines 14–18)
    GAE, then K PPO epochs (``ppo.PPO``)                        (lines 19–24, Eq. 10)

Every step of the default run that the paper does not have is a comment "departure <key>: …" in
``algorithm_1``, ``train`` or ``AdversarialImitation`` (the run's parts); notes §2.4 of
``notebooks/00_notes_on_the_paper.md`` lists the same keys with the reasons (a test keeps the two
lists equal). The env's reward is never used for learning, only reported. GAIL swaps the critic
for a BCE discriminator and the shape for −log(1 − D).

``train`` is the run in CleanRL's order: seed → env → demonstrations → PPO → adversary (built by
``AdversarialImitation``), then a ``for`` loop of ``algorithm_1``, the progress row and the
evaluation. What wraps a run (the run folder, ``progress.csv``, ``checkpoint.npz``, Ctrl-C,
``--resume``) is ``hooks`` (``rl.training.Checkpoints``), called once the run is built and after
each iteration; it never changes the loop.
"""
from __future__ import annotations

import json
import time
from contextlib import contextmanager, nullcontext

import numpy as np

from ..nn.optim import linear_schedule
from ..rl.envs import clip_action, env_dims, make_env
from ..rl.evaluation import evaluate_policy, normalized_score
from ..io.files import rng_state, set_rng_state
from ..rl.ppo import PPO
from ..rl.training import Hooks
from ..rl.workers import make_streams
from .config import critic_expert_count, expert_obs_count, ImitationConfig
from .critic import Critic, critic_inputs, critic_normalizer, Discriminator
from .demos import Demos, demos_state, leave_out_weak, load_demos, shipped_demos_path, with_random_return
from .rewards import compute_reward, reward_input


def critic_epochs(cfg: ImitationConfig, iteration: int) -> int:
    """The critic's passes over the rollout at ``iteration`` (0-based): ``warmup_epochs`` during the
    first ``warmup_iters`` iterations, then ``critic_epochs``."""
    return cfg.warmup_epochs if iteration < cfg.warmup_iters else cfg.critic_epochs


def algorithm_1(agent: PPO, adversary, runner, demos: Demos, cfg: ImitationConfig,
                rng: np.random.Generator, clock=None):
    """One pass of the paper's Algorithm 1 with the settings ``cfg``: WDAIL with ``adversary`` a
    ``Critic``, GAIL with a ``Discriminator`` (``cfg.reward_shape`` 'gail'). Returns (rollout,
    rewards f(x) before their return normalisation, critic epochs, critic metrics, PPO metrics).
    ``clock(part)``, if given, is a context manager timing the 'rollout', 'critic' and 'ppo' parts.

    Every way the default run departs from the listing is a comment "departure <key>: ..." here or
    in ``train``; notes §2.4 is the same list, key by key, with the reasons.
    """
    clock = clock or (lambda part: nullcontext())
    iteration = agent.iteration                                 # 0-based: the iterations done before this one
    with clock("rollout"):
        # lines 2-6: T steps with π_θold
        # departure streams: T is cfg.num_envs streams of T / num_envs steps, each an env with its own action
        #   noise; each stream's last step is marked truncated, so GAE bootstraps V(s') there and the return
        #   scaler restarts there
        # departure obs-norm: π reads s normalised by running statistics of the learner's states, clipped to
        #   ±cfg.ppo.obs_clip
        ro = runner.collect(agent.policy, cfg.ppo.rollout_steps)
        # departure obs-freeze: the statistics take the rollout in (after it: every action of it saw the same
        #   statistics) only during the first cfg.freeze_obs_after iterations
        agent.update_obs_statistics(ro.obs, freeze=cfg.obs_norm != "running" and iteration >= cfg.freeze_obs_after)
    old = agent.theta_old(ro)  # θ_old ← θ: log π_θold(a_t|s_t), V(s_t), V(s'_t) fixed for the K epochs below
    with clock("critic"):
        # departure critic-expert-states: the critic reads a copy of those statistics (which now include this
        #   rollout, while π acted on the older ones) with the expert's states merged in, weighed as the
        #   learner states of the first freeze_obs_after rollouts: 10 · T = 20,480 states, against 2,048 at
        #   iteration 0 and an equal share from the freeze on
        norm = critic_normalizer(agent.policy, demos, critic_expert_count(cfg))
        # departure action-clip: x = (norm(s), a) with a as the env executed it, clipped to the action bounds
        #   (the expert's actions were clipped so when loaded)
        x_pi = critic_inputs(norm, ro.obs, clip_action(runner.env, ro.actions))
        x_E = critic_inputs(norm, demos.obs, demos.actions)
        # lines 7-13: J steps of L = −L_wd (Eq. 11) + λ L_gp (Eq. 12), the inner max of Eq. 13, each on a
        # minibatch of policy and expert pairs with fresh interpolates
        # departure critic-epochs: J counts passes over the rollout: cfg.critic_epochs (J = 5 · T/128 = 80
        #   steps), cfg.warmup_epochs during the first cfg.warmup_iters iterations
        # departure means: L_wd and L_gp are means over the minibatch (the paper writes sums)
        # departure one-eps-per-row: one ε ~ U[0, 1] per pair (Algorithm 1 reads one per minibatch)
        # departure critic-float32: the critic trains in cfg.critic_dtype (float32)
        # departure gail-penalty: GAIL's discriminator carries the same penalty, λ = cfg.gp_lambda
        epochs = critic_epochs(cfg, iteration)
        cm = adversary.fit(x_E, x_pi, rng, epochs=epochs) if epochs > 0 else {}
        # lines 14-18: r_t = f(x_t) at every step
        # departure reward-standardized: x_t = D(s_t, a_t) standardised over the rollout (cfg.reward_input
        #   'raw' is the paper's x_t = D)
        rewards = compute_reward(cfg.reward_shape, reward_input(adversary.values(x_pi), cfg.reward_input,
                                                             cfg.reward_std_eps))
    with clock("ppo"):
        # departure reward-scale: r_t divided by a running std of its discounted return, clipped to
        #   ±cfg.ppo.return_clip
        scaled = agent.scale_rewards(rewards, ro.dones)
        # line 19: GAE
        # departure truncation-bootstrap: at a truncation GAE bootstraps V(s') from the true last state
        # departure adv-norm: Â standardised over the rollout
        adv, returns = agent.advantages(ro, scaled, old)
        # lines 20-24: K steps of L^CLIP (Eq. 10) against θ_old
        # departure ppo-epochs: K is cfg.ppo.epochs (10) passes of rollout_steps / minibatch_size (32) shuffled
        #   minibatches, θ_old fixed throughout (line 23 would refresh it inside the loop)
        # departure ppo-details: a clipped value loss (coefficient 0.5); one Adam (ε = cfg.ppo.adam_eps) and one
        #   global gradient-norm clip (0.5) over the policy and the value net together; the learning rate
        #   annealed linearly to 0; orthogonal initialisation
        pm = agent.optimise(ro, old, adv, returns, rng)
    return ro, rewards, epochs, cm, pm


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


def train(cfg: ImitationConfig, demos: Demos | None = None, overrides: dict | None = None,
          hooks: Hooks | None = None) -> "AdversarialImitation":
    """The run of ``cfg``: builds it (``AdversarialImitation``: seed, env, demonstrations, PPO, the
    adversary, the rollout streams), then ``cfg.iterations`` times ``algorithm_1``, the progress row
    and, when due, the evaluation. ``demos`` (a checkpoint's expert pairs) replaces the picks from
    the demo file; ``overrides`` ({name: function}, e.g. a student's homework) replace the package's
    functions in PPO and the critic; ``hooks`` wrap it (``Hooks``). Returns the run."""
    hooks = hooks or Hooks()
    run = AdversarialImitation(cfg, demos, overrides)
    try:
        hooks.started(run)
        # departure errstate: the loop runs under np.errstate(all="ignore"); a non-finite number stops the
        #   run in check_finite, which names the network it came from
        with np.errstate(all="ignore"):
            for _ in range(run.iterations_done, cfg.iterations):
                if cfg.anneal_critic_lr:  # off by default; from the iteration count, so a resumed run agrees
                    run.adversary.adam.lr = linear_schedule(cfg.critic_lr, run.iterations_done / cfg.iterations)
                ro, rewards, epochs, cm, pm = algorithm_1(run.agent, run.adversary, run.runner, run.demos, cfg,
                                                          run.rng, run.clock)
                row = progress_row(run.iterations_done, run.env_steps, ro, rewards, epochs, cm, pm)
                check_finite(run, row, rewards)
                # departure evaluation: the deterministic policy (the Gaussian's mean) every cfg.eval_every
                #   steps and at the end, on its own env (the paper reports training returns)
                if run.env_steps >= run.next_eval or run.iterations_done >= cfg.iterations:
                    while run.next_eval <= run.env_steps:
                        run.next_eval += cfg.eval_every
                    row.update(run.evaluate())
                hooks.iteration(run, row)
    finally:
        run.close()
    return run


def check_finite(run, row: dict, rewards: np.ndarray) -> None:
    """Stop with a message naming where training diverged (the critic, the policy or the value net)."""
    where = None
    if not np.all(np.isfinite(rewards)) or not np.isfinite(row["critic_loss"] if row["critic_epochs"] else 0.0):
        where = "critic"
    elif not all(np.all(np.isfinite(v)) for v in run.adversary.params.values()):
        where = "critic"
    elif not np.isfinite(row["policy_loss"]) or not all(np.all(np.isfinite(v)) for v in run.agent.policy.params.values()):
        where = "policy"
    elif not np.isfinite(row["value_loss"]) or not all(np.all(np.isfinite(v)) for v in run.agent.vparams.values()):
        where = "value"
    if where:
        flag = "--critic-lr" if where == "critic" else "--lr"
        raise FloatingPointError(f"non-finite values in the {where} at iteration {run.agent.iteration} "
                                 f"(env step {run.env_steps}); lower the learning rate ({flag}) or check the inputs")


class AdversarialImitation:
    """A WDAIL / GAIL run, built in CleanRL's order: ``cfg``, ``rng``, ``env`` (read for its spaces
    and action bounds), ``demos``, ``agent`` (PPO), ``adversary``, ``runner`` (the rollout streams),
    the evaluation schedule and the timing; ``state_dict`` / ``load_state_dict`` are the checkpoint.
    ``train`` runs it."""

    def __init__(self, cfg: ImitationConfig, demos: Demos | None = None, overrides: dict | None = None):
        self.cfg = cfg
        # seed: one Generator draws the run's random numbers but the rollout's action noise (each
        # rollout stream has its own, from the same seed)
        self.rng = rng = np.random.default_rng(cfg.seed)
        # env: its spaces; the rollout streams step envs of their own
        self.env = make_env(cfg.env_id, seed=cfg.seed, fixed_horizon=cfg.fixed_horizon)
        obs_dim, act_dim = env_dims(self.env)
        # demonstrations: num_trajs trajectories picked at random, every subsample-th pair
        # departure subsample: every 20th pair, every pair on Walker2d (cfg.subsample)
        # departure leave-out-weak: a pick far weaker than the others is left out (cfg.leave_out_weak)
        if demos is None:
            picked = load_demos(cfg.demos or shipped_demos_path(cfg.env_id), cfg.num_trajs, cfg.subsample, rng,
                                env=self.env)
            demos = leave_out_weak(with_random_return(picked, cfg.env_id), cfg.leave_out_weak)
        self.demos = demos
        # PPO: policy π_θ, value net, one Adam
        self.agent = PPO(obs_dim, act_dim, cfg.ppo, rng, cfg.iterations, overrides)
        if cfg.obs_norm == "frozen_expert":  # the expert's states first, as many as the learner's before the freeze
            self.agent.policy.obs_norm.update(demos.obs, count=expert_obs_count(cfg))
        # the adversary: WDAIL's critic D_w (WGAN-GP) or GAIL's discriminator, on x = (norm(s), a)
        kw = dict(hidden=cfg.critic_hidden, lr=cfg.critic_lr, batch_size=cfg.critic_batch, dtype=cfg.critic_dtype,
                  gp_lambda=cfg.gp_lambda, overrides=overrides)
        self.adversary = (Critic(obs_dim + act_dim, rng, wd_loss=cfg.critic_loss, **kw) if cfg.algo == "wdail"
                          else Discriminator(obs_dim + act_dim, rng, **kw))
        # the rollout streams and their episodes in progress, kept between iterations; cfg.workers processes
        # step them (execution only: the same numbers for any number of workers)
        self.runner = make_streams(cfg.env_id, cfg.num_envs, cfg.workers, cfg.seed, cfg.ppo.rollout_steps,
                                   self.agent.policy, cfg.fixed_horizon, bounds_env=self.env)
        self.next_eval = cfg.eval_every
        self.timing = {"rollout": 0.0, "critic": 0.0, "ppo": 0.0, "eval": 0.0}

    def close(self) -> None:
        """Stop the rollout workers, if any, and close the envs (``rl.workers``)."""
        self.runner.close()
        self.env.close()

    @property
    def env_steps(self) -> int:
        return self.agent.iteration * self.cfg.ppo.rollout_steps

    @property
    def iterations_done(self) -> int:
        return self.agent.iteration

    @property
    def critic_expert_count(self) -> float:
        """``critic_expert_count`` of this run's settings."""
        return critic_expert_count(self.cfg)

    def critic_norm(self):
        """The normaliser the critic reads now (``critic_normalizer``)."""
        return critic_normalizer(self.agent.policy, self.demos, self.critic_expert_count)

    def expert_inputs(self) -> np.ndarray:
        """x_E = (norm(s_E), a_E) through ``critic_norm``."""
        return critic_inputs(self.critic_norm(), self.demos.obs, self.demos.actions)

    @contextmanager
    def clock(self, part: str):
        """Adds the wall time of the block to ``timing[part]``."""
        t = time.perf_counter()
        yield
        self.timing[part] += time.perf_counter() - t

    def evaluate(self) -> dict:
        """The deterministic policy over ``eval_episodes`` episodes on the evaluation env: the
        progress row's evaluation columns (and the normalised score, when the demos have both returns)."""
        with self.clock("eval"):
            ev = evaluate_policy(self.cfg.env_id, self.agent.policy, self.cfg.eval_episodes,
                                 seed=self.cfg.seed + self.cfg.eval_seed_offset)
        out = {"eval_return": ev["mean_return"], "eval_return_std": ev["std_return"],
               "eval_episode_length": ev["mean_length"]}
        if self.demos.expert_return is not None and self.demos.random_return is not None:
            out["normalized_score"] = normalized_score(ev["mean_return"], self.demos.random_return,
                                                       self.demos.expert_return)
        return out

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
        out.update({"rng": rng_state(self.rng), "trainer/next_eval": np.array(self.next_eval),
                    "trainer/timing": np.array(json.dumps(self.timing)), **demos_state(self.demos)})
        return out

    def load_state_dict(self, state: dict) -> None:
        """Restore ``state_dict`` into a run built from the same config (made with
        ``demos=demos_from_state(state)``), in place: afterwards ``iteration`` continues
        exactly where the saved run would have."""
        self.agent.load_state_dict(state)
        self.adversary.load_state_dict(state)
        self.runner.load_state_dict(state)
        set_rng_state(self.rng, state["rng"])
        self.next_eval = int(state["trainer/next_eval"])
        self.timing = {k: float(v) for k, v in json.loads(str(state["trainer/timing"])).items()}
