"""The settings of a WDAIL or GAIL run: ``ImitationConfig``, field by field, with the authors'
values as defaults (notes §2.1) but where a field says otherwise, and ``imitation_ppo``, their PPO
settings; records of runs made before a setting existed or was removed are read by
``experiments.resume.config_from_record``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ..rl.evaluation import EVAL_SEED_OFFSET
from ..io.limits import check_choice, check_float
from ..rl.config import PPOConfig
from .adversary_losses import CRITIC_LOSSES
from .demos import LEAVE_OUT_WEAK

from .rewards import REWARD_INPUTS, SHAPES, STD_EPS

ALGOS = ("wdail", "gail", "bc")
"""Every algorithm a run can be (the one list: the command line, the run records and the tables read it)."""
ADVERSARIAL_ALGOS = ALGOS[:2]
"""The algorithms of the adversarial loop (``ImitationConfig``); BC has its own (``imitation.bc``)."""
DEFAULT_SUBSAMPLE = 20
"""Keep every 20th expert pair of each trajectory, from a random offset (the authors' data for
Hopper and HalfCheetah)."""
TASK_SUBSAMPLE = {"Walker2d-v5": 1}
"""Tasks whose default keeps another share of the pairs. Walker2d: every pair, as the authors'
data for it: with every 20th pair, 1 Walker2d trajectory is 50 pairs, fewer than a critic batch
(notes §2.3)."""


def default_subsample(env_id: str) -> int:
    """The ``--subsample`` a run on ``env_id`` gets when none is given."""
    return TASK_SUBSAMPLE.get(env_id, DEFAULT_SUBSAMPLE)


OBS_NORMS = ("running", "frozen", "frozen_expert", "frozen_critic_expert")
"""``--obs-norm`` (``ImitationConfig.obs_norm``): the observation statistics
(``rl.normalizers.ObsNormalizer``) the policy, the value net and the critic read.
'running': they take in every rollout; 'frozen': the first ``freeze_obs_after`` rollouts only, as the
authors' code; 'frozen_expert': those, and before the first the expert's states, weighed as many
as the learner's states those rollouts bring (equal shares); 'frozen_critic_expert' (the default):
the policy and the value net read the 'frozen' statistics, the critic those statistics with the
expert's states merged in at that same share (``wdail.critic_normalizer``)."""
DEFAULT_OBS_NORM = "frozen_critic_expert"
"""The policy and the value net read the authors' statistics, frozen after 10 iterations; the
critic (GAIL's discriminator too) reads them with the expert's states merged in at an equal share.
Frozen after 10 iterations, the statistics are those of a policy that barely moves: HalfCheetah's
forward velocity in the expert's states lies 6-7 of their standard deviations from their mean (up
to 11, beyond the ±10 clip), where the critic's first-layer tanh is flat on the one feature the
task is about; with the expert's states merged in it lies about 1 out (notes §2.3; the benchmark
of each choice is in the results book)."""


def expert_obs_count(cfg: "ImitationConfig") -> int:
    """How many learner states the expert's states count as, in statistics that take them in
    ('frozen_expert', 'frozen_critic_expert'): those of the rollouts before the freeze; 0 otherwise."""
    expert = cfg.obs_norm in ("frozen_expert", "frozen_critic_expert")
    return cfg.freeze_obs_after * cfg.ppo.rollout_steps if expert else 0


def critic_expert_count(cfg: "ImitationConfig") -> float:
    """The weight of the expert's states in the critic's own copy of the statistics: the learner
    states up to the freeze with ``obs_norm`` 'frozen_critic_expert', else 0 (the critic reads the policy's)."""
    return expert_obs_count(cfg) if cfg.obs_norm == "frozen_critic_expert" else 0


def imitation_ppo() -> PPOConfig:
    """The PPO settings of a WDAIL or GAIL run: the authors', with the learned reward divided by a
    running std of its discounted return (their code, built on ikostrikov's GAIL, does this in
    ``predict_reward``; ``wdail.algorithm_1``).

    The normalisation matters for the ``exp`` shape: a WGAN critic is defined only up to an
    additive constant c, and e^{D + c} = e^c e^D, so without it the reward's scale is arbitrary
    (we saw policy rewards ~e^{-9} on Hopper, and no learning in 180k steps); dividing by the
    return's std removes e^c, once the running statistics have caught up with the current scale
    (they average over the whole run, so while D drifts they lag, and early on the running
    variance's prior of 1 at weight 1e-4 dominates rewards as small as e^{-15}).
    """
    return PPOConfig(norm_reward=True)


@dataclass
class ImitationConfig:
    """Settings of one imitation run. Defaults are the authors' (notes §2.1) where the field does
    not say otherwise (``reward_input``, ``leave_out_weak``, ``subsample`` on Walker2d, ``gp_lambda``
    for GAIL, the observation statistics: notes §2.3)."""

    algo: str = "wdail"
    """'wdail' (Wasserstein critic + reward shape) or 'gail' (BCE discriminator, −log(1−D))."""
    env_id: str = "Hopper-v5"
    """Gymnasium task."""
    reward_shape: str = "exp"
    """WDAIL's f in r = f(x): one of rewards.PAPER_SHAPES. GAIL always uses 'gail'."""
    reward_input: str = "standardized"
    """What f reads (``rewards.reward_input``): 'standardized', x = (D − μ)/σ over the rollout
    (the default, notes §2.3), or 'raw', x = D as the paper writes it. GAIL always uses 'raw'."""
    reward_std_eps: float = STD_EPS
    """Added to σ in the standardised x, a guard against a constant D. (The shapes ``exp`` and
    ``neg_exp`` cap their exponent at ``rewards.EXP_CAP`` = 50, part of their definition.)"""
    num_trajs: int = 4
    """Expert trajectories used (picked at random from the demo file)."""
    subsample: int | None = None
    """Keep every k-th expert pair of each trajectory, from a random offset; None: the task's
    default (``default_subsample``: every 20th, every pair on Walker2d)."""
    steps: int = 1_000_000
    """Environment steps of the whole run."""
    seed: int = 0
    """Seeds the Generator, the training env and (offset) the evaluation env."""
    demos: str | None = None
    """Demo file; None: the file shipped for env_id."""
    leave_out_weak: float = LEAVE_OUT_WEAK
    """Leave out a picked trajectory whose return above the random policy's is below this share
    of the picks' median, while such picks are a minority (``demos.leave_out_weak``); 0 keeps
    every pick. The shipped files never trigger it (every episode is ≥ 0.9 × their mean)."""
    critic_hidden: tuple = (100, 100)
    """Hidden widths of the critic / discriminator (tanh)."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic."""
    gp_lambda: float = 10.0
    """λ of the gradient penalty (Eq. 13), for WDAIL's critic and GAIL's discriminator alike: the
    GAIL of ikostrikov's code, which the authors' code grew from, penalises its discriminator the
    same way. Without it the discriminator saturates during the warm-up (logits ±35 on Hopper)
    and GAIL's reward carries no signal. 0 turns it off."""
    anneal_critic_lr: bool = False
    """Decay the critic's learning rate linearly to 0 over the run, as PPO's is. Off: screened
    against HalfCheetah's late swings and not taken (``robust_default_investigation/NOTES.md``)."""
    critic_dtype: str = "float32"
    """Arithmetic of the critic (and GAIL's discriminator) during training: float32 makes its matrix
    products and tanh several times faster on a CPU (notes §2.3); every gradient check runs in float64."""
    critic_batch: int = 128
    """Policy pairs (and as many expert pairs) per critic step."""
    critic_epochs: int = 5
    """Passes over the rollout per iteration: J = critic_epochs · T / critic_batch Adam steps (80).
    The authors' 5 "epochs" are 5 steps: their epoch ends with the shorter of the expert and the
    policy loaders (notes §2.1)."""
    warmup_iters: int = 10
    """During the first warmup_iters iterations the critic trains warmup_epochs passes."""
    warmup_epochs: int = 100
    """Critic passes per iteration during warm-up (the authors' 100 "epochs", steps there: notes §2.1)."""
    critic_loss: str = "wd"
    """'wd': the Wasserstein term of Eq. 11 (means for its sums); 'tanh_wd': on tanh(D), as the authors'
    code does (the penalty and the reward keep the raw D; see ``adversary_losses.wgan_gp_loss``)."""
    eval_every: int = 50_000
    """Evaluate the deterministic policy every this many env steps (and at the end)."""
    eval_episodes: int = 10
    """Episodes per evaluation."""
    fixed_horizon: bool = False
    """Train without termination (terminate_when_unhealthy=False); evaluation keeps it."""
    num_envs: int = 2
    """Rollout streams: each rollout of T steps is num_envs streams of about T / num_envs steps,
    each an env of its own with its own action noise, seeded from ``seed`` (``rl.rollout.Streams``).
    An algorithm setting: another number is another run."""
    workers: int = 1
    """Processes that step the streams (``rl.workers``), from 1 (the main process alone) to
    ``num_envs``. Execution only: for a given ``num_envs`` every number of workers gives the same
    numbers."""
    obs_norm: str = DEFAULT_OBS_NORM
    """The observation statistics the networks read: one of ``OBS_NORMS``."""
    freeze_obs_after: int = 10
    """Iterations whose rollouts the statistics of the 'frozen…' settings take in (the authors' 10)."""
    eval_seed_offset: int = EVAL_SEED_OFFSET
    """The evaluation env is seeded ``seed + eval_seed_offset``, apart from every training stream."""
    ppo: PPOConfig = field(default_factory=imitation_ppo)
    """The policy step's settings."""

    def __post_init__(self):
        if not float(self.reward_std_eps) > 0:  # NaN refused too
            raise ValueError(f"ImitationConfig.reward_std_eps must be positive; got {self.reward_std_eps}")
        if isinstance(self.ppo, dict):
            self.ppo = PPOConfig(**self.ppo)
        self.critic_hidden = tuple(int(h) for h in self.critic_hidden)
        if self.subsample is None:
            self.subsample = default_subsample(self.env_id)
        check_choice("algo for the adversarial loop", self.algo, ADVERSARIAL_ALGOS)
        if self.algo == "gail":
            self.reward_shape = "gail"
            self.reward_input = "raw"
        check_choice("reward input", self.reward_input, REWARD_INPUTS)
        check_choice("critic loss", self.critic_loss, CRITIC_LOSSES)
        check_choice("reward shape", self.reward_shape, SHAPES)
        for name in ("steps", "num_trajs", "subsample", "critic_batch", "eval_every", "eval_episodes", "num_envs",
                     "workers"):
            if int(getattr(self, name)) <= 0:
                raise ValueError(f"{name} must be positive; got {getattr(self, name)}")
        if self.critic_epochs < 0 or self.warmup_epochs < 0 or self.warmup_iters < 0:
            raise ValueError("critic_epochs, warmup_epochs and warmup_iters must be >= 0")
        check_leave_out_weak(self.leave_out_weak)
        check_choice("--obs-norm", self.obs_norm, OBS_NORMS)
        check_choice("critic dtype", self.critic_dtype, ("float32", "float64"))
        if self.workers > self.num_envs:
            raise ValueError(f"--workers {self.workers} is more than the {self.num_envs} rollout streams (--num-envs): "
                             "each worker steps whole streams")
        if self.num_envs > self.ppo.rollout_steps:
            raise ValueError(f"--num-envs {self.num_envs} is more than the rollout's {self.ppo.rollout_steps} steps")
        if self.freeze_obs_after < 0:
            raise ValueError(f"freeze_obs_after must be >= 0; got {self.freeze_obs_after}")
        if not (np.isfinite(self.gp_lambda) and self.gp_lambda >= 0):
            raise ValueError(f"gp_lambda must be a finite number >= 0; got {self.gp_lambda}")
        for name, lr in (("critic_lr", self.critic_lr), ("ppo.lr", self.ppo.lr)):
            if not (np.isfinite(lr) and lr > 0):
                raise ValueError(f"{name} must be a positive finite number; got {lr}")

    @property
    def iterations(self) -> int:
        return max(self.steps // self.ppo.rollout_steps, 1)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["critic_hidden"] = list(self.critic_hidden)
        d["ppo"] = self.ppo.to_dict()
        return d


def check_leave_out_weak(ratio, flag: str = "leave_out_weak") -> None:
    """``leave_out_weak`` is a share from 0 (keep every pick) to 1."""
    check_float(flag, ratio, 0.0, 1.0, lo_open=False)

