"""Learning curves: normalised score against env steps, mean ± std over seeds.

Runs that share a configuration (algo, env, reward shape, number of trajectories, fixed horizon)
and differ only by seed are drawn as one line with a band.
"""
from __future__ import annotations

import os
from collections import defaultdict

import numpy as np

from ..rl.files import read_csv, read_json


def load_run(run_dir: str) -> tuple[dict, list[dict]]:
    """(config.json, progress.csv's rows) of a run folder; a damaged file is refused in one line
    naming it (``read_json``, ``read_csv``; every row needs its env_steps)."""
    cfg_path = os.path.join(run_dir, "config.json")
    prog = os.path.join(run_dir, "progress.csv")
    if not os.path.lexists(prog):
        raise FileNotFoundError(f"{run_dir!r} has no progress.csv: not a training run folder")
    cfg = read_json(cfg_path, "config.json") if os.path.lexists(cfg_path) else {}
    rows = read_csv(prog, "progress.csv")
    for i, r in enumerate(rows):
        v = r.get("env_steps")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise ValueError(f"progress.csv {prog!r}: row {i + 1} has no env_steps (a column of every progress "
                             "file): the file was edited or is not a progress file")
    return cfg, rows


def run_label(cfg: dict) -> str:
    algo = cfg.get("algo", "?")
    label = f"{algo} {cfg.get('env_id', '')}"
    if algo == "wdail":
        label += f" {cfg.get('reward_shape')}"
        if cfg.get("critic_loss", "wd") != "wd":
            label += f" ({cfg['critic_loss']})"
    label += f" {cfg.get('num_trajs')} traj"
    if cfg.get("fixed_horizon"):
        label += " fixed-horizon"
    return label


def eval_curve(rows: list[dict]):
    """(env_steps, normalised score) at the evaluated iterations."""
    pts = [(r["env_steps"], r["normalized_score"]) for r in rows
           if isinstance(r.get("normalized_score"), (int, float)) and np.isfinite(r["normalized_score"])]
    if not pts:
        return np.zeros(0), np.zeros(0)
    x, y = zip(*pts)
    return np.asarray(x, dtype=float), np.asarray(y, dtype=float)


def plot_runs(run_dirs: list[str], out: str, title: str | None = None) -> dict[str, int]:
    """Draw every configuration among ``run_dirs`` into ``out`` (PNG); returns {label: seeds}."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups: dict[str, list] = defaultdict(list)
    for d in run_dirs:
        cfg, rows = load_run(d)
        x, y = eval_curve(rows)
        if x.size:
            groups[run_label(cfg)].append((x, y))
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for label, curves in sorted(groups.items()):
        grid = np.unique(np.concatenate([c[0] for c in curves]))
        ys = np.array([np.interp(grid, x, y) for x, y in curves])  # seeds on one step grid
        m, s = ys.mean(axis=0), ys.std(axis=0)
        line, = ax.plot(grid, m, label=f"{label} ({len(curves)} seed{'s' if len(curves) > 1 else ''})")
        if len(curves) > 1:
            ax.fill_between(grid, m - s, m + s, color=line.get_color(), alpha=0.15)
            for y in ys:  # every seed, thin: a band alone hides a bimodal outcome
                ax.plot(grid, y, color=line.get_color(), lw=0.6, alpha=0.5)
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.axhline(0.0, color="gray", lw=0.8, ls=":")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("normalised score (expert = 1, random = 0)")
    if title:
        ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return {k: len(v) for k, v in groups.items()}
