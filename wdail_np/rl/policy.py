"""The Gaussian policy π(a|s) = N(μ_θ(norm(s)), diag(e^{2ℓ})), its value network, and the
``policy.npz`` checkpoint.

A policy is three things that must travel together: the mean network's parameters, the
state-independent log-std ℓ, and the observation normaliser's statistics (a policy loaded
without its normaliser sees inputs on the wrong scale).
"""
from __future__ import annotations

import json

import numpy as np

from .. import __version__
from ..nn.distributions import gaussian_log_prob, gaussian_sample
from ..nn.layers import ACTIVATIONS
from ..nn.mlp import MLP
from .envs import env_dims
from ..io.files import read_npz, save_npz_atomic
from .normalizers import ObsNormalizer


class GaussianPolicy:
    """Mean MLP + log-std + observation normaliser. ``params`` holds ``W*``/``b*`` of the mean
    network and ``log_std``, so one dict (and one Adam) covers all policy parameters."""

    def __init__(self, obs_dim: int, act_dim: int, hidden=(64, 64), activation: str = "tanh",
                 rng: np.random.Generator | None = None, init: str = "orthogonal", log_std_init: float = 0.0,
                 out_gain: float = 1.0, obs_clip: float = 10.0, obs_eps: float = 1e-8,
                 count_init: float = 1e-4, dtype=np.float64):
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.hidden = tuple(int(h) for h in hidden)
        self.net = MLP((self.obs_dim, *self.hidden, self.act_dim), activation=activation)
        rng = rng if rng is not None else np.random.default_rng(0)
        self.params = self.net.init(rng, init=init, out_gain=out_gain, dtype=dtype)
        self.params["log_std"] = np.full(self.act_dim, log_std_init, dtype=dtype)
        self.init = init
        self.obs_norm = ObsNormalizer(self.obs_dim, clip=obs_clip, eps=obs_eps, count_init=count_init)

    # -- acting -----------------------------------------------------------------------------
    def mean(self, obs_n: np.ndarray) -> np.ndarray:
        """μ(s) for already-normalised observations (N, obs_dim) -> (N, act_dim)."""
        return self.net.predict(self.params, obs_n)

    def act(self, obs: np.ndarray, rng: np.random.Generator | None = None, deterministic: bool = False):
        """Raw observation(s) -> action(s). Deterministic: the mean; else a Gaussian sample."""
        obs = np.asarray(obs, dtype=np.float64)
        single = obs.ndim == 1
        obs_n = self.obs_norm(obs.reshape(-1, self.obs_dim))
        a = self.mean(obs_n) if deterministic else self.sample(obs_n, rng)
        return a[0] if single else a

    def sample(self, obs_n: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """a ~ π(·|s) = μ(s) + σ ⊙ ξ, ξ ~ N(0, I), for already-normalised observations (N, obs_dim):
        the one sampler (``act`` and the rollout call it)."""
        return gaussian_sample(self.mean(obs_n), self.params["log_std"], rng)

    def log_prob(self, obs_n: np.ndarray, actions: np.ndarray) -> np.ndarray:
        return gaussian_log_prob(actions, self.mean(obs_n), self.params["log_std"])

    # -- checkpoint ---------------------------------------------------------------------------
    def metadata(self, env_id: str | None = None, **extra) -> dict:
        return {"format": "wdail_np.policy", "version": __version__, "env_id": env_id,
                "obs_dim": self.obs_dim, "act_dim": self.act_dim, "hidden": list(self.hidden),
                "activation": self.net.activation, "init": self.init, **extra}

    def state_dict(self, prefix: str = "pi/") -> dict[str, np.ndarray]:
        out = {f"{prefix}{k}": v.copy() for k, v in self.params.items()}
        out.update(self.obs_norm.state_dict())
        return out

    def load_state_dict(self, state: dict, prefix: str = "pi/") -> None:
        """Restore parameters and normaliser; every array is checked first (present, numbers of
        the right shape, finite): a ValueError names the first that is not."""
        for k in self.params:
            key = f"{prefix}{k}"
            if key not in state:
                raise ValueError(f"policy checkpoint {key!r} is missing")
            v = np.asarray(state[key])
            if v.dtype.kind not in "fiu":
                raise ValueError(f"policy checkpoint {key!r} holds {v.dtype} values, not numbers")
            if v.shape != self.params[k].shape:
                raise ValueError(f"policy checkpoint {key!r} has shape {v.shape}, expected {self.params[k].shape}")
            if not np.all(np.isfinite(v)):
                raise ValueError(f"policy checkpoint {key!r} contains NaN or inf values (the run that saved it "
                                 "diverged, or the file is damaged)")
        for k in self.params:
            self.params[k][...] = state[f"{prefix}{k}"]
        self.obs_norm.load_state_dict(state)

    def save(self, path: str, env_id: str | None = None, **extra_meta) -> None:
        """Write ``policy.npz`` atomically: weights, log-std, normaliser, JSON metadata."""
        arrays = self.state_dict()
        arrays["meta"] = np.array(json.dumps(self.metadata(env_id, **extra_meta)))
        save_npz_atomic(path, arrays)


MAX_DIM = 100_000
"""Largest obs_dim, act_dim and hidden width a policy file may claim."""
MAX_PARAMETERS = 50_000_000
"""Largest number of weights a policy file may claim (the package's are 10^4 to 10^5): metadata
claiming more is refused before anything is allocated."""


def policy_metadata(meta, what: str = "policy") -> dict:
    """The metadata of a policy file, checked (a JSON object; obs_dim, act_dim and the hidden
    widths whole numbers from 1 to ``MAX_DIM``, at most ``MAX_PARAMETERS`` weights in all; a
    known activation; env_id a string or null) before a network of that size is built."""
    if not isinstance(meta, dict):
        raise ValueError(f"{what}: its metadata is not a JSON object")
    missing = [k for k in ("obs_dim", "act_dim", "hidden", "activation") if k not in meta]
    if missing:
        raise ValueError(f"{what}: its metadata lacks {', '.join(missing)}: not a wdail_np policy")

    def whole(v):
        return isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= MAX_DIM

    for k in ("obs_dim", "act_dim"):
        if not whole(meta[k]):
            raise ValueError(f"{what}: metadata {k} must be a whole number from 1 to {MAX_DIM}; got {meta[k]!r}")
    hidden = meta["hidden"]
    if not isinstance(hidden, list) or len(hidden) > 64 or not all(whole(h) for h in hidden):
        raise ValueError(f"{what}: metadata hidden must be a list of layer widths from 1 to {MAX_DIM}; "
                         f"got {str(hidden)[:80]}")
    sizes = [meta["obs_dim"], *hidden, meta["act_dim"]]
    n = sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:]))
    if n > MAX_PARAMETERS:
        raise ValueError(f"{what}: metadata claims layers {sizes}, {n:.3g} weights (at most {MAX_PARAMETERS:.0e}): "
                         "not a policy this package wrote")
    if meta["activation"] not in ACTIVATIONS:
        raise ValueError(f"{what}: metadata activation {meta['activation']!r} is not one of {sorted(ACTIVATIONS)}")
    if meta.get("env_id") is not None and not isinstance(meta["env_id"], str):
        raise ValueError(f"{what}: metadata env_id must be a gymnasium id; got {meta['env_id']!r}")
    return meta


def policy_from_arrays(arrays: dict, prefix: str = "", what: str = "policy") -> tuple[GaussianPolicy, dict]:
    """Rebuild a policy from checkpoint arrays: a policy.npz (prefix ""), or the expert stored
    inside a demo file (prefix "expert/"). Metadata (``policy_metadata``) and every array
    (shapes, numbers, finite; the normaliser's variance >= 0) are checked; a ValueError names the
    file (``what``) and the array."""
    sub = {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}
    if "meta" not in sub:
        raise ValueError(f"{what} has no {prefix + 'meta'!r} entry: not a wdail_np policy checkpoint")
    try:
        if sub["meta"].dtype.kind != "U" or sub["meta"].shape != ():
            raise ValueError("not one string")
        meta = json.loads(str(sub["meta"]))
    except ValueError as e:
        raise ValueError(f"{what} has unreadable metadata ({type(e).__name__}: {e})") from None
    meta = policy_metadata(meta, what)
    pol = GaussianPolicy(meta["obs_dim"], meta["act_dim"], hidden=meta["hidden"], activation=meta["activation"])
    try:
        pol.load_state_dict(sub)
    except (KeyError, ValueError, TypeError) as e:
        raise ValueError(f"{what}: {str(e).replace('policy checkpoint ', '')}") from None
    return pol, meta


def load_policy(path: str, env=None) -> tuple[GaussianPolicy, dict]:
    """Load ``policy.npz``; with ``env``, check its dims and say clearly what does not match."""
    pol, meta = policy_from_arrays(read_npz(path, "policy file"), what=f"policy file {path!r}")
    if env is not None:
        check_policy_dims(pol, meta, env, path)
    return pol, meta


def check_policy_dims(pol: GaussianPolicy, meta: dict, env, path: str) -> None:
    """Raise ValueError saying what does not match when the policy's dims differ from the env's."""
    od, ad = env_dims(env)
    if (od, ad) != (pol.obs_dim, pol.act_dim):
        raise ValueError(f"policy {path!r} was trained on {meta.get('env_id')} with obs_dim={pol.obs_dim}, "
                         f"act_dim={pol.act_dim}; this env has obs_dim={od}, act_dim={ad}")
