"""Demonstrations from elsewhere with one weak trajectory among four: a demo file in the
OpenAI-baselines GAIL layout (``obs``, ``acs``, ``rews``, ``ep_rets``, ``ep_lens``; no random-policy
return, so a run measures it) holding ``good`` episodes of the shipped expert and one episode of
the same expert acting with Gaussian action noise, much weaker than the others.

It stands in for the case a robust learner must survive: demonstrations made by someone else,
not all equally good. With four trajectories in the file, ``train --num-trajs 4`` picks all of
them, whatever its seed; by default it then leaves the weak one out (``demos.leave_out_weak``), and
``--leave-out-weak 0`` shows the learner all four.

    python -m wdail_np.experiments.weak_pick --env Hopper-v5 --out FILE.npz [--good 3] [--weak-frac 0.5] [--seed 0]
    python -m wdail_np.experiments.weak_pick --summarize DIR

``--summarize DIR`` reads the finished runs ``DIR/<env>/<run>/`` made from such files and writes
``DIR/weak_pick.json`` and ``DIR/weak_pick.md``: each run's final and best normalised score as
``summary.json`` has it (the expert return of a baselines file is the mean of all its episodes,
the weak one included) and against the good episodes alone, (R − R_random) / (R_good − R_random).

The noise grows (σ = 0.1, 0.15, 0.225, ...) until one episode's return is at most ``weak_frac``
times the good episodes' mean; the file records the noisy actions the env executed.
"""
from __future__ import annotations

import argparse
import glob
import json
import os

import numpy as np

from ..imitation.demo_file import read_demo_file
from ..imitation.demos import shipped_demos_path
from ..rl.envs import clip_action, make_env
from ..rl.evaluation import normalized_score
from ..io.files import read_json, write_json, write_text_atomic
from ..rl.policy import policy_from_arrays
from ..io.files import save_npz_atomic

WEAK_SEED_OFFSET = 30_000
"""The env seed of the weak episode is ``seed + WEAK_SEED_OFFSET`` (apart from every other seed)."""
SIGMAS = 0.1 * 1.5 ** np.arange(12)
"""The action-noise std tried, in order, until an episode is weak enough (0.1 to 8.6)."""


def noisy_episode(env, policy, sigma: float, rng: np.random.Generator) -> dict:
    """One episode of ``policy``'s mean action plus N(0, σ²) noise, clipped; the executed actions."""
    o, _ = env.reset()
    obs, acts, rews, done = [], [], [], False
    while not done:
        a = clip_action(env, policy.act(o, deterministic=True) + sigma * rng.standard_normal(policy.act_dim))
        o2, r, term, trunc, _ = env.step(a)
        obs.append(o); acts.append(a); rews.append(r)
        o, done = o2, term or trunc
    return {"obs": np.asarray(obs), "actions": np.asarray(acts), "rewards": np.asarray(rews)}


def shipped_episodes(env_id: str, n: int) -> tuple[list[dict], object]:
    """The first ``n`` episodes of the shipped demo file and its expert policy."""
    a = read_demo_file(shipped_demos_path(env_id))
    s = a["episode_starts"]
    eps = [{"obs": a["obs"][s[i]:s[i + 1]], "actions": a["actions"][s[i]:s[i + 1]],
            "rewards": a["rewards"][s[i]:s[i + 1]]} for i in range(n)]
    policy, _ = policy_from_arrays(a, "expert/", what=f"the expert shipped for {env_id}")
    return eps, policy


def baselines_arrays(episodes: list[dict]) -> dict[str, np.ndarray]:
    """Episodes in the baselines layout, padded with zeros to the longest (``ep_lens`` says how long)."""
    n, T = len(episodes), max(len(e["rewards"]) for e in episodes)
    out = {"obs": np.zeros((n, T, episodes[0]["obs"].shape[1]), np.float32),
           "acs": np.zeros((n, T, episodes[0]["actions"].shape[1]), np.float32),
           "rews": np.zeros((n, T)), "ep_lens": np.array([len(e["rewards"]) for e in episodes], np.int64)}
    for i, e in enumerate(episodes):
        L = len(e["rewards"])
        out["obs"][i, :L], out["acs"][i, :L], out["rews"][i, :L] = e["obs"], e["actions"], e["rewards"]
    out["ep_rets"] = out["rews"].sum(1)
    return out


def weak_pick_file(env_id: str, out: str, good: int = 3, weak_frac: float = 0.5, seed: int = 0) -> dict:
    """Write the file; returns what it holds (returns, σ of the weak episode, where it sits)."""
    if not 0 < weak_frac < 1:
        raise ValueError(f"--weak-frac must lie between 0 and 1; got {weak_frac}")
    eps, policy = shipped_episodes(env_id, good)
    target = weak_frac * float(np.mean([e["rewards"].sum() for e in eps]))
    rng = np.random.default_rng(seed)
    env = make_env(env_id, seed=seed + WEAK_SEED_OFFSET)
    try:
        for sigma in SIGMAS:
            weak = noisy_episode(env, policy, float(sigma), rng)
            if weak["rewards"].sum() <= target:
                break
        else:
            raise RuntimeError(f"no episode of {env_id} fell to {weak_frac} x the expert's return with σ up to "
                               f"{SIGMAS[-1]:.1f}")
    finally:
        env.close()
    at = int(rng.integers(good + 1))  # where the weak episode sits among the four
    eps.insert(at, weak)
    save_npz_atomic(out, baselines_arrays(eps), compress=True)
    return {"env_id": env_id, "file": out, "returns": [float(e["rewards"].sum()) for e in eps],
            "lengths": [len(e["rewards"]) for e in eps], "weak_index": at, "weak_sigma": float(sigma),
            "weak_frac": weak_frac, "seed": seed}


def weak_pick_runs(root: str) -> list[dict]:
    """Every finished run under ``root/<env>/`` with its scores, against the whole file and against
    its good episodes (the picked returns without the weakest), and the picks it left out
    (``demos.leave_out_weak``; none in a run made before the rule)."""
    rows = []
    for path in sorted(glob.glob(os.path.join(root, "*", "*", "summary.json"))):
        s = read_json(path, "summary.json")
        cfg = read_json(os.path.join(os.path.dirname(path), "config.json"), "config.json")
        picked = sorted(s["picked_returns"])
        good = float(np.mean(picked[1:]))
        rnd = s["random_return"]
        rows.append({"env": s["env"], "seed": s["seed"], "run": os.path.relpath(os.path.dirname(path), root),
                     "demos": cfg.get("demos"), "picked_returns": s["picked_returns"],
                     "left_out_returns": s.get("left_out_returns", []),
                     "weak_return": picked[0], "good_return": good, "random_return": rnd,
                     "final_normalized_score": s["final_normalized_score"],
                     "best_normalized_score": s["best_normalized_score"],
                     "final_vs_good": normalized_score(s["final_eval_return"], rnd, good),
                     "best_vs_good": normalized_score(s["best_eval_return"], rnd, good),
                     "code_commit": cfg.get("code_commit")})
    return rows


def summarize_dir(root: str) -> str:
    """``root/weak_pick.json`` and ``root/weak_pick.md`` from the finished runs; returns the table."""
    rows = weak_pick_runs(root)
    if not rows:
        raise ValueError(f"--summarize {root!r}: no finished run under {root}/<env>/")
    lines = ["| task | seed | picked returns (weak one first) | left out | random | final score | best | final vs "
             "the good episodes | best vs the good episodes |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        rets = ", ".join(f"{x:.0f}" for x in sorted(r["picked_returns"]))
        out = ", ".join(f"{x:.0f}" for x in r["left_out_returns"]) or "none"
        lines.append(f"| {r['env']} | {r['seed']} | {rets} | {out} | {r['random_return']:.0f} | "
                     f"{r['final_normalized_score']:.2f} | {r['best_normalized_score']:.2f} | "
                     f"{r['final_vs_good']:.2f} | {r['best_vs_good']:.2f} |")
    text = "\n".join(lines) + "\n"
    write_json(os.path.join(root, "weak_pick.json"), {"runs": rows})
    write_text_atomic(os.path.join(root, "weak_pick.md"), "# Demonstrations with one weak trajectory among four\n\n"
                      "Written by `python -m wdail_np.experiments.weak_pick --summarize` from the runs in this "
                      "folder.\n\n" + text)
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m wdail_np.experiments.weak_pick", description=__doc__.split("\n")[0])
    ap.add_argument("--env", help="a task with a shipped demo file, e.g. Hopper-v5")
    ap.add_argument("--out", help="the .npz to write")
    ap.add_argument("--good", type=int, default=3, help="episodes of the shipped expert (default 3)")
    ap.add_argument("--weak-frac", type=float, default=0.5, help="the weak episode's return is at most this "
                    "times the good ones' mean (default 0.5)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--summarize", metavar="DIR", help="summarise the finished runs under DIR instead")
    a = ap.parse_args(argv)
    if a.summarize:
        print(summarize_dir(a.summarize), end="")
        return 0
    if not (a.env and a.out):
        ap.error("--env and --out are required (or --summarize DIR)")
    print(json.dumps(weak_pick_file(a.env, a.out, a.good, a.weak_frac, a.seed)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
