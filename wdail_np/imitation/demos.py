"""Expert demonstrations for imitation: the shipped files (``DATA_DIR``), ``load_demos`` (validated by
``demo_file``, then ``num_trajs`` trajectories picked and subsampled), the random-policy return a
normalised score needs, the rule that leaves out a picked trajectory far weaker than the others
(``leave_out_weak``), and the one-line note when the picked trajectories differ a lot in return.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, replace

import numpy as np

from ..rl.evaluation import random_policy_return
from .demo_file import DemoError, read_demo_file, read_episodes

__all__ = ["DATA_DIR", "DemoError", "Demos", "LEAVE_OUT_WEAK", "leave_out_weak", "load_demos", "read_demo_file",
           "shipped_demos_path", "spread_warning", "weak_picks", "with_random_return"]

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
    left_out: tuple = ()       # positions in ``picked`` whose pairs were left out (``leave_out_weak``)

    @property
    def left_out_returns(self) -> list[float]:
        return [float(self.picked_returns[j]) for j in self.left_out]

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


LEAVE_OUT_WEAK = 0.5
"""The default share of ``leave_out_weak``: a pick is weak below half the picks' median (above
the random policy's return)."""


def weak_picks(returns, random_return: float | None, ratio: float) -> list[int]:
    """Positions of the weak picks ``leave_out_weak`` leaves out (see there); [] if none is."""
    r = np.asarray(returns, dtype=np.float64)
    if ratio <= 0 or r.size < 3 or random_return is None or not np.isfinite(r).all():
        return []
    above = r - float(random_return)
    median = float(np.median(above))
    weak = [int(j) for j in np.flatnonzero(above < ratio * median)] if median > 0 else []
    return weak if 2 * len(weak) < r.size else []


def leave_out_weak(demos: Demos, ratio: float = LEAVE_OUT_WEAK) -> Demos:
    """Imitate the majority: ``demos`` without the pairs of the picked trajectories whose return
    is far below the others'.

    A pick is weak when its return above the random policy's, R − R_random, is below ``ratio``
    times the median of the picks' R − R_random. The weak picks are left out only while they are
    fewer than half of the picks, so with 1 or 2 picks nothing is, and neither is anything when
    the picks are no better than random (median ≤ 0) or ``ratio`` is 0. The rule reads the
    returns the demo file records for its episodes, not the learner. Needs the random-policy
    return (``with_random_return`` first). ``picked`` and ``picked_returns`` keep every pick;
    ``left_out`` names the positions left out, and ``num_trajs`` counts the picks kept.

    A learner shown a weak episode among good ones can settle on it: a Hopper that stands still
    for 1000 steps, the return of one noisy expert episode, earns the critic's reward for those
    pairs without the risk of falling (wdail_np/results/README.md, "Demonstrations of mixed quality")."""
    weak = weak_picks(demos.picked_returns, demos.random_return, ratio)
    if not weak:
        return demos
    keep = ~np.isin(demos.traj_ids, weak)
    kept = [j for j in range(len(demos.picked)) if j not in weak]
    renumber = np.full(len(demos.picked), -1)
    renumber[kept] = np.arange(len(kept))
    return replace(demos, obs=demos.obs[keep], actions=demos.actions[keep], traj_ids=renumber[demos.traj_ids[keep]],
                   num_trajs=len(kept), left_out=tuple(weak))


def spread_warning(demos: Demos, ratio: float = 0.8) -> str | None:
    """One line when the picked trajectories differ a lot in return (the weakest below ``ratio``
    of the best) and ``leave_out_weak`` left none out, else one line naming those it left out;
    None otherwise."""
    if demos.left_out:
        rest = [float(r) for j, r in enumerate(demos.picked_returns) if j not in demos.left_out]
        return (f"note: {len(demos.left_out)} of the {len(demos.picked_returns)} picked expert trajectories left out "
                f"as far weaker than the others (return {', '.join(f'{x:.0f}' for x in demos.left_out_returns)}; "
                f"the learner is shown {', '.join(f'{x:.0f}' for x in rest)}); --leave-out-weak 0 keeps every pick")
    r = np.asarray(demos.picked_returns, dtype=np.float64)
    if r.size < 2 or not np.isfinite(r).all():
        return None
    lo, hi = float(r.min()), float(r.max())
    if hi > 0 and lo < ratio * hi:
        return (f"note: the {r.size} picked expert trajectories differ a lot in return: "
                f"{', '.join(f'{x:.0f}' for x in r)} (mean {r.mean():.0f}): the learner is shown all of them")
    return None


def demos_state(d: Demos) -> dict[str, np.ndarray]:
    """The expert pairs a run picked, as arrays for its checkpoint (``demos_from_state`` reads them)."""
    meta = {"num_trajs": d.num_trajs, "env_id": d.env_id, "expert_return": d.expert_return,
            "random_return": d.random_return, "random_return_measured": d.random_return_measured,
            "left_out": list(d.left_out)}
    return {"demos/obs": d.obs, "demos/actions": d.actions, "demos/traj_ids": d.traj_ids, "demos/picked": d.picked,
            "demos/picked_returns": d.picked_returns, "demos/meta": np.array(json.dumps(meta))}


def demos_from_state(state: dict) -> Demos:
    """The expert pairs stored in a checkpoint (``demos_state``)."""
    meta = json.loads(str(state["demos/meta"]))
    return Demos(obs=np.array(state["demos/obs"]), actions=np.array(state["demos/actions"]),
                 traj_ids=np.array(state["demos/traj_ids"]), num_trajs=int(meta["num_trajs"]),
                 env_id=meta["env_id"], expert_return=meta["expert_return"], random_return=meta["random_return"],
                 picked=np.array(state["demos/picked"]), picked_returns=np.array(state["demos/picked_returns"]),
                 random_return_measured=bool(meta.get("random_return_measured", False)),
                 left_out=tuple(int(j) for j in meta.get("left_out", ())))

