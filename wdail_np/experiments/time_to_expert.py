"""How soon a run gets there: the env steps and the wall time to its first evaluation with a
normalised score of at least ``EXPERT_TAU`` (0.9), read from its ``progress.csv`` (trains nothing).

A run that never gets there within its budget is "never". In the interquartile mean it counts
as its budget: the steps it was given (1M in the benchmark) and the wall time of its last
evaluation, so the IQM is that of min(time to 0.9, budget) over every run, and a method whose runs
miss is not made to look fast by leaving them out; how many never got there is given beside it.
The env steps are the main number: the wall time depends on the machine and on what else ran on
it at the time, so it is reported, not compared.
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from .stats import iqm, stratified_bootstrap_ci

EXPERT_TAU = 0.9
"""A run is "at the expert" from its first evaluation with a normalised score of at least this."""


def time_to_expert(run, tau: float = EXPERT_TAU) -> dict:
    """{"steps", "wall_seconds"} at the first evaluation of ``run`` (a ``results.Run``) scoring at
    least ``tau`` (None for "never" or, for the wall time, a progress file without it), and the
    run's budget: ``budget_steps`` (its planned steps, else the steps it made) and
    ``budget_wall_seconds`` (the wall time of its last evaluation)."""
    evals = [r for r in run.rows if isinstance(r.get("normalized_score"), (int, float))
             and np.isfinite(r["normalized_score"])]
    first = next((r for r in evals if r["normalized_score"] >= tau), None)
    wall = lambda r: (float(r["wall_seconds"]) if r is not None and isinstance(r.get("wall_seconds"), (int, float))
                      and np.isfinite(r["wall_seconds"]) else None)
    return {"steps": None if first is None else int(first["env_steps"]), "wall_seconds": wall(first),
            "budget_steps": int(run.steps_planned or run.env_steps),
            "budget_wall_seconds": wall(evals[-1]) if evals else None}


def censored(times: Sequence[dict], key: str) -> list[float] | None:
    """``key`` ('steps' or 'wall_seconds') of each run with "never" as its budget; None when a
    run lacks the number (e.g. no wall time recorded)."""
    out = []
    for t in times:
        v = t[key] if t[key] is not None else (t[f"budget_{key}"] if t["steps"] is None else None)
        if v is None:
            return None
        out.append(float(v))
    return out


def summarize_times(times: Mapping[str, Sequence[dict]] | Sequence[dict], reps: int = 5000) -> dict:
    """The runs' time to expert (``time_to_expert`` dicts, per task for a pooled row): every run's
    steps and wall time (None: never), how many never got there, the runs' dicts, and for steps and wall time the
    IQM with its 95 % stratified-bootstrap interval, "never" counted as the budget."""
    groups = dict(times) if isinstance(times, Mapping) else {"": list(times)}
    every = [t for g in groups.values() for t in g]
    out = {"tau": EXPERT_TAU, "n": len(every), "steps": [t["steps"] for t in every],
           "wall_seconds": [t["wall_seconds"] for t in every], "never": sum(t["steps"] is None for t in every),
           "runs": every}
    for key in ("steps", "wall_seconds"):
        per = {k: censored(g, key) for k, g in groups.items()}
        if every and all(v is not None for v in per.values()):
            out[f"{key}_iqm"] = iqm(np.concatenate(list(per.values())))
            out[f"{key}_iqm_ci95"] = list(stratified_bootstrap_ci(per, iqm, reps=reps))
        else:
            out[f"{key}_iqm"], out[f"{key}_iqm_ci95"] = None, None
    return out


def kilo_steps(steps) -> str:
    """'300k' for 300_000 env steps, 'never' for None."""
    return "never" if steps is None else f"{steps / 1000:.0f}k"


def _min(seconds) -> str:
    return "–" if seconds is None else f"{seconds / 60:.0f}"


def iqm_text(s: dict, key: str, unit) -> str:
    """'**300k** [150k, 450k]' for steps, '**21** [11, 30]' for minutes; '–' without a number."""
    if s.get(f"{key}_iqm") is None:
        return "–"
    lo, hi = s[f"{key}_iqm_ci95"]
    return f"**{unit(s[f'{key}_iqm'])}** [{unit(lo)}, {unit(hi)}]"


def time_table(table: dict) -> list[str]:
    """A row per cell and the pooled rows: steps and minutes to the first evaluation ≥ 0.9."""
    lines = [f"| task | trajectories | runs | env steps to ≥ {EXPERT_TAU} per seed | IQM [95 % CI] | never | "
             "minutes to it per seed | IQM minutes [95 % CI] |", "|---|---|---|---|---|---|---|---|"]
    for c in table["cells"]:
        t = c.get("time_to_expert")
        if not t:
            lines.append(f"| {c['env']} | {c['num_trajs']} | 0 | not run yet | | | | |")
            continue
        lines.append(f"| {c['env']} | {c['num_trajs']} | {t['n']} | {', '.join(kilo_steps(x) for x in t['steps'])} | "
                     f"{iqm_text(t, 'steps', kilo_steps)} | {t['never']} of {t['n']} | "
                     f"{', '.join(_min(x) if s is not None else 'never' for x, s in zip(t['wall_seconds'], t['steps']))} | "
                     f"{iqm_text(t, 'wall_seconds', _min)} |")
    for p in table["pooled"]:
        t = p["time_to_expert"]
        lines.append(f"| all ({', '.join(p['tasks'])}) | {p['num_trajs']} | {t['n']} runs | | "
                     f"{iqm_text(t, 'steps', kilo_steps)} | {t['never']} of {t['n']} | | {iqm_text(t, 'wall_seconds', _min)} |")
    return lines


TIME_NOTE = (f"Time to expert: the env steps (and the wall minutes) to a run's first evaluation (every 50k "
             f"steps, 10 episodes) with a normalised score ≥ {EXPERT_TAU}. A run that never gets there "
             "counts as its budget in the IQM (1M steps; the wall time of its last evaluation), so the IQM is "
             "that of min(time, budget) over every run, and \"never\" says how many did not get there. The steps "
             "are the measure; the minutes depend on the machine and on what else ran on it at the time, and are "
             "given for scale only.")


def plot_times(table: dict, ax_steps, ax_wall=None, color: str = "tab:green", offset: float = 0.0,
               width: float = 0.6, label: str | None = None) -> None:
    """The cell's IQM with its interval (bar) and every seed (dots; a run that never got there is
    a red cross at its budget) of the steps to 0.9 on ``ax_steps``, of the minutes on ``ax_wall``."""
    for ax, key, scale in ((ax_steps, "steps", 1e-3), (ax_wall, "wall_seconds", 1 / 60)):
        if ax is None:
            continue
        first = True
        for i, c in enumerate(table["cells"]):
            t = c.get("time_to_expert")
            if not t or t[f"{key}_iqm"] is None:
                continue
            x, m = i + offset, t[f"{key}_iqm"] * scale
            lo, hi = (v * scale for v in t[f"{key}_iqm_ci95"])
            ax.bar(x, m, color=color, alpha=0.35, width=width, label=label if first else None)
            ax.errorbar(x, m, yerr=[[m - lo], [hi - m]], color=color, capsize=3)
            first = False
            values = [v * scale for v in censored(t["runs"], key)]
            never = [s is None for s in t["steps"]]
            jit = x + np.linspace(-width / 4, width / 4, len(values))
            ax.scatter([j for j, n in zip(jit, never) if not n], [v for v, n in zip(values, never) if not n],
                       color="k", s=10, zorder=3)
            ax.scatter([j for j, n in zip(jit, never) if n], [v for v, n in zip(values, never) if n],
                       color="tab:red", marker="x", s=24, zorder=3)


def plot_time_to_expert(table: dict, out: str, title: str) -> str:
    """``time_to_expert.png``: steps (left) and minutes (right) to the first evaluation ≥ 0.9."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.8))
    plot_times(table, a1, a2)
    labels = [f"{c['env'].split('-')[0]}\n{c['num_trajs']} traj" for c in table["cells"]]
    for ax, what in ((a1, "thousand env steps"), (a2, "wall minutes (machine-dependent)")):
        ax.set_xticks(range(len(labels)), labels, fontsize=8)
        ax.set_ylabel(what)
    a1.set_ylim(0, 1100)
    a1.axhline(1000, color="0.5", lw=0.8, ls=":")
    a1.set_title(f"{title}: env steps to ≥ {EXPERT_TAU} (red x: never, at its budget)", fontsize=10)
    a2.set_title(f"wall time to ≥ {EXPERT_TAU}", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
