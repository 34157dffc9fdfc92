"""PPO's settings, one dataclass: what a PPO run (an expert's, or the policy step of WDAIL and
GAIL, ``imitation.config.ImitationConfig.ppo``) reads, field by field."""
from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass
class PPOConfig:
    """PPO settings. Defaults are the WDAIL authors' PPO (notes §2.1); the reward normalisation
    (``norm_reward``) is their option, off by default there and here, on in every imitation run
    (``imitation.config.imitation_ppo``)."""

    rollout_steps: int = 2048
    """T: environment steps collected per iteration (over all rollout streams)."""
    epochs: int = 10
    """K: passes over the rollout per iteration."""
    minibatch_size: int = 64
    """Samples per gradient step; the rollout is split into rollout_steps // minibatch_size."""
    lr: float = 3e-4
    """Adam learning rate (policy, log-std and value net share one optimiser)."""
    adam_eps: float = 1e-5
    """Adam's ε (the authors' and CleanRL's PPO, not Adam's 1e-8 default)."""
    anneal_lr: bool = True
    """Decay the learning rate linearly to 0 over the whole run."""
    clip: float = 0.2
    """ε of the clipped surrogate (Eq. 10), also the value-clipping range."""
    clip_value_loss: bool = True
    """Use the clipped value loss max((V−R)², (V_clip−R)²)."""
    vf_coef: float = 0.5
    """c_v: weight of the value loss."""
    ent_coef: float = 0.0
    """c_H: weight of the entropy bonus."""
    max_grad_norm: float = 0.5
    """Global gradient-norm clip over all parameters."""
    gamma: float = 0.99
    """Discount γ."""
    gae_lambda: float = 0.95
    """GAE λ."""
    norm_adv: str = "batch"
    """Advantage normalisation: 'batch' (whole rollout, the authors'), 'minibatch' (CleanRL) or 'none'."""
    adv_eps: float = 1e-8
    """Added to the advantages' standard deviation when they are standardised (a guard against 0)."""
    hidden: tuple = (64, 64)
    """Hidden widths of the policy mean network and of the value network."""
    activation: str = "tanh"
    """Hidden activation of both networks."""
    init: str = "orthogonal"
    """'orthogonal' (gain √2 hidden, 1 on the heads) or 'uniform' fan-in."""
    log_std_init: float = 0.0
    """Initial state-independent log-std ℓ."""
    norm_reward: bool = False
    """Divide rewards by a running std of the discounted return (VecNormalize-style)."""
    return_clip: float = 10.0
    """With ``norm_reward``: the scaled reward is clipped to ±return_clip."""
    obs_clip: float = 10.0
    """Normalised observations are clipped to ±obs_clip (the policy's, the value net's, the critic's)."""
    norm_eps: float = 1e-8
    """Added to a running variance before its square root (the observations', the returns')."""
    norm_count_init: float = 1e-4
    """The running statistics start as if they had seen this many samples of mean 0, variance 1."""

    def __post_init__(self):
        self.hidden = tuple(int(h) for h in self.hidden)
        for name in ("rollout_steps", "epochs", "minibatch_size"):
            if int(getattr(self, name)) <= 0:
                raise ValueError(f"PPOConfig.{name} must be positive; got {getattr(self, name)}")
        for name in ("adv_eps", "norm_eps", "norm_count_init"):
            if not float(getattr(self, name)) > 0:  # NaN refused too
                raise ValueError(f"PPOConfig.{name} must be positive; got {getattr(self, name)}")
        if self.minibatch_size > self.rollout_steps:
            raise ValueError(f"minibatch_size {self.minibatch_size} > rollout_steps {self.rollout_steps}")
        if self.norm_adv not in ("batch", "minibatch", "none"):
            raise ValueError(f"norm_adv must be 'batch', 'minibatch' or 'none'; got {self.norm_adv!r}")

    @property
    def num_minibatches(self) -> int:
        return self.rollout_steps // self.minibatch_size

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d
