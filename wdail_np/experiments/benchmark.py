"""The default's benchmark: WDAIL with today's defaults on every seed, read with statistics fit
for a claim about every seed.

``python -m wdail_np benchmark`` (trains nothing) reads the runs of ``BENCHMARK``'s grid
(5 seeds x 3 tasks x 1 and 4 trajectories, 1M env steps, default settings; made by
``BENCHMARK["command"]``, resumable) and writes ``wdail_np/results/robust_default/benchmark.json``,
``benchmark.md`` and ``benchmark.png``: per cell the final score of every seed, the mean, the
interquartile mean with its 95 % stratified-bootstrap interval (``stats``), the share of seeds
≥ 0.8, and the same pooled over the three tasks. Also the ``demo`` seeds (``DEMO_DIR``; for another
setting's folder, its own ``demo_seeds/`` if it has one).
"""
from __future__ import annotations

import json
import os

import numpy as np

from ..imitation.config import ImitationConfig, obs_norm_fields
from ..imitation.demos import weak_picks
from ..rl.files import portable_path, read_json, write_json
from .grids import RESULTS_DIR, sweep_command, TASKS
from .report import fill_readme
from .reevaluate import reevaluate as reevaluate_runs
from .results import load_run, on_shipped_data
from .stats import share_at_least, summarize
from .sweep import grid, is_done

TAU = 0.8  # a seed "works" at a final normalised score of at least this
BENCHMARK = dict(envs=TASKS, algos=("wdail",), shapes=("exp",), num_trajs=(4, 1), seeds=(0, 1, 2, 3, 4),
                 steps=1_000_000)
FOLDER = "robust_default"
BENCHMARK["command"] = sweep_command(f"wdail_np/results/{FOLDER}", **BENCHMARK)
GAIL_FOLDER = "gail_default"  # GAIL on the same grid with today's defaults
CANDIDATES = {"robust_frozen": {"obs_norm": "frozen"},
              "robust_candidate_ce1": {"critic_epochs": 1, "obs_norm": "frozen"},
              "robust_candidate_sub1": {"subsample": 1, "obs_norm": "frozen"},
              "robust_candidate_obsnorm": {"obs_norm": "running"}, "robust_candidate_obsexpert": {"obs_norm": "frozen_expert"},
              GAIL_FOLDER: {"algos": ("gail",)}}
"""Other settings measured with the same grid, each in its own folder ({folder: the options its
sweep adds to today's defaults}); ``benchmark --candidate FOLDER`` reads one. An option of
``GRID_OPTIONS`` changes the grid instead: ``gail_default`` is the same grid with GAIL for WDAIL,
today's defaults otherwise (``benchmark --algo gail``). ``robust_frozen`` is
the default until 2026-12-21 (``--obs-norm frozen``, the authors' statistics); the candidates were
measured against it, so their options pin it. Today's default, ``frozen_critic_expert``, was
measured as a candidate in ``robust_candidate_criticexpert`` and its runs became ``robust_default``."""
ROLES = {"robust_frozen": "the default until 2026-12-21", GAIL_FOLDER: "GAIL with today's defaults"}
"""What a folder of ``CANDIDATES`` is when it is not a candidate for the default."""


GRID_OPTIONS = ("algos",)
"""Options of ``CANDIDATES`` that change the grid's own fields, not the runs' settings."""
ALGO_FOLDERS = {"wdail": FOLDER, "gail": GAIL_FOLDER}
"""The benchmark of each method with today's defaults (``benchmark --algo``)."""


def benchmark_grid(folder: str = FOLDER) -> dict:
    """The grid of the benchmark in ``folder``: ``BENCHMARK``'s, with the folder's ``GRID_OPTIONS``."""
    options = CANDIDATES.get(folder, {})
    return {**{k: v for k, v in BENCHMARK.items() if k != "command"},
            **{k: v for k, v in options.items() if k in GRID_OPTIONS}}


def setting_options(folder: str) -> dict:
    """The options of a ``CANDIDATES`` folder that change the runs' settings (not ``GRID_OPTIONS``)."""
    return {k: v for k, v in CANDIDATES.get(folder, {}).items() if k not in GRID_OPTIONS}


def role(folder: str) -> str:
    """What the benchmark in ``folder`` is: 'default', 'candidate', or its ``ROLES`` entry."""
    return "default" if folder == FOLDER else ROLES.get(folder, "candidate")


def candidate_config(folder: str) -> dict:
    """The ``ImitationConfig`` fields a candidate's options set (``obs_norm``: ``config.obs_norm_fields``)."""
    options = setting_options(folder)
    if "obs_norm" in options:
        options.update(obs_norm_fields(options.pop("obs_norm")))
    return options


def benchmark_command(folder: str = FOLDER) -> str:
    """The sweep command of the benchmark in ``folder`` (the default's, or a candidate's)."""
    return sweep_command(f"wdail_np/results/{folder}", **benchmark_grid(folder), **setting_options(folder))
DEMO_DIR = os.path.join(RESULTS_DIR, "demo_seeds")  # python -m wdail_np demo --seed S --out .../seed-S


_GRID_FIELDS = ("algo", "env_id", "num_trajs", "seed", "steps", "demos", "reward_shape")
"""The settings a benchmark's grid sets itself; every other one must be the default's."""


def off_default(run_folder: str, folder: str = FOLDER) -> list[str]:
    """The settings of the run in ``run_folder`` that are not today's defaults (for a candidate's
    ``folder``: the defaults with the candidate's options), e.g. ``["critic_epochs 5 (want 1)"]``.
    A benchmark made before a default changed is not a benchmark of the new default, except where
    the change cannot touch the run: ``leave_out_weak`` counts only if the two shares leave out
    different picks of the run (``same_picks_kept``; on the shipped files neither leaves out any)."""
    saved = ImitationConfig.from_record(read_json(os.path.join(run_folder, "config.json"), "config.json")).to_dict()
    want = ImitationConfig(**{k: saved[k] for k in _GRID_FIELDS}, **candidate_config(folder)).to_dict()
    flat = lambda d: {**{k: v for k, v in d.items() if k != "ppo"}, **{f"ppo.{k}": v for k, v in d["ppo"].items()}}
    have, want = flat(saved), flat(want)
    return [f"{k} {have[k]} (want {want[k]})" for k in want if k not in _GRID_FIELDS and have[k] != want[k]
            and not (k == "leave_out_weak" and same_picks_kept(run_folder, have[k], want[k]))]


def same_picks_kept(run_folder: str, ratio: float, other: float) -> bool:
    """Whether ``leave_out_weak`` at ``ratio`` and at ``other`` keep the same picks of the finished
    run in ``run_folder`` (its ``summary.json`` names every pick's return and the random return)."""
    path = os.path.join(run_folder, "summary.json")
    if not os.path.exists(path):
        return False
    s = read_json(path, "summary.json")
    returns, random_return = s.get("picked_returns"), s.get("random_return")
    if not isinstance(returns, list) or not returns:
        return False
    return weak_picks(returns, random_return, ratio) == weak_picks(returns, random_return, other)


def benchmark_runs(root: str = RESULTS_DIR, folder: str = FOLDER, left_out: list | None = None
                   ) -> dict[tuple[str, int], list]:
    """{(env, num_trajs): [Run of each finished seed made from today's shipped data with today's
    defaults (``off_default``)]}. ``left_out`` collects (run folder, why) of the finished runs that
    do not count."""
    out = os.path.join(root, folder)
    b = benchmark_grid(folder)
    left_out = [] if left_out is None else left_out
    cells: dict[tuple[str, int], list] = {}
    for run_folder, _ in grid(b["envs"], b["algos"], b["shapes"], b["num_trajs"], b["seeds"], b["steps"], out):
        run = load_run(run_folder) if is_done(run_folder) else None
        key = (os.path.basename(os.path.dirname(run_folder)), int(run_folder.rsplit("-n", 1)[1].split("-")[0]))
        cells.setdefault(key, [])
        if run is None:
            continue
        why = ([] if on_shipped_data(run) else ["made from another demo file"]) + off_default(run_folder, folder)
        if why:
            left_out.append((run_folder, "; ".join(why)))
        else:
            cells[key].append(run)
    return cells


def benchmark_table(cells: dict, reps: int = 5000, folder: str = FOLDER) -> dict:
    """Per cell and pooled per number of trajectories: ``stats.summarize`` of the final scores
    (and of the best), with the seeds."""
    table = {"tau": TAU, "command": benchmark_command(folder), "cells": [], "pooled": []}
    for (env, n), runs in cells.items():
        if not runs:
            table["cells"].append({"env": env, "num_trajs": n, "seeds": [], "n": 0})
            continue
        finals = [r.final_score for r in runs]
        row = {"env": env, "num_trajs": n, "seeds": [r.seed for r in runs],
               **summarize(finals, tau=TAU, reps=reps), "best": [r.best_score for r in runs]}
        table["cells"].append(row)
    for n in sorted({n for _, n in cells}, reverse=True):
        by_task = {env: [r.final_score for r in runs] for (env, m), runs in cells.items() if m == n and runs}
        if by_task:
            table["pooled"].append({"num_trajs": n, "tasks": sorted(by_task), **summarize(by_task, tau=TAU, reps=reps)})
    return table


def demo_seeds(root: str = DEMO_DIR) -> list[dict]:
    """The recorded ``demo --seed S`` runs: seed, final and best score, env steps, wall time."""
    out = []
    for name in sorted(os.listdir(root)) if os.path.isdir(root) else []:
        p = os.path.join(root, name, "summary.json")
        if os.path.exists(p):
            s = json.load(open(p))
            out.append({"seed": s["seed"], "final": s["final_normalized_score"], "best": s["best_normalized_score"],
                        "env_steps": s["env_steps"], "wall_seconds": s["wall_seconds"],
                        "steps_per_second": s["steps_per_second"]})
    return out


def _fmt(x) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.2f}"


def cell_table(table: dict) -> list[str]:
    """The benchmark's table: a row per cell, then the pooled rows."""
    lines = ["| task | trajectories | seeds | final score per seed | mean | IQM [95 % CI] | seeds ≥ 0.8 | best per seed |",
             "|---|---|---|---|---|---|---|---|"]
    for c in table["cells"]:
        if not c["n"]:
            lines.append(f"| {c['env']} | {c['num_trajs']} | 0 | not run yet | | | | |")
            continue
        lo, hi = c["iqm_ci95"]
        lines.append(f"| {c['env']} | {c['num_trajs']} | {c['n']} | {', '.join(_fmt(s) for s in c['scores'])} | "
                     f"{_fmt(c['mean'])} | **{_fmt(c['iqm'])}** [{_fmt(lo)}, {_fmt(hi)}] | "
                     f"{round(c['share_at_least_0.8'] * c['n'])} of {c['n']} | {', '.join(_fmt(s) for s in c['best'])} |")
    for p in table["pooled"]:
        lo, hi = p["iqm_ci95"]
        lines.append(f"| all ({', '.join(p['tasks'])}) | {p['num_trajs']} | {p['n']} runs | min {_fmt(p['min'])} | "
                     f"{_fmt(p['mean'])} | **{_fmt(p['iqm'])}** [{_fmt(lo)}, {_fmt(hi)}] | "
                     f"{round(p['share_at_least_0.8'] * p['n'])} of {p['n']} | |")
    return lines


def demo_table(demos: list[dict]) -> list[str]:
    """The ``demo --seed S`` runs: a row per seed."""
    return ["| seed | final | best | minutes | env steps/s |", "|---|---|---|---|---|"] + [
        f"| {d['seed']} | {_fmt(d['final'])} | {_fmt(d['best'])} | {d['wall_seconds'] / 60:.1f} | "
        f"{d['steps_per_second']:.0f} |" for d in demos]


def benchmark_markdown(table: dict, demos: list[dict], folder: str = FOLDER) -> str:
    r, options = role(folder), setting_options(folder)
    what = "default settings" if not options else "default settings but " + ", ".join(
        f"--{k.replace('_', '-')} {v}" for k, v in options.items()) + f" ({'a candidate' if r == 'candidate' else r})"
    method = (f"WDAIL, {what} (`exp` shape of the standardized critic output, critic loss `wd`)"
              if algo_of(folder) == "wdail" else f"GAIL, {what} (its discriminator of the critic's size with "
              "the critic's gradient penalty, reward −log(1 − D))")
    k = options.get("subsample")
    pairs = ("every 20th expert pair (Walker2d every pair)" if k is None
             else "every expert pair" if k == 1 else f"every {k}th expert pair")
    title = f"The {r}'s benchmark" if r in ("default", "candidate") else f"The benchmark of {r}"
    lines = [f"# {title}", "",
             f"{method}, 1M env steps, {pairs}; final normalised score of the deterministic "
             f"policy (10 episodes). "
             f"IQM = interquartile mean, CI = 95 % stratified bootstrap (5000 resamples); a seed works at ≥ {TAU}.",
             "", f"Made by `{table['command']}`; read by `python -m wdail_np benchmark{read_flag(folder)}`.",
             "", *cell_table(table)]
    if table.get("left_out"):
        lines += ["", f"Finished runs left out ({len(table['left_out'])}): "
                  + "; ".join(f"`{x['run']}` ({x['why']})" for x in table["left_out"]) + "."]
    if demos:
        lines += ["", "`python -m wdail_np demo --seed S` (600k steps, Hopper-v5, 4 trajectories):", "", *demo_table(demos)]
    return "\n".join(lines) + "\n"


def algo_of(folder: str) -> str:
    """The method the benchmark in ``folder`` runs."""
    return benchmark_grid(folder)["algos"][0]


def read_flag(folder: str) -> str:
    """The option of ``benchmark`` that reads ``folder``: '', ' --algo gail' or ' --candidate FOLDER'."""
    by_folder = {f: a for a, f in ALGO_FOLDERS.items()}
    return "" if folder == FOLDER else f" --algo {by_folder[folder]}" if folder in by_folder else f" --candidate {folder}"


def plot_title(folder: str) -> str:
    """The benchmark figure's name of what ``folder`` measures, e.g. 'WDAIL default', 'GAIL default'."""
    r, name = role(folder), algo_of(folder).upper()
    return (f"{name} default" if folder in ALGO_FOLDERS.values()
            else f"{name} candidate {folder}" if r == "candidate" else f"{name} {folder} ({r})")


def readme_blocks(table: dict) -> dict:
    """The README's blocks this command fills (``report.fill_readme``): the table, the runs done, the demo seeds."""
    done = sum(c["n"] for c in table["cells"])
    return {"benchmark": lambda md: "\n".join(cell_table(table)),
            "benchmark_done": lambda md: f"**{done} of {len(table['cells']) * len(BENCHMARK['seeds'])} runs are done.**",
            "demo_seeds": lambda md: "\n".join(demo_table(table["demo_seeds"]))}


def plot_benchmark(cells: dict, table: dict, out: str, title: str = "WDAIL default") -> str:
    """Final score of every seed (dots) and the cell's IQM with its 95 % interval (bar)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 3.6))
    labels = []
    for i, c in enumerate(table["cells"]):
        labels.append(f"{c['env'].split('-')[0]}\n{c['num_trajs']} traj")
        if not c["n"]:
            continue
        lo, hi = c["iqm_ci95"]
        ax.bar(i, c["iqm"], color="tab:blue", alpha=0.35, width=0.6)
        ax.errorbar(i, c["iqm"], yerr=[[c["iqm"] - lo], [hi - c["iqm"]]], color="tab:blue", capsize=4)
        ax.scatter(np.full(c["n"], i) + np.linspace(-0.15, 0.15, c["n"]), c["scores"], color="k", s=12, zorder=3)
    ax.axhline(TAU, color="tab:red", lw=0.8, ls="--", label=f"every seed ≥ {TAU}")
    ax.axhline(1.0, color="0.5", lw=0.8, ls=":", label="expert")
    ax.set_xticks(range(len(labels)), labels)
    ax.set_ylabel("final normalised score")
    ax.set_title(f"{title}: IQM with 95 % CI (bars), every seed (dots)")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def benchmark_main(root: str = RESULTS_DIR, readme: str | None = None, log=print, candidate: str | None = None,
                   algo: str = "wdail", reevaluate: bool = False, jobs: int = 1) -> int:
    """``python -m wdail_np benchmark``: the tables and the figure from the runs that exist; with
    ``readme``, the README's marked blocks (``readme_blocks``) filled from them. ``candidate``: a
    folder of ``CANDIDATES`` instead of the default's (the README is not filled from it); ``algo``
    'gail': GAIL's benchmark with today's defaults (``ALGO_FOLDERS``)."""
    if algo not in ALGO_FOLDERS:
        raise ValueError(f"benchmark --algo {algo!r}: no benchmark; the methods benchmarked are {sorted(ALGO_FOLDERS)}")
    if algo != "wdail":
        if candidate is not None:
            raise ValueError(f"benchmark --algo {algo} reads {ALGO_FOLDERS[algo]}: leave --candidate out")
        candidate = ALGO_FOLDERS[algo]
    if candidate is not None and candidate not in CANDIDATES:
        raise ValueError(f"benchmark --candidate {candidate!r}: not a candidate; the candidates are {sorted(CANDIDATES)}")
    if candidate is not None and readme:
        raise ValueError(f"benchmark {read_flag(candidate).strip()} does not fill the README (it describes the default): "
                         "leave --readme out")
    folder = candidate or FOLDER
    left_out: list = []
    cells = benchmark_runs(root, folder, left_out)
    out = os.path.join(root, folder)
    if reevaluate:
        reevaluate_runs(out, [r.path for runs in cells.values() for r in runs], jobs=jobs, log=log)
    table = benchmark_table(cells, folder=folder)
    table["left_out"] = [{"run": portable_path(f), "why": why} for f, why in left_out]
    table["demo_seeds"] = demo_seeds(os.path.join(root, "demo_seeds") if candidate is None
                                     else os.path.join(root, folder, "demo_seeds"))
    out = os.path.join(root, folder)
    os.makedirs(out, exist_ok=True)
    write_json(os.path.join(out, "benchmark.json"), table)
    md = benchmark_markdown(table, table["demo_seeds"], folder)
    with open(os.path.join(out, "benchmark.md"), "w") as f:
        f.write(md)
    if any(c["n"] for c in table["cells"]):
        plot_benchmark(cells, table, os.path.join(out, "benchmark.png"), plot_title(folder))
    log(md)
    for f, why in left_out:
        log(f"left out {portable_path(f)}: {why}")
    done = sum(c["n"] for c in table["cells"])
    total = len(cells) * len(benchmark_grid(folder)["seeds"])
    log(f"{done} of {total} runs finished" + ("" if done == total else f"; missing ones: {table['command']}"))
    if readme:
        log(f"filled {readme}: blocks {', '.join(fill_readme(readme, md, readme_blocks(table)))}")
    return 0
