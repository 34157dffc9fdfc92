"""The demo file: its npz format (written by ``python -m wdail_np expert``, read by ``demos.load_demos``),
its checks, and the writer.

File layout (one npz, no pickles; written by ``python -m wdail_np expert``):

| key | shape / type | meaning |
|---|---|---|
| ``obs`` | (S, obs_dim) float32 | every state s_t of every episode, episodes back to back |
| ``actions`` | (S, act_dim) float32 | the expert's (clipped, deterministic) action a_t |
| ``rewards`` | (S,) float64 | the env reward r_t |
| ``terminated`` / ``truncated`` | (S,) bool | how each step ended (True only on an episode's last step) |
| ``episode_starts`` | (E + 1,) int64 | episode i is rows ``episode_starts[i]:episode_starts[i+1]`` |
| ``ep_returns`` / ``ep_lengths`` | (E,) | per-episode return and length |
| ``expert_return_mean`` / ``_std`` | () float64 | over the E recorded episodes |
| ``random_return_mean`` / ``_std`` | () float64 | uniform-random actions, E episodes, same env |
| ``meta`` | () str | JSON: format, version, env_id, obs_dim, act_dim, seed, command, ... |
| ``expert/…`` | | the expert policy itself (``policy.policy_from_arrays(arrays, "expert/")``) |

``load_demos`` also reads the OpenAI-baselines GAIL layout: ``obs`` (N, T, obs_dim), ``acs``
(N, T, act_dim), ``rews`` (N, T), ``ep_rets`` (N,) — every one of the N trajectories (the
authors' loader kept only the first).
"""
from __future__ import annotations

import json

import numpy as np

from ..rl.envs import env_dims, make_env
from ..io.files import read_npz, save_npz_atomic


class DemoError(ValueError):
    """A demonstration file that cannot be used; the message names the problem."""


def _real(a: dict, key: str, path: str) -> np.ndarray:
    """``a[key]`` if it holds real numbers (integers or floats), else a DemoError naming it."""
    arr = a[key]
    if arr.dtype.kind not in "fiu":
        raise DemoError(f"demo file {path!r}: {key!r} has dtype {arr.dtype}, expected numbers")
    return arr


def _episodes_native(a: dict, path: str):
    need = ["obs", "actions", "rewards", "terminated", "truncated", "episode_starts", "ep_returns", "ep_lengths"]
    missing = [k for k in need if k not in a]
    if missing:
        raise DemoError(f"demo file {path!r} is missing key(s) {missing}")
    obs, act, starts = a["obs"], a["actions"], a["episode_starts"]
    if obs.ndim != 2 or act.ndim != 2:
        raise DemoError(f"demo file {path!r}: 'obs' and 'actions' must be 2-D, got {obs.shape} and {act.shape}")
    if obs.shape[0] != act.shape[0] or a["rewards"].shape != (obs.shape[0],):
        raise DemoError(f"demo file {path!r}: obs {obs.shape}, actions {act.shape} and rewards "
                        f"{a['rewards'].shape} disagree on the number of steps")
    if starts.ndim != 1 or starts.size < 2 or not np.issubdtype(starts.dtype, np.integer):
        raise DemoError(f"demo file {path!r}: 'episode_starts' must be a 1-D integer array of E+1 offsets")
    if starts[0] != 0 or starts[-1] != obs.shape[0] or np.any(np.diff(starts) <= 0):
        raise DemoError(f"demo file {path!r}: 'episode_starts' must rise from 0 to {obs.shape[0]}")
    E = starts.size - 1
    if a["ep_returns"].shape != (E,) or a["ep_lengths"].shape != (E,):
        raise DemoError(f"demo file {path!r}: ep_returns/ep_lengths must have {E} entries")
    if np.any(np.diff(starts) != _real(a, "ep_lengths", path)):
        raise DemoError(f"demo file {path!r}: ep_lengths do not match episode_starts")
    eps = [(obs[s:e], act[s:e]) for s, e in zip(starts[:-1], starts[1:])]
    return eps, _real(a, "ep_returns", path).astype(np.float64)


def _episodes_baselines(a: dict, path: str):
    missing = [k for k in ("obs", "acs", "rews", "ep_rets") if k not in a]
    if missing:
        raise DemoError(f"baselines-layout demo file {path!r} is missing key(s) {missing}")
    obs, act = a["obs"], a["acs"]
    if obs.ndim != 3 or act.ndim != 3 or obs.shape[:2] != act.shape[:2] or 0 in obs.shape[:2]:
        raise DemoError(f"baselines-layout demo file {path!r}: obs {obs.shape} and acs {act.shape} "
                        "must be (N, T, dim) with the same N, T (both at least 1)")
    N, T = obs.shape[:2]
    if a["rews"].shape != (N, T) or a["ep_rets"].shape != (N,):
        raise DemoError(f"baselines-layout demo file {path!r}: rews must be {(N, T)} and ep_rets {(N,)}")
    lens = np.full(N, T)
    if "ep_lens" in a:
        lens = _real(a, "ep_lens", path)
        if lens.shape != (N,) or np.any(lens != np.round(lens)) or np.any(lens < 1) or np.any(lens > T):
            raise DemoError(f"baselines-layout demo file {path!r}: ep_lens must hold {N} whole numbers "
                            f"between 1 and {T}")
    eps = [(obs[i, :int(lens[i])], act[i, :int(lens[i])]) for i in range(N)]
    return eps, _real(a, "ep_rets", path).astype(np.float64)


def read_demo_file(path: str) -> dict:
    """All arrays of a demo file, after the checks that need no env."""
    try:
        return read_npz(path, "demo file")
    except FileNotFoundError as e:
        raise DemoError(str(e)) from None
    except ValueError as e:
        raise DemoError(str(e)) from None


MAX_ABS_STATE = 1e6
"""Largest state component a demo file may hold: MuJoCo states are O(1) to O(100); numbers like
1e300 are finite, but no task produces them, and the critic would overflow on them."""
ACTION_SLACK = 0.5
"""Actions may lie outside the env's bounds by this fraction of the bounds' width (a recorder
that kept the unclipped Gaussian sample); they are clipped as the env clips them. Further out,
the file does not hold this task's actions."""


def _check_content(a: dict, path: str, baselines: bool, ep_returns: np.ndarray, scalars: dict) -> None:
    """Checks that need no env: states of a plausible size, returns that make a normalised score
    meaningful (expert above random) and agree with the recorded rewards (native layout)."""
    obs = _real(a, "obs", path)
    if obs.size and np.max(np.abs(obs)) > MAX_ABS_STATE:
        raise DemoError(f"demo file {path!r}: 'obs' holds values as large as {np.max(np.abs(obs)):.3g}; no task's "
                        "states come near that: the file is damaged or holds something else; re-record it")
    exp, rnd = scalars.get("expert_return_mean"), scalars.get("random_return_mean")
    if exp is not None and rnd is not None and exp < rnd:
        raise DemoError(f"demo file {path!r}: the expert's mean return ({exp:.6g}) is below the random policy's "
                        f"({rnd:.6g}), so normalised scores would be meaningless; re-record the demonstrations "
                        "with a trained expert (python -m wdail_np expert)")
    if baselines:
        return
    starts = a["episode_starts"]
    sums = np.add.reduceat(_real(a, "rewards", path).astype(np.float64), starts[:-1])
    if not np.allclose(sums, ep_returns, rtol=1e-4, atol=1e-3):
        i = int(np.argmax(np.abs(sums - ep_returns)))
        raise DemoError(f"demo file {path!r}: 'ep_returns' disagrees with the recorded rewards (episode {i}: "
                        f"{ep_returns[i]:.6g} against a sum of {sums[i]:.6g}): the file was edited; re-record it")
    if exp is not None and not np.isclose(exp, ep_returns.mean(), rtol=1e-4, atol=1e-3):
        raise DemoError(f"demo file {path!r}: 'expert_return_mean' ({exp:.6g}) is not the mean of its episodes' "
                        f"returns ({ep_returns.mean():.6g}): the file was edited; re-record it")


def _check_actions(eps, path: str, name: str, low: np.ndarray, high: np.ndarray):
    """Refuse actions far outside the env's bounds (``ACTION_SLACK``); returns the bounds to clip to."""
    width = np.where(np.isfinite(high - low), high - low, np.inf)
    lo, hi = low - ACTION_SLACK * width, high + ACTION_SLACK * width
    for o, ac in eps:
        out = (ac < lo) | (ac > hi)
        if np.any(out):
            worst = float(ac[out][np.argmax(np.abs(ac[out]))])
            raise DemoError(f"demo file {path!r}: 'actions' reach {worst:.3g}, far outside {name}'s action bounds "
                            f"[{float(np.min(low)):.3g}, {float(np.max(high)):.3g}]: the file holds another task's "
                            "actions, or scaled ones; re-record it")
    return low, high


def _check_numbers(a, path: str, baselines: bool) -> dict:
    """Every array finite, the two return scalars (where present) single finite numbers that
    differ; returns them as {name: float}."""
    for key in (("obs", "acs", "rews", "ep_rets") if baselines else ("obs", "actions", "rewards", "ep_returns")):
        if not np.all(np.isfinite(_real(a, key, path))):
            raise DemoError(f"demo file {path!r}: {key!r} contains NaN or inf values")
    scalars = {}
    for key in ("expert_return_mean", "random_return_mean"):
        if key in a:
            v = _real(a, key, path)
            if v.shape != () or not np.isfinite(v):
                got = f"an array of shape {v.shape}" if v.shape != () else str(v)
                raise DemoError(f"demo file {path!r}: {key!r} must be one finite number, got {got}")
            scalars[key] = float(v)
    if len(scalars) == 2 and scalars["expert_return_mean"] == scalars["random_return_mean"]:
        raise DemoError(f"demo file {path!r}: expert and random returns are equal ({scalars['random_return_mean']}), "
                        "so normalised scores are undefined")
    return scalars


def _read_meta(a, path: str) -> dict:
    """The file's ``meta`` JSON object ({} without one)."""
    if "meta" not in a:
        return {}
    try:
        if a["meta"].dtype.kind != "U" or a["meta"].shape != ():
            raise ValueError
        meta = json.loads(str(a["meta"]))
        if not isinstance(meta, dict):
            raise ValueError
    except ValueError:
        raise DemoError(f"demo file {path!r}: 'meta' is not a JSON object") from None
    return meta


def _check_env(eps, path: str, meta: dict, env, env_id: str | None):
    """With ``env`` (or ``env_id``): the dims, the recorded task and the actions' range checked
    against it; returns the action bounds to clip to, or None without an env."""
    obs_dim, act_dim = eps[0][0].shape[1], eps[0][1].shape[1]
    own_env = env is None and env_id is not None
    if own_env:
        env = make_env(env_id)
    if env is None:
        return None
    od, ad = env_dims(env)
    name = env.spec.id if env.spec is not None else "the env"
    low, high = np.asarray(env.action_space.low, np.float64), np.asarray(env.action_space.high, np.float64)
    has_spec = env.spec is not None
    if own_env:  # only its dimensions were needed
        env.close()
    if (obs_dim, act_dim) != (od, ad):
        raise DemoError(f"demo file {path!r} has obs_dim={obs_dim}, act_dim={act_dim} "
                        f"(recorded on {meta.get('env_id', 'an unknown env')}); {name} has obs_dim={od}, act_dim={ad}")
    recorded = meta.get("env_id")
    if recorded is not None and has_spec and recorded != name:
        raise DemoError(f"demo file {path!r} was recorded on {recorded}, not {name}: pass --demos a file of "
                        f"{name} (or --env {recorded})")
    return _check_actions(eps, path, name, low, high)


def read_episodes(path: str, env=None, env_id: str | None = None):
    """Read and check a demo file (either layout): ``(episodes, ep_returns, scalars, meta, bounds)``,
    episodes a list of (obs, actions) per episode, scalars {"expert_return_mean", "random_return_mean"}
    where present, bounds the env's action bounds to clip to (None without ``env`` / ``env_id``,
    against which the dims, the recorded task and the actions' range are checked)."""
    a = read_demo_file(path)
    baselines = "acs" in a and "actions" not in a
    eps, ep_returns = (_episodes_baselines if baselines else _episodes_native)(a, path)
    scalars = _check_numbers(a, path, baselines)
    _check_content(a, path, baselines, ep_returns, scalars)
    meta = _read_meta(a, path)
    obs_dim, act_dim = eps[0][0].shape[1], eps[0][1].shape[1]
    if obs_dim == 0 or act_dim == 0:
        raise DemoError(f"demo file {path!r}: states have {obs_dim} and actions {act_dim} components")
    return eps, ep_returns, scalars, meta, _check_env(eps, path, meta, env, env_id)


def save_demos(path: str, trajs: list[dict], random_returns: np.ndarray, meta: dict, expert_arrays: dict) -> None:
    """Write the native format from recorded trajectories (dicts of obs/actions/rewards/...)."""
    lengths = np.array([t["obs"].shape[0] for t in trajs], dtype=np.int64)
    returns = np.array([float(np.sum(t["rewards"])) for t in trajs])
    arrays = {
        "obs": np.concatenate([t["obs"] for t in trajs]).astype(np.float32),
        "actions": np.concatenate([t["actions"] for t in trajs]).astype(np.float32),
        "rewards": np.concatenate([t["rewards"] for t in trajs]).astype(np.float64),
        "terminated": np.concatenate([t["terminated"] for t in trajs]).astype(bool),
        "truncated": np.concatenate([t["truncated"] for t in trajs]).astype(bool),
        "episode_starts": np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        "ep_returns": returns, "ep_lengths": lengths,
        "expert_return_mean": np.array(returns.mean()), "expert_return_std": np.array(returns.std()),
        "random_return_mean": np.array(np.mean(random_returns)), "random_return_std": np.array(np.std(random_returns)),
        "random_returns": np.asarray(random_returns, dtype=np.float64),
        "meta": np.array(json.dumps(meta)),
    }
    arrays.update({f"expert/{k}": v for k, v in expert_arrays.items()})
    save_npz_atomic(path, arrays, compress=True)
