"""Learning curves: normalised score against env steps, mean ± std over seeds.

Runs that share a configuration (algo, env, reward shape, number of trajectories, fixed horizon)
and differ only by seed are drawn as one line with a band. The folders are read with
``results.load_run``, the curves are ``results.curve``, the legend ``results.config_label``.
"""
from __future__ import annotations

import os
from collections import defaultdict

import numpy as np

from .results import config_label, curve, load_run


def plot_runs(run_dirs: list[str], out: str, title: str | None = None) -> dict[str, int]:
    """Draw every configuration among ``run_dirs`` into ``out`` (PNG); returns {label: seeds}."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups: dict[str, list] = defaultdict(list)
    for d in run_dirs:
        run = load_run(d)
        x, y = curve(run.rows)
        if x.size:
            groups[config_label(run, with_env=True, with_trajs=True)].append((x, y))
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
