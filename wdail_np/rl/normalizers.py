"""Running statistics: the observation normaliser and the discounted-return reward scaler.

``RunningMeanStd`` merges batch moments with Chan et al.'s parallel formula, so updating with
one batch of n equals updating n times with one sample.
"""
from __future__ import annotations

import numpy as np


def check_statistics(state: dict, prefix: str, shapes: dict) -> dict:
    """The saved statistics ``prefix + name`` for each of ``shapes`` ({name: shape}), checked:
    present, numbers of that shape, finite; variance >= 0, count, clip and eps > 0. A ValueError
    names the first array that is not (the caller adds the file)."""
    out = {}
    for name, shape in shapes.items():
        key = f"{prefix}{name}"
        if key not in state:
            raise ValueError(f"{key!r} is missing")
        v = np.asarray(state[key])
        if v.dtype.kind not in ("b" if name == "frozen" else "fiu"):
            raise ValueError(f"{key!r} holds {v.dtype} values, not {'a flag' if name == 'frozen' else 'numbers'}")
        if v.shape != tuple(shape):
            raise ValueError(f"{key!r} has shape {v.shape}, expected {tuple(shape)}")
        if name != "frozen" and not np.all(np.isfinite(v)):
            raise ValueError(f"{key!r} contains NaN or inf values")
        if name == "var" and np.any(v < 0):
            raise ValueError(f"{key!r} holds a negative variance")
        if name in ("count", "clip", "eps") and not v > 0:
            raise ValueError(f"{key!r} must be positive; got {v}")
        out[name] = v
    return out


class RunningMeanStd:
    """Running mean and variance of a stream of vectors shaped ``shape``."""

    def __init__(self, shape=(), count_init: float = 1e-4):
        self.mean = np.zeros(shape, dtype=np.float64)
        self.var = np.ones(shape, dtype=np.float64)
        self.count = float(count_init)  # as if count_init samples of mean 0 and variance 1 came first

    def update(self, x: np.ndarray, count: float | None = None) -> None:
        """Merge the batch ``x``; ``count``, if given, weighs it as that many samples (its mean and
        variance, counted ``count`` times)."""
        x = np.asarray(x, dtype=np.float64).reshape((-1,) + self.mean.shape)
        b_mean, b_var = x.mean(axis=0), x.var(axis=0)
        b_count = x.shape[0] if count is None else float(count)
        delta = b_mean - self.mean
        total = self.count + b_count
        self.mean = self.mean + delta * b_count / total
        m2 = self.var * self.count + b_var * b_count + delta * delta * self.count * b_count / total
        self.var = m2 / total
        self.count = total


class ObsNormalizer:
    """(obs − mean) / √(var + eps), clipped to ±clip; statistics can be frozen.

    The same object normalises the learner's states and the expert's states (notes §3.4:
    the expert must be seen through the learner's statistics). Saved with the policy.
    """

    def __init__(self, obs_dim: int, clip: float = 10.0, eps: float = 1e-8, count_init: float = 1e-4):
        self.rms = RunningMeanStd((obs_dim,), count_init)
        self.clip = float(clip)
        self.eps = float(eps)
        self.frozen = False

    def update(self, obs: np.ndarray, count: float | None = None) -> None:
        if not self.frozen:
            self.rms.update(obs, count)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        z = (np.asarray(obs, dtype=np.float64) - self.rms.mean) / np.sqrt(self.rms.var + self.eps)
        return np.clip(z, -self.clip, self.clip)

    def with_states(self, obs: np.ndarray, count: float | None = None) -> "ObsNormalizer":
        """A frozen copy whose statistics also take in ``obs`` (weighed as ``count`` samples, as
        ``RunningMeanStd.update``); this one is left as it is. Merging is order-free, so the copy
        holds what this normaliser would hold had it taken ``obs`` in first."""
        out = ObsNormalizer(self.rms.mean.shape[0], clip=self.clip, eps=self.eps)
        out.rms.mean, out.rms.var, out.rms.count = self.rms.mean.copy(), self.rms.var.copy(), self.rms.count
        out.rms.update(obs, count)
        out.frozen = True
        return out

    def state_dict(self, prefix: str = "obs_norm/") -> dict[str, np.ndarray]:
        return {f"{prefix}mean": self.rms.mean.copy(), f"{prefix}var": self.rms.var.copy(),
                f"{prefix}count": np.array(self.rms.count), f"{prefix}clip": np.array(self.clip),
                f"{prefix}frozen": np.array(self.frozen), f"{prefix}eps": np.array(self.eps)}

    def load_state_dict(self, state: dict, prefix: str = "obs_norm/") -> None:
        """Restore the statistics, checked first (``check_statistics``): a normaliser with a
        negative or NaN variance would turn every observation into NaN."""
        shape = self.rms.mean.shape
        s = check_statistics(state, prefix, {"mean": shape, "var": shape, "count": (), "clip": (), "frozen": ()})
        self.rms.mean = np.array(s["mean"], dtype=np.float64)
        self.rms.var = np.array(s["var"], dtype=np.float64)
        self.rms.count = float(s["count"])
        self.clip = float(s["clip"])
        self.frozen = bool(s["frozen"])
        if f"{prefix}eps" in state:  # files written before the ε was saved hold the default
            self.eps = float(check_statistics(state, prefix, {"eps": ()})["eps"])


class ReturnNormalizer:
    """Divides rewards by the running std of the discounted return (as VecNormalize / the
    authors' optional reward normalisation): R ← γ R + r, r̃ = r / √(Var[R] + eps), clipped.

    ``scale(rewards, dones)`` processes a time-ordered batch from one env; ``dones`` (episode
    ended after this step) resets the running return.
    """

    def __init__(self, gamma: float = 0.99, clip: float = 10.0, eps: float = 1e-8, count_init: float = 1e-4):
        self.rms = RunningMeanStd((), count_init)
        self.gamma = float(gamma)
        self.clip = float(clip)
        self.eps = float(eps)
        self.ret = 0.0

    def scale(self, rewards: np.ndarray, dones: np.ndarray, update: bool = True) -> np.ndarray:
        rewards = np.asarray(rewards, dtype=np.float64)
        returns = np.empty_like(rewards)
        ret = self.ret
        for t in range(rewards.shape[0]):  # a scalar recurrence over T steps, once per batch
            ret = self.gamma * ret + rewards[t]
            returns[t] = ret
            if dones[t]:
                ret = 0.0
        self.ret = ret
        if update:
            self.rms.update(returns)
        return np.clip(rewards / np.sqrt(self.rms.var + self.eps), -self.clip, self.clip)

    def state_dict(self, prefix: str = "ret_norm/") -> dict[str, np.ndarray]:
        return {f"{prefix}mean": np.array(self.rms.mean), f"{prefix}var": np.array(self.rms.var),
                f"{prefix}count": np.array(self.rms.count), f"{prefix}ret": np.array(self.ret)}

    def load_state_dict(self, state: dict, prefix: str = "ret_norm/") -> None:
        s = check_statistics(state, prefix, {"mean": (), "var": (), "count": (), "ret": ()})
        self.rms.mean = np.array(s["mean"], dtype=np.float64)
        self.rms.var = np.array(s["var"], dtype=np.float64)
        self.rms.count = float(s["count"])
        self.ret = float(s["ret"])
