"""Figures in the paper's layout: one panel per task and a fourth panel for the legend.

The paper's figures, in the order of its text: Fig. 1 the reward shapes, Fig. 2 / Fig. 4 the
normalised score against the number of trajectories (Exp. 1 / Exp. 2), Fig. 3 / Fig. 5 the learning
curves. Every function works with whatever runs exist (none: panels that say "no runs yet") and
returns ``(fig, table)``, the table being the list of dicts it drew. matplotlib is imported inside
the functions that draw (an optional, heavy dependency).
"""
from __future__ import annotations

import os

import numpy as np

from ..imitation.rewards import PAPER_SHAPES, SHAPES
from .grids import TASKS
from .results import aggregate, config_label, learning_curves, Run, select


# ---------------------------------------------------------------------------------------------
# Figures in the paper's layout: one panel per task, the legend in a fourth panel
# ---------------------------------------------------------------------------------------------
_COLORS = {s: f"C{i}" for i, s in enumerate(PAPER_SHAPES)} | {"gail": "C6", "bc": "C7"}
_TRAJ_STYLES = ("-", "--", ":", "-.")


def _color(row):
    """One hue per shape / algorithm; darker for the paper's critic loss ``wd`` (the grids' loss,
    tanh_wd, keeps the plain hue so the six shapes stay apart), paler for a fixed horizon."""
    from matplotlib.colors import to_rgb
    name = row["reward_shape"] if row["algo"] == "wdail" else row["algo"]
    c = np.array(to_rgb(_COLORS.get(name, "C9")))
    if row.get("critic_loss") == "wd":
        c = 0.55 * c
    if row.get("fixed_horizon"):
        c = c + 0.5 * (1.0 - c)
    return tuple(c)


def _series_key(row) -> tuple:
    return (row["algo"], row["reward_shape"], row["fixed_horizon"], row["critic_loss"])


def _panels(envs, title, figsize=None):
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(envs) + 1, figsize=figsize or (4.0 * len(envs) + 2.6, 3.6),
                             gridspec_kw={"width_ratios": [1] * len(envs) + [0.65]})
    axes[-1].axis("off")
    for ax, env in zip(axes, envs):
        ax.set_title(env)
    if title:
        fig.suptitle(title)
    return fig, axes


def _finish(fig, axes, envs, drawn_envs, out, ylabel):
    handles, labels = [], []
    for ax in axes[:-1]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    for ax, env in zip(axes, envs):
        if env not in drawn_envs:
            ax.text(0.5, 0.5, "no runs yet", ha="center", va="center", transform=ax.transAxes, fontsize=12,
                    color="gray")
    axes[0].set_ylabel(ylabel)
    if handles:
        axes[-1].legend(handles, labels, loc="center left", fontsize=8, frameon=False)
    else:
        axes[-1].text(0.0, 0.5, "no runs yet", va="center", fontsize=12, color="gray")
    fig.tight_layout()
    if out:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        fig.savefig(out, dpi=120)
    return fig


def _score_axes(ax):
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="expert")
    ax.axhline(0.0, color="gray", lw=0.8, ls=":", label="random policy")
    ax.set_ylim(-0.15, 1.2)


def plot_score_vs_trajs(runs: list[Run], envs=TASKS, title: str | None = None, out: str | None = None):
    """Fig. 2 / Fig. 4 layout: final normalised score (mean ± std over seeds, seeds as dots) against
    the number of expert trajectories, one panel per task, one line per algorithm / shape.
    Returns ``(fig, table)``, ``table`` = the ``aggregate`` rows drawn."""
    table = [r for r in aggregate(select(runs, env=tuple(envs))) if r["n_seeds"] > 0]
    fig, axes = _panels(envs, title)
    for ax, env in zip(axes, envs):
        rows = [r for r in table if r["env"] == env]
        series: dict[tuple, list[dict]] = {}
        for r in rows:
            series.setdefault(_series_key(r), []).append(r)
        for i, pts in enumerate(series.values()):
            pts = sorted(pts, key=lambda r: r["num_trajs"])
            x = np.array([r["num_trajs"] for r in pts], dtype=float)
            jitter = 1.0 + 0.03 * (i - (len(series) - 1) / 2)  # multiplicative: the x axis is logarithmic
            ax.errorbar(x * jitter, [r["final_mean"] for r in pts], yerr=[r["final_std"] for r in pts],
                        color=_color(pts[0]), marker="o", ms=4, capsize=3, ls="--" if pts[0]["fixed_horizon"] else "-",
                        label=pts[0]["label"])
            for r in pts:
                ax.plot([r["num_trajs"] * jitter] * r["n_seeds"], r["final_scores"], ".", color=_color(r), alpha=0.4)
        ns = sorted({r["num_trajs"] for r in rows}) or [1, 5, 10, 50]  # an empty panel gets the paper's sizes
        ax.set_xscale("log")
        ax.set_xticks(ns)
        ax.set_xticklabels([str(n) for n in ns])
        ax.set_xlim(min(ns) / 1.6, max(ns) * 1.6)
        ax.minorticks_off()
        _score_axes(ax)
        ax.set_xlabel("expert trajectories")
    _finish(fig, axes, envs, {r["env"] for r in table}, out, "final normalised score")
    return fig, table


def plot_learning_curves(runs: list[Run], envs=TASKS, column: str = "normalized_score", title: str | None = None,
                         out: str | None = None, ylabel: str | None = None):
    """Fig. 3 / Fig. 5 layout: ``column`` (default the evaluation score) against env steps, mean over
    seeds with a ± std band, one panel per task; colour = algorithm / shape, line style = number of
    trajectories and fixed horizon or not. BC (no env steps) is a horizontal dotted line at its final
    score, greyer for fewer trajectories. Unfinished seeds count as far as they got. Returns ``(fig, curves)`` (``learning_curves`` rows)."""
    from matplotlib.ticker import FuncFormatter, MaxNLocator
    curves = learning_curves(select(runs, env=tuple(envs)), column)
    fig, axes = _panels(envs, title)
    trajs = sorted({c["num_trajs"] for c in curves})
    variants = sorted({(c["num_trajs"], c["fixed_horizon"]) for c in curves})
    style = {v: _TRAJ_STYLES[i % len(_TRAJ_STYLES)] for i, v in enumerate(variants)}
    drawn = set()
    for ax, env in zip(axes, envs):
        rows = [c for c in curves if c["env"] == env]
        xmax = max([c["steps"][-1] for c in rows if c["steps"].size] + [1.0])
        seeds = sum(c["n_seeds"] for c in rows)
        running = seeds - sum(c["n_finished"] for c in rows)
        if rows:
            ax.set_title(f"{env} ({seeds} runs{f', {running} unfinished' if running else ''})")
        for c in rows:
            label = config_label(c, with_trajs=len(trajs) > 1)
            if c["steps"].size:
                line, = ax.plot(c["steps"], c["mean"], color=_color(c), ls=style[(c["num_trajs"], c["fixed_horizon"])],
                                lw=1.3, marker="o" if c["steps"].size <= 3 else None, ms=4, label=label)
                band = c["n"] > 1
                ax.fill_between(c["steps"], np.where(band, c["mean"] - c["std"], np.nan),
                                np.where(band, c["mean"] + c["std"], np.nan), color=line.get_color(), alpha=0.15)
                drawn.add(env)
            elif np.isfinite(c["flat"]):
                grey = 0.8 - 0.65 * trajs.index(c["num_trajs"]) / max(len(trajs) - 1, 1)  # darker: more trajectories
                ax.plot([0, xmax], [c["flat"]] * 2, color=(grey,) * 3, ls=":", lw=1.8, label=label)
                drawn.add(env)
        if column == "normalized_score":
            _score_axes(ax)
        if not rows:
            ax.set_xlim(0, 1e6)
        ax.xaxis.set_major_locator(MaxNLocator(5))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: "0" if v == 0 else f"{v / 1e6:g}M" if abs(v) >= 1e6
                                                   else f"{v / 1e3:g}k"))
        ax.set_xlabel("environment steps")
    _finish(fig, axes, envs, drawn, out, ylabel or ("normalised score" if column == "normalized_score" else column))
    return fig, curves


def plot_shape_bars(runs: list[Run], envs=TASKS, shapes=PAPER_SHAPES, title: str | None = None,
                    out: str | None = None):
    """The six shapes side by side per task: final normalised score (mean ± std, seeds as dots), one
    bar per number of trajectories (and per fixed-horizon / critic-loss variant when present); the
    tick labels carry each shape's sign. Returns ``(fig, table)`` (``aggregate`` rows drawn)."""
    table = [r for r in aggregate(select(runs, env=tuple(envs), algo="wdail", reward_shape=tuple(shapes)))
             if r["n_seeds"] > 0]
    variants = sorted({(r["num_trajs"], r["fixed_horizon"], str(r["critic_loss"])) for r in table})
    fig, axes = _panels(envs, title)
    width = 0.8 / max(len(variants), 1)
    sign = {"positive": "+", "negative": "−", "signed": "±"}
    for ax, env in zip(axes, envs):
        for j, v in enumerate(variants):
            n, fh, loss = v
            label = f"{n} traj" + (", fixed horizon" if fh else "") + (f" [{loss}]" if loss != "wd" else "")
            for i, s in enumerate(shapes):
                hit = [r for r in table if r["env"] == env and r["reward_shape"] == s and
                       (r["num_trajs"], r["fixed_horizon"], str(r["critic_loss"])) == v]
                if not hit:
                    continue
                r = hit[0]
                x = i - 0.4 + width * (j + 0.5)
                ax.bar(x, r["final_mean"], width * 0.9, yerr=r["final_std"], capsize=2, color=f"C{j}", alpha=0.75,
                       label=label)  # the legend panel keeps one entry per label
                ax.plot([x] * r["n_seeds"], r["final_scores"], "k.", ms=4, alpha=0.6)
        ax.set_xticks(range(len(shapes)))
        ax.set_xticklabels([f"{s} {sign[SHAPES[s].sign]}" for s in shapes], rotation=35, ha="right",
                           rotation_mode="anchor", fontsize=8)
        ax.set_xlim(-0.6, len(shapes) - 0.4)
        _score_axes(ax)
    _finish(fig, axes, envs, {r["env"] for r in table}, out, "final normalised score")
    return fig, table
