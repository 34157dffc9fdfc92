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
critic for a BCE discriminator and the shape for −log(1 − D).

The whole run is one function, ``train``, in CleanRL's order: seed → env → demonstrations → PPO →
critic → for each iteration: ``algorithm_1``, evaluate, log. It is a generator: it yields the run
(an ``AdversarialImitation``, which holds the parts and the checkpoint) once it is built, then each
iteration's progress row. What wraps a run, the run folder, ``progress.csv``, ``checkpoint.npz``,
Ctrl-C and ``--resume`` (``experiments.train``, ``rl.training.run_loop``), drives
``AdversarialImitation.iteration``, one turn of that loop, and loads a checkpoint between turns; it
never changes the loop.
"""
from __future__ import annotations

import json
import time
from contextlib import contextmanager, nullcontext

import numpy as np

from ..nn.optim import linear_schedule
from ..rl.envs import clip_action, env_dims, make_env
from ..rl.evaluation import EVAL_SEED_OFFSET, evaluate_policy, normalized_score
from ..rl.files import rng_state, set_rng_state
from ..rl.ppo import PPO
from ..rl.rollout import Runner
from ..rl.workers import make_runner
from .config import CRITIC_DTYPE, expert_obs_count, freeze_after, ImitationConfig
from .critic import Critic, Discriminator
from .demos import Demos, leave_out_weak, load_demos, shipped_demos_path, with_random_return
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


def train(cfg: ImitationConfig, demos=None, overrides: dict | None = None, run=None):
    """The run of ``cfg``: yields the run once built (``run``, an ``AdversarialImitation`` to fill,
    or a new one), then the progress row of every iteration until ``cfg.iterations`` are done.
    ``demos`` (a checkpoint's expert pairs) replaces the picks from the demo file; ``overrides``
    ({name: function}, e.g. a student's homework) replace the package's functions in PPO and the
    critic (``ppo.OVERRIDABLE``, ``critic.OVERRIDABLE``)."""
    run = run if run is not None else AdversarialImitation.__new__(AdversarialImitation)
    # seed: one Generator draws every random number of the run, in this order
    rng = np.random.default_rng(cfg.seed)
    # env: one plain env, seeded once (training episodes; the evaluation env is another)
    env = make_env(cfg.env_id, seed=cfg.seed, fixed_horizon=cfg.fixed_horizon)
    obs_dim, act_dim = env_dims(env)
    # demonstrations: num_trajs trajectories picked at random, every subsample-th pair; not in the
    # paper: a pick far weaker than the others is left out (notes §2.3)
    if demos is None:
        picked = load_demos(cfg.demos or shipped_demos_path(cfg.env_id), cfg.num_trajs, cfg.subsample, rng, env=env)
        demos = leave_out_weak(with_random_return(picked, cfg.env_id), cfg.leave_out_weak)
    # PPO: policy π_θ, value net, one Adam
    agent = PPO(obs_dim, act_dim, cfg.ppo, rng, cfg.iterations, overrides)
    if cfg.obs_norm == "frozen_expert":  # the expert's states first, as many as the learner's before the freeze
        agent.policy.obs_norm.update(demos.obs, count=expert_obs_count(cfg))
    # the adversary: WDAIL's critic D_w (WGAN-GP) or GAIL's discriminator, on x = (norm(s), a); not in
    # the paper: trained in float32, and GAIL's discriminator penalised as the critic is (notes §2.3)
    kw = dict(hidden=cfg.critic_hidden, lr=cfg.critic_lr, batch_size=cfg.critic_batch, dtype=CRITIC_DTYPE,
              gp_lambda=cfg.gp_lambda, overrides=overrides)
    adversary = (Critic(obs_dim + act_dim, rng, wd_loss=cfg.critic_loss, **kw) if cfg.algo == "wdail"
                 else Discriminator(obs_dim + act_dim, rng, **kw))
    # the episode in progress, kept between iterations: one env here, or cfg.workers streams of
    # about T / workers steps, each stepped by a worker process of its own (rl.workers)
    runner = make_runner(env, cfg.workers, cfg.env_id, cfg.seed, cfg.ppo.rollout_steps, agent.policy,
                         cfg.fixed_horizon)
    run.cfg, run.rng, run.env, run.demos, run.agent, run.adversary, run.runner = (
        cfg, rng, env, demos, agent, adversary, runner)
    run.next_eval, run.timing = cfg.eval_every, {"rollout": 0.0, "critic": 0.0, "ppo": 0.0, "eval": 0.0}
    yield run  # built: a checkpoint is saved or loaded here, and between any two iterations below

    while agent.iteration < cfg.iterations:
        if cfg.anneal_critic_lr:  # off by default; from the iteration count, so a resumed run agrees
            adversary.adam.lr = linear_schedule(cfg.critic_lr, agent.iteration / cfg.iterations)
        ro, rewards, epochs, cm, pm = algorithm_1(agent, adversary, runner, demos, cfg, rng, run.clock)
        env_steps = agent.iteration * cfg.ppo.rollout_steps
        row = progress_row(agent.iteration, env_steps, ro, rewards, epochs, cm, pm)
        check_finite(run, row, rewards)
        # evaluate: the deterministic policy (the Gaussian's mean) every eval_every steps and at the
        # end, on its own env; not in the paper, which reports training returns (notes §2.2)
        if env_steps >= run.next_eval or agent.iteration >= cfg.iterations:
            while run.next_eval <= env_steps:
                run.next_eval += cfg.eval_every
            row.update(run.evaluate())
        yield row  # log: the caller writes the row (progress.csv), the policy, a checkpoint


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
    """A WDAIL / GAIL run as ``train`` builds it: ``cfg``, ``rng``, ``env``, ``demos``, ``agent``
    (PPO), ``adversary``, ``runner``, the evaluation schedule and the timing; ``iteration()`` is one
    more turn of ``train``'s loop (``rl.training.run_loop`` drives it), ``state_dict`` /
    ``load_state_dict`` the checkpoint."""

    def __init__(self, cfg: ImitationConfig, demos=None, overrides: dict | None = None):
        self._turns = train(cfg, demos, overrides, run=self)
        next(self._turns)  # builds the parts into self

    def iteration(self) -> dict:
        """One iteration of the run (``algorithm_1``, then its progress row and, when due, an
        evaluation); returns the row (without wall time)."""
        try:
            return next(self._turns)
        except StopIteration:
            raise RuntimeError(f"the run has done its {self.cfg.iterations} iterations") from None

    def close(self) -> None:
        """Stop the rollout workers, if any (``rl.workers``)."""
        close = getattr(self.runner, "close", None)
        if close is not None:
            close()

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
                                 seed=self.cfg.seed + EVAL_SEED_OFFSET)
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
        """Restore ``state_dict`` into a run built from the same config (made with
        ``demos=demos_from_state(state)``), in place: afterwards ``iteration`` continues
        exactly where the saved run would have."""
        self.agent.load_state_dict(state)
        self.adversary.load_state_dict(state)
        self.runner.load_state_dict(state)
        set_rng_state(self.rng, state["rng"])
        self.next_eval = int(state["trainer/next_eval"])
        self.timing = {k: float(v) for k, v in json.loads(str(state["trainer/timing"])).items()}


def demos_from_state(state: dict) -> Demos:
    """The expert pairs stored in a checkpoint (``AdversarialImitation.state_dict``)."""
    meta = json.loads(str(state["demos/meta"]))
    return Demos(obs=np.array(state["demos/obs"]), actions=np.array(state["demos/actions"]),
                 traj_ids=np.array(state["demos/traj_ids"]), num_trajs=int(meta["num_trajs"]),
                 env_id=meta["env_id"], expert_return=meta["expert_return"], random_return=meta["random_return"],
                 picked=np.array(state["demos/picked"]), picked_returns=np.array(state["demos/picked_returns"]),
                 random_return_measured=bool(meta.get("random_return_measured", False)),
                 left_out=tuple(int(j) for j in meta.get("left_out", ())))

