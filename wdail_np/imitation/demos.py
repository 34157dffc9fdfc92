"""Expert demonstrations for imitation: the shipped files (``DATA_DIR``), ``load_demos`` (validated by
``demo_file``, then ``num_trajs`` trajectories picked and subsampled), the random-policy return a
normalised score needs, and the one-line note when the picked trajectories differ a lot in return.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, replace

import numpy as np

from ..rl.evaluation import random_policy_return
from .demo_file import DemoError, read_demo_file, read_episodes

__all__ = ["DATA_DIR", "DemoError", "Demos", "load_demos", "read_demo_file", "shipped_demos_path", "spread_warning",
           "with_random_return"]

DATA_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data")


def shipped_demos_path(env_id: str) -> str:
    """Path of the demonstrations shipped for ``env_id`` (raises if none ship)."""
    path = os.path.join(DATA_DIR, f"{env_id}.npz")
    if not os.path.exists(path):
        have = sorted(f[:-4] for f in os.listdir(DATA_DIR) if f.endswith(".npz")) if os.path.isdir(DATA_DIR) else []
        raise FileNotFoundError(f"no shipped demonstrations for {env_id!r}; shipped: {', '.join(have) or 'none'}"
                                " (pass --demos FILE)")
    return path


@dataclass
class Demos:
    """Expert (s, a) pairs ready for imitation, plus what is needed for normalised scores."""

    obs: np.ndarray            # (M, obs_dim) float64, raw (un-normalised) states
    actions: np.ndarray        # (M, act_dim) float64
    traj_ids: np.ndarray       # (M,) which picked trajectory each pair came from
    num_trajs: int
    env_id: str | None
    expert_return: float | None
    random_return: float | None
    picked: np.ndarray         # indices of the picked trajectories in the file
    picked_returns: np.ndarray
    random_return_measured: bool = False  # the file had none: measured (``with_random_return``)

    def __len__(self) -> int:
        return self.obs.shape[0]


def _pick(eps, path: str, num_trajs, subsample, rng: np.random.Generator | None):
    """``num_trajs`` trajectories (at random with ``rng``, else the first ones), every
    ``subsample``-th pair of each from a random offset: (obs, actions, traj_ids, picked)."""
    E = len(eps)
    if num_trajs is None:
        num_trajs = E
    if not isinstance(num_trajs, (int, np.integer)) or num_trajs < 1:
        raise DemoError(f"num_trajs must be a positive integer, got {num_trajs!r}")
    if num_trajs > E:
        raise DemoError(f"asked for {num_trajs} trajectories but demo file {path!r} holds only {E}")
    if not isinstance(subsample, (int, np.integer)) or subsample < 1:
        raise DemoError(f"subsample must be a positive integer, got {subsample!r}")
    longest = max(o.shape[0] for o, _ in eps)
    if subsample > longest:
        raise DemoError(f"--subsample {subsample} is longer than every trajectory of demo file {path!r} (the "
                        f"longest has {longest} steps): use at most {longest}")
    picked = np.sort(rng.choice(E, size=num_trajs, replace=False)) if rng is not None else np.arange(num_trajs)
    obs_l, act_l, ids = [], [], []
    for j, i in enumerate(picked):
        o, ac = eps[i]
        start = int(rng.integers(subsample)) if (rng is not None and subsample > 1) else 0
        start = min(start, o.shape[0] - 1)
        obs_l.append(o[start::subsample])
        act_l.append(ac[start::subsample])
        ids.append(np.full(obs_l[-1].shape[0], j))
    return np.concatenate(obs_l), np.concatenate(act_l), np.concatenate(ids), picked


def load_demos(path: str, num_trajs: int | None = None, subsample: int = 1, rng: np.random.Generator | None = None,
               env=None, env_id: str | None = None) -> Demos:
    """Load and validate a demo file, pick ``num_trajs`` trajectories (at random with ``rng``,
    else the first ones), and keep every ``subsample``-th pair of each from a random offset.

    With ``env`` (or ``env_id``), obs/action dims are checked against it. Every problem raises
    ``DemoError`` with a message naming it.
    """
    eps, ep_returns, scalars, meta, bounds = read_episodes(path, env, env_id)
    obs, actions, traj_ids, picked = _pick(eps, path, num_trajs, subsample, rng)
    actions = actions.astype(np.float64)
    if bounds is not None:  # the env clips what it executes, and the learner's actions are clipped for the critic too
        actions = np.clip(actions, *bounds)
    return Demos(obs=obs.astype(np.float64), actions=actions, traj_ids=traj_ids, num_trajs=int(len(picked)),
                 env_id=meta.get("env_id"), expert_return=scalars.get("expert_return_mean", float(ep_returns.mean())),
                 random_return=scalars.get("random_return_mean"), picked=picked, picked_returns=ep_returns[picked])


def with_random_return(demos: Demos, env_id: str) -> Demos:
    """``demos`` with a random-policy return: the file's, or, when the file has none (the
    baselines layout), measured with ``evaluation.random_policy_return`` (uniform random
    actions, 50 episodes, a fixed seed), so a normalised score exists for any demo file."""
    if demos.random_return is not None:
        return demos
    return replace(demos, random_return=random_policy_return(env_id), random_return_measured=True)


def spread_warning(demos: Demos, ratio: float = 0.8) -> str | None:
    """One line when the picked trajectories differ a lot in return (the weakest below ``ratio``
    of the best); None otherwise."""
    r = np.asarray(demos.picked_returns, dtype=np.float64)
    if r.size < 2 or not np.isfinite(r).all():
        return None
    lo, hi = float(r.min()), float(r.max())
    if hi > 0 and lo < ratio * hi:
        return (f"note: the {r.size} picked expert trajectories differ a lot in return: "
                f"{', '.join(f'{x:.0f}' for x in r)} (mean {r.mean():.0f}): the learner is shown all of them")
    return None
