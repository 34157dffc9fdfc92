"""``python -m wdail_np horizons``: Experiment 3's policies evaluated with *and* without termination.

Experiment 3 trains Hopper with a fixed horizon (``--fixed-horizon``: no termination, every episode
1000 steps) to test the survival-bias explanation, but ``train`` evaluates every run on the
registered task, with termination. A fixed-horizon policy can imitate the expert's gait well and
still fail that evaluation if it leaves Hopper's healthy range once (the episode ends there), so
this module scores each run's final ``policy.npz`` both ways, deterministically, on the training
evaluation's seed (``seed + 10000``), 10 episodes:

- ``return_term`` / ``length_term``: the registered task (the same numbers as the run's final
  evaluation; a check);
- ``return_fh`` / ``length_fh``: no termination, 1000 steps. Gymnasium's Hopper pays its healthy
  reward only while healthy when it does not terminate, so this return counts forward progress,
  control cost and healthy steps; ``healthy_fraction`` is the share of healthy steps and
  ``first_unhealthy`` the mean step at which the registered task would have ended the episode
  (1000 if never); ``speed`` and ``torso_angle``: the mean forward velocity and torso angle over
  those steps (Hopper's observation entries 5 and 1; the healthy range needs |angle| < 0.2), to
  tell a policy that hops like the expert but leans too far from one that does not hop.

The random policy is measured the same way on both variants (``algo`` ``random``), so both
returns can be normalised: ``score_term`` with the demo file's random and expert returns (as
``train`` does), ``score_fh`` with the random policy's fixed-horizon return and the expert's (the
expert never leaves the healthy range in its recorded episodes, so its return is the same both ways).

Writes ``wdail_np/results/exp3_survival_bias/horizons.csv`` (one row per run; finished runs only,
borrowed runs included). Resumable is not needed: all 24 runs take about a minute.
"""
from __future__ import annotations

import os

import numpy as np

from ..imitation.demos import load_demos, shipped_demos_path
from ..rl.envs import clip_action, make_env
from ..rl.evaluation import EVAL_SEED_OFFSET, normalized_score
from ..io.files import read_csv, write_csv
from ..rl.policy import load_policy
from . import grids as G, results as R
from .provenance import check_report_target

ENV = "Hopper-v5"
EPISODES = 10
CSV_NAME = "horizons.csv"


def rollouts(policy, fixed_horizon: bool, seed: int, episodes: int = EPISODES, env_id: str = ENV) -> dict:
    """Deterministic episodes (``policy=None``: uniform-random actions from the seeded action space):
    mean return, length, healthy fraction and first unhealthy step."""
    env = make_env(env_id, seed=seed, fixed_horizon=fixed_horizon)
    rets, lens, healthy, first, speed, angle = [], [], [], [], [], []
    try:
        for _ in range(episodes):
            o, _ = env.reset()
            done, ret, n, n_ok, first_bad = False, 0.0, 0, 0, None
            while not done:
                a = env.action_space.sample() if policy is None else clip_action(env, policy.act(o, deterministic=True))
                o, r, term, trunc, _ = env.step(a)
                speed.append(o[5]); angle.append(o[1])
                ok = bool(env.unwrapped.is_healthy)
                n_ok += ok
                if not ok and first_bad is None:
                    first_bad = n + 1
                ret, n, done = ret + r, n + 1, term or trunc
            rets.append(ret); lens.append(n); healthy.append(n_ok / n); first.append(first_bad or 1000)
    finally:
        env.close()
    return {"return": float(np.mean(rets)), "length": float(np.mean(lens)),
            "healthy_fraction": float(np.mean(healthy)), "first_unhealthy": float(np.mean(first)),
            "speed": float(np.mean(speed)), "torso_angle": float(np.mean(angle))}


def evaluate_runs(runs: list, log=print) -> list[dict]:
    """One row per finished run with a policy.npz, after the random policy's and the expert's as references."""
    demos = load_demos(shipped_demos_path(ENV))  # every recorded episode (all last 1000 steps), validated
    rand = {fh: rollouts(None, fh, seed=10_000) for fh in (False, True)}
    rand_fh = rand[True]["return"]
    rows = [{"run": "random policy", "algo": "random", "reward_shape": None, "trained_fixed_horizon": None,
             "critic_loss": None, "seed": None, **_both(rand[False], rand[True], rand_fh, demos)}]
    rows.append({"run": "expert (recorded demonstrations)", "algo": "expert", "reward_shape": None,
                 "trained_fixed_horizon": None, "critic_loss": None, "seed": None,
                 "return_term": demos.expert_return, "score_term": 1.0, "score_fh": 1.0, "healthy_fraction": 1.0,
                 "first_unhealthy": 1000.0, "speed": float(demos.obs[:, 5].mean()),
                 "torso_angle": float(demos.obs[:, 1].mean())})
    for r in runs:
        path = os.path.join(r.path, "policy.npz")
        if not (r.finished and os.path.exists(path)):
            continue
        pol, _ = load_policy(path)
        term, fh = rollouts(pol, False, r.seed + EVAL_SEED_OFFSET), rollouts(pol, True, r.seed + EVAL_SEED_OFFSET)
        rows.append({"run": os.path.relpath(r.path, G.RESULTS_DIR), "algo": r.algo, "reward_shape": r.reward_shape,
                     "trained_fixed_horizon": int(r.fixed_horizon), "critic_loss": r.critic_loss, "seed": r.seed,
                     **_both(term, fh, rand_fh, demos), "train_final_score": r.final_score})
        log(f"{rows[-1]['run']}: with termination {term['return']:.0f} ({term['length']:.0f} steps), "
            f"fixed horizon {fh['return']:.0f} (healthy {100 * fh['healthy_fraction']:.0f} %, first unhealthy step "
            f"{fh['first_unhealthy']:.0f})")
    return rows


def _both(term: dict, fh: dict, random_fh_return: float, demos) -> dict:
    e = demos.expert_return
    return {"return_term": term["return"], "length_term": term["length"],
            "score_term": normalized_score(term["return"], demos.random_return, e),
            "return_fh": fh["return"], "healthy_fraction": fh["healthy_fraction"],
            "first_unhealthy": fh["first_unhealthy"], "speed": fh["speed"], "torso_angle": fh["torso_angle"],
            "score_fh": normalized_score(fh["return"], random_fh_return, e)}


def table(root: str | None = None) -> list[dict]:
    """The committed horizons.csv (empty list if it has not been written)."""
    path = os.path.join(G.experiment_dir("exp3_survival_bias", root or G.RESULTS_DIR), CSV_NAME)
    return read_csv(path) if os.path.exists(path) else []


def summarize(rows: list[dict]) -> list[dict]:
    """Mean over seeds per (critic loss, shape, trained with a fixed horizon): both scores, healthy
    fraction and first unhealthy step; the per-seed values alongside."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if r["algo"] == "wdail":
            groups.setdefault((r["critic_loss"], r["reward_shape"], int(r["trained_fixed_horizon"]) == 1), []).append(r)
    order = {s: i for i, s in enumerate(G.EXP3_SHAPES)}
    out = []
    for (loss, shape, fh), g in sorted(groups.items(), key=lambda kv: (str(kv[0][0]) != G.LOSS, kv[0][2],
                                                                       order.get(kv[0][1], 99))):
        row = {"critic_loss": loss, "reward_shape": shape, "trained_fixed_horizon": fh, "n_seeds": len(g)}
        for k in ("score_term", "score_fh", "healthy_fraction", "first_unhealthy", "speed", "torso_angle"):
            vals = [float(r[k]) for r in g]
            row[k] = float(np.mean(vals))
            row[k + "_seeds"] = vals
        out.append(row)
    return out


def plot_horizons(rows: list[dict], out: str | None = None, loss: str = G.LOSS):
    """Two panels per shape, trained with termination vs with a fixed horizon: the normalised score
    evaluated both ways, and the share of healthy steps in 1000-step episodes (seeds as dots)."""
    import matplotlib.pyplot as plt
    summ = [r for r in summarize(rows) if r["critic_loss"] == loss]
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8))
    shapes = [s for s in G.EXP3_SHAPES if any(r["reward_shape"] == s for r in summ)] or list(G.EXP3_SHAPES)
    bars = [("score_term", False, "trained terminating, eval terminating"),
            ("score_term", True, "trained fixed horizon, eval terminating"),
            ("score_fh", True, "trained fixed horizon, eval fixed horizon")]
    for ax, metrics, ylabel in ((axes[0], bars, "normalised score"),
                                (axes[1], [("healthy_fraction", False, "trained terminating"),
                                           ("healthy_fraction", True, "trained fixed horizon")],
                                 "healthy share of 1000 fixed-horizon steps")):
        w = 0.8 / len(metrics)
        for j, (key, fh, label) in enumerate(metrics):
            for i, s in enumerate(shapes):
                hit = [r for r in summ if r["reward_shape"] == s and r["trained_fixed_horizon"] == fh]
                if not hit:
                    continue
                x = i - 0.4 + w * (j + 0.5)
                ax.bar(x, hit[0][key], w * 0.9, color=f"C{j}", alpha=0.75, label=label)
                ax.plot([x] * len(hit[0][key + "_seeds"]), hit[0][key + "_seeds"], "k.", ms=4)
        ax.set_xticks(range(len(shapes)))
        ax.set_xticklabels(shapes)
        ax.set_ylabel(ylabel)
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.axhline(0.0, color="gray", lw=0.8, ls=":")
        handles, labels = ax.get_legend_handles_labels()
        uniq = dict(zip(labels, handles))
        ax.legend(uniq.values(), uniq.keys(), fontsize=7, loc="upper left")
        if not summ:
            ax.text(0.5, 0.5, "no runs yet", ha="center", va="center", transform=ax.transAxes, color="gray")
    fig.suptitle(f"Experiment 3, Hopper-v5 [{loss}]: each policy evaluated with and without termination")
    fig.tight_layout()
    if out:
        fig.savefig(out, dpi=120)
    return fig


def horizons_main(out: str | None = None) -> int:
    """``python -m wdail_np horizons``: score Experiment 3's policies both ways into ``out``
    (default: ``exp3_survival_bias/horizons.csv``; from an installed package ``out`` is needed)."""
    check_report_target(out or os.path.join(G.experiment_dir("exp3_survival_bias"), CSV_NAME), "horizons", "--out")
    runs = R.select(R.load_experiment("exp3_survival_bias") +
                    R.load_runs(os.path.join(G.RESULTS_DIR, "exp3_survival_bias_wd")), env=ENV)
    rows = evaluate_runs(runs)
    out = out or os.path.join(G.experiment_dir("exp3_survival_bias"), CSV_NAME)
    write_csv(out, rows)
    print(f"wrote {out} ({len(rows) - 2} runs, the random policy and the expert)")
    return 0
