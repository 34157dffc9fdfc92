"""The default's benchmark: WDAIL with today's defaults on every seed, read with statistics fit
for a claim about every seed.

``python -m wdail_np benchmark`` (trains nothing) reads the runs of ``BENCHMARK``'s grid
(5 seeds x 3 tasks x 1 and 4 trajectories, 1M env steps, default settings; made by
``BENCHMARK["command"]``, resumable) and writes ``wdail_np/results/default_wdail/benchmark.json``,
``benchmark.md`` and ``benchmark.png``: per cell the final score of every seed, the mean, the
interquartile mean with its 95 % stratified-bootstrap interval (``stats``), the share of seeds
≥ 0.8, and the same pooled over the three tasks; the same for every run's final policy scored
over 100 fresh episodes, with its failure rate (``reevaluate``: ``benchmark --reevaluate`` makes
the records, the robustness statement reads them); the env steps and wall time to the first
evaluation ≥ 0.9 (``time_to_expert``; ``time_to_expert.png``); for the default, WDAIL and GAIL side
by side with the paper's claims about them (``comparison``; ``comparison.png``). Also the ``demo``
seeds (each folder's own ``demo_seeds/``; the default's is ``DEMO_DIR``).
"""
from __future__ import annotations

import json
import os

import numpy as np

from ..imitation.config import ImitationConfig
from ..imitation.demos import weak_picks
from ..io.files import distinct_paths, portable_path, read_json, write_json, write_text_atomic
from .comparison import claims_text, compare, comparison_table, plot_comparison
from .grids import RESULTS_DIR, sweep_command, TASKS
from .provenance import check_report_target
from .report import fill_readme, readme_blocks_in
from .reevaluate import current_record, EPISODES, FAIL_BELOW, FRESH_SEED, POLICIES, reevaluate as reevaluate_runs
from .run_files import BEST_POLICY
from .results import load_run, on_shipped_data
from .records import config_from_record
from .stats import summarize
from .sweep import grid, is_done
from .time_to_expert import EXPERT_TAU, plot_time_to_expert, summarize_times, time_table, time_to_expert, TIME_NOTE

TAU = 0.8  # a seed "works" at a final normalised score of at least this
BENCHMARK = dict(envs=TASKS, algos=("wdail",), shapes=("exp",), num_trajs=(4, 1), seeds=(0, 1, 2, 3, 4),
                 steps=1_000_000)
FOLDER = "default_wdail"
BENCHMARK["command"] = sweep_command(f"wdail_np/results/{FOLDER}", **BENCHMARK)
GAIL_FOLDER = "default_gail"  # GAIL on the same grid with today's defaults
ONE_STREAM = {"num_envs": 1}  # every folder but today's two ran one rollout stream of 2048 steps
CANDIDATES = {"robust_default": ONE_STREAM, "gail_default": {"algos": ("gail",), **ONE_STREAM},
              "robust_frozen": {"obs_norm": "frozen", **ONE_STREAM},
              "robust_candidate_ce1": {"critic_epochs": 1, "obs_norm": "frozen", **ONE_STREAM},
              "robust_candidate_sub1": {"subsample": 1, "obs_norm": "frozen", **ONE_STREAM},
              "robust_candidate_obsnorm": {"obs_norm": "running", **ONE_STREAM},
              "robust_candidate_obsexpert": {"obs_norm": "frozen_expert", **ONE_STREAM},
              GAIL_FOLDER: {"algos": ("gail",)}}
"""Other settings measured with the same grid, each in its own folder ({folder: the options its
sweep adds to today's defaults}); ``benchmark --candidate FOLDER`` reads one. An option of
``GRID_OPTIONS`` changes the grid instead: ``default_gail`` is the same grid with GAIL for WDAIL,
today's defaults otherwise (``benchmark --algo gail``). ``robust_frozen`` runs ``--obs-norm frozen``
(the authors' statistics), the setting the candidates are compared with, so their options pin it
(how the default was chosen: ``wdail_np/results/default_history.md``)."""
ROLES = {"robust_default": "the previous default (one rollout stream)", "gail_default": "GAIL with the previous default",
         "robust_frozen": "the default before that", GAIL_FOLDER: "GAIL with today's defaults"}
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
    """The ``ImitationConfig`` fields a candidate's options set (each option is a field of its name)."""
    return setting_options(folder)


def benchmark_command(folder: str = FOLDER) -> str:
    """The sweep command of the benchmark in ``folder`` (the default's, or a candidate's)."""
    return sweep_command(f"wdail_np/results/{folder}", **benchmark_grid(folder), **setting_options(folder))
DEMO_DIR = os.path.join(RESULTS_DIR, FOLDER, "demo_seeds")  # python -m wdail_np demo --seed S --out .../seed-S


_GRID_FIELDS = ("algo", "env_id", "num_trajs", "seed", "steps", "demos", "reward_shape")
"""The settings a benchmark's grid sets itself; every other one must be the default's."""


def off_default(run_folder: str, folder: str = FOLDER) -> list[str]:
    """The settings of the run in ``run_folder`` that are not today's defaults (for a candidate's
    ``folder``: the defaults with the candidate's options), e.g. ``["critic_epochs 5 (want 1)"]``.
    A benchmark made before a default changed is not a benchmark of the new default, except where
    the change cannot touch the run: ``leave_out_weak`` counts only if the two shares leave out
    different picks of the run (``same_picks_kept``; on the shipped files neither leaves out any)."""
    saved = config_from_record(read_json(os.path.join(run_folder, "config.json"), "config.json")).to_dict()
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


def fresh_records(bench_folder: str, runs: list) -> dict[str, dict]:
    """{run folder: {policy file: its current re-evaluation record or None}} (``reevaluate``)."""
    return {r.path: {p: current_record(bench_folder, r.path, p) for p in POLICIES} for r in runs}


def fresh_summary(runs: list, fresh: dict, reps: int = 5000) -> dict:
    """The 100-episode scores of the runs of one cell that have them: per seed the final policy's
    score and failure rate beside the run's own, the best policy's, and ``stats.summarize`` of the
    final policies' scores; ``n`` 0 when none is scored yet."""
    have = [(r, fresh[r.path]) for r in runs if fresh.get(r.path, {}).get("policy.npz")]
    if not have:
        return {"n": 0, "seeds": []}
    best = lambda rec, k: None if rec.get(BEST_POLICY) is None else rec[BEST_POLICY][k]
    return {"seeds": [r.seed for r, _ in have], **summarize([rec["policy.npz"]["normalized_score"] for _, rec in have],
                                                            tau=TAU, reps=reps),
            "own": [r.final_score for r, _ in have], "failure_rates": [rec["policy.npz"]["failure_rate"] for _, rec in have],
            "best_scores": [best(rec, "normalized_score") for _, rec in have],
            "best_failure_rates": [best(rec, "failure_rate") for _, rec in have]}


def benchmark_table(cells: dict, reps: int = 5000, folder: str = FOLDER, fresh: dict | None = None) -> dict:
    """Per cell and pooled per number of trajectories: ``stats.summarize`` of the final scores
    (and of the best), with the seeds; ``time_to_expert`` (``time_to_expert.summarize_times``);
    ``fresh``: the 100-episode scores of the runs that have them (``fresh_summary``; ``fresh`` maps
    run folders to their records, ``fresh_records``)."""
    fresh = fresh or {}
    table = {"tau": TAU, "command": benchmark_command(folder), "cells": [], "pooled": [],
             "expert_tau": EXPERT_TAU, "fresh_episodes": EPISODES, "fresh_first_seed": FRESH_SEED,
             "fail_below": FAIL_BELOW}
    for (env, n), runs in cells.items():
        if not runs:
            table["cells"].append({"env": env, "num_trajs": n, "seeds": [], "n": 0, "fresh": {"n": 0, "seeds": []}})
            continue
        finals = [r.final_score for r in runs]
        row = {"env": env, "num_trajs": n, "seeds": [r.seed for r in runs],
               **summarize(finals, tau=TAU, reps=reps), "best": [r.best_score for r in runs],
               "time_to_expert": summarize_times([time_to_expert(r) for r in runs], reps=reps),
               "fresh": fresh_summary(runs, fresh, reps)}
        table["cells"].append(row)
    for n in sorted({n for _, n in cells}, reverse=True):
        mine = {env: runs for (env, m), runs in cells.items() if m == n and runs}
        if mine:
            by_task = {env: [r.final_score for r in runs] for env, runs in mine.items()}
            row = {"num_trajs": n, "tasks": sorted(by_task), **summarize(by_task, tau=TAU, reps=reps),
                   "time_to_expert": summarize_times({e: [time_to_expert(r) for r in runs] for e, runs in mine.items()},
                                                     reps=reps)}
            scored = {env: [fresh[r.path]["policy.npz"]["normalized_score"] for r in runs
                            if fresh.get(r.path, {}).get("policy.npz")] for env, runs in mine.items()}
            scored = {e: v for e, v in scored.items() if v}
            row["fresh"] = ({"tasks": sorted(scored), **summarize(scored, tau=TAU, reps=reps)} if scored
                            else {"n": 0})
            table["pooled"].append(row)
    return table


def fresh_table(table: dict) -> list[str]:
    """The 100-episode scores: a row per cell (every seed's run's own → 100-episode score with its
    failure rate, the best policy's), then the pooled rows."""
    pct = lambda x: "–" if x is None else f"{100 * x:.0f} %"
    lines = [f"| task | trajectories | seeds scored | final policy per seed: own (10 ep.) → {table['fresh_episodes']} "
             f"episodes (failures) | IQM [95 % CI] | seeds ≥ {TAU} | best policy per seed: {table['fresh_episodes']} "
             "episodes (failures) |", "|---|---|---|---|---|---|---|"]
    for c in table["cells"]:
        f = c["fresh"]
        if not f["n"]:
            lines.append(f"| {c['env']} | {c['num_trajs']} | 0 of {c['n']} | {'not scored yet' if c['n'] else 'not run yet'} | | | |")
            continue
        lo, hi = f["iqm_ci95"]
        lines.append(f"| {c['env']} | {c['num_trajs']} | {f['n']} of {c['n']} | " + ", ".join(
            f"{_fmt(o)} → {_fmt(x)} ({pct(fr)})" for o, x, fr in zip(f["own"], f["scores"], f["failure_rates"]))
            + f" | **{_fmt(f['iqm'])}** [{_fmt(lo)}, {_fmt(hi)}] | {round(f[f'share_at_least_{TAU:g}'] * f['n'])} of "
            f"{f['n']} | " + ", ".join(f"{_fmt(x)} ({pct(fr)})" for x, fr in zip(f["best_scores"], f["best_failure_rates"]))
            + " |")
    for p in table["pooled"]:
        f = p["fresh"]
        if not f["n"]:
            continue
        lo, hi = f["iqm_ci95"]
        lines.append(f"| all ({', '.join(f['tasks'])}) | {p['num_trajs']} | {f['n']} runs | min {_fmt(f['min'])} | "
                     f"**{_fmt(f['iqm'])}** [{_fmt(lo)}, {_fmt(hi)}] | {round(f[f'share_at_least_{TAU:g}'] * f['n'])} "
                     f"of {f['n']} | |")
    return lines


def robustness_text(table: dict, flag: str = "") -> str:
    """The robustness statement, on the 100-episode score: how many seeds are ≥ ``TAU``, which are
    not, the failure rates, and how many runs are not scored yet (their own score stands in)."""
    scored = [(c, s, x, fr) for c in table["cells"] for s, x, fr in
              zip(c["fresh"]["seeds"], c["fresh"].get("scores", []), c["fresh"].get("failure_rates", []))]
    runs = sum(c["n"] for c in table["cells"])
    if not scored:
        return (f"No run is re-scored over {table['fresh_episodes']} episodes yet "
                f"(`python -m wdail_np benchmark{flag} --reevaluate`): the robustness of the "
                "table above rests on the runs' own 10 episodes.")
    below = [f"{c['env']} {c['num_trajs']} traj seed {s} ({_fmt(x)})" for c, s, x, _ in scored if x < TAU]
    failing = [(fr, f"{c['env']} {c['num_trajs']} traj seed {s}") for c, s, _, fr in scored if fr > 0]
    text = (f"Robustness, on the {table['fresh_episodes']}-episode score: {len(scored) - len(below)} of "
            f"{len(scored)} re-scored runs have a final policy scoring ≥ {TAU}"
            + (f"; below {TAU}: {'; '.join(below)}." if below else " (every one).")
            + f" Failure rate (episodes below {table['fail_below']} normalised): "
            + ("0 in every run." if not failing else
               f"above 0 in {len(failing)} run(s), at most {100 * max(failing)[0]:.0f} % ({max(failing)[1]})."))
    if len(scored) < runs:
        text += f" {runs - len(scored)} of the {runs} runs are not re-scored yet."
    return text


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
    lines += ["", "## On fresh episodes", "",
              f"Every final policy (`policy.npz`) and best policy (`policy_best.npz`) scored again over "
              f"{table['fresh_episodes']} episodes, episode k on an env seeded {table['fresh_first_seed']} + k "
              "(seeds no run trained or evaluated on; the best policy was picked on the run's own evaluation episodes), "
              f"by `python -m wdail_np benchmark{read_flag(folder)} --reevaluate`. Failures: the share of episodes "
              f"whose normalised return is below {table['fail_below']} (half the expert's). IQM and seeds ≥ {TAU}: "
              f"of the final policies' {table['fresh_episodes']}-episode scores.", "", *fresh_table(table), "",
              robustness_text(table, read_flag(folder)), "", "## Time to expert", "", TIME_NOTE + " Figure: `time_to_expert.png`.",
              "", *time_table(table)]
    if folder == GAIL_FOLDER:
        lines += ["", f"WDAIL and GAIL side by side, with the paper's claims about them: `wdail_np/results/{FOLDER}/benchmark.md` "
                  "(`python -m wdail_np benchmark`)."]
    if table.get("comparison"):
        comp = table["comparison"]
        lines += ["", "## WDAIL and GAIL side by side", "",
                  f"Both with today's defaults on this grid (WDAIL {comp['wdail_runs']} of {comp['runs_per_method']} runs, "
                  f"GAIL {comp['gail_runs']} of {comp['runs_per_method']}: `python -m wdail_np benchmark --algo gail`). "
                  "The final score is the 100-episode score where every run of both methods in the cell has one, else "
                  "the runs' own 10-episode score for both (column score); WDAIL − GAIL is the difference of the IQMs "
                  "with its 95 % stratified-bootstrap interval (each method's seeds resampled within its task), "
                  "'WDAIL higher' or 'GAIL higher' when the interval excludes 0. Figure: `comparison.png`.", "",
                  *comparison_table(comp), "", claims_text(comp, table, table["gail_table"])]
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


README_BLOCK_NAMES = ("benchmark", "benchmark_done", "demo_seeds")
"""The marked blocks ``readme_blocks`` fills, in its order."""


def readme_blocks(table: dict) -> dict:
    """The marked blocks this command fills (``report.fill_readme``): the table (README.md's headline and
    the results book's), the runs done and the demo seeds (the results book's)."""
    done = sum(c["n"] for c in table["cells"])
    blocks = {"benchmark": lambda md: "\n".join(cell_table(table)),
              "benchmark_done": lambda md: f"**{done} of {len(table['cells']) * len(BENCHMARK['seeds'])} runs are done.**",
              "demo_seeds": lambda md: "\n".join(demo_table(table["demo_seeds"]))}
    assert tuple(blocks) == README_BLOCK_NAMES
    return blocks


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
                   algo: str = "wdail", reevaluate: bool = False, jobs: int = 1, reps: int = 5000) -> int:
    """``python -m wdail_np benchmark``: the tables and the figure from the runs that exist; with
    ``readme``, the README's marked blocks (``readme_blocks``) filled from them. ``candidate``: a
    folder of ``CANDIDATES`` instead of the default's (the README is not filled from it); ``algo``
    'gail': GAIL's benchmark with today's defaults (``ALGO_FOLDERS``). ``reevaluate``: first score the
    counted runs' policies on fresh episodes (``reevaluate``, ``jobs`` at a time; the tables read
    whatever records exist either way). The default's benchmark also sets GAIL's beside it
    (``comparison``: a section of its ``benchmark.md``, ``comparison.png``). ``reps``: bootstrap resamples."""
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
    readmes, repeated = distinct_paths([readme] if isinstance(readme, str) else list(readme or []))
    for again, first in repeated:
        log(f"note: --readme {again!r} is {first!r} again: filled once")
    for path, flag in ((os.path.join(root, folder), None), *((r, "--readme") for r in readmes)):
        check_report_target(path, "benchmark", flag)
    for r in readmes:  # before anything is read or written
        readme_blocks_in(r, README_BLOCK_NAMES)
    left_out: list = []
    cells = benchmark_runs(root, folder, left_out)
    out = os.path.join(root, folder)
    runs = [r for rs in cells.values() for r in rs]
    if reevaluate:
        reevaluate_runs(out, [r.path for r in runs], jobs=jobs, log=log)
    fresh = fresh_records(out, runs)
    table = benchmark_table(cells, reps, folder=folder, fresh=fresh)
    table["left_out"] = [{"run": portable_path(f), "why": why} for f, why in left_out]
    table["demo_seeds"] = demo_seeds(os.path.join(root, folder, "demo_seeds"))
    if folder == FOLDER:  # the default's benchmark sets GAIL's beside it
        gail_cells = benchmark_runs(root, GAIL_FOLDER)
        gail_out = os.path.join(root, GAIL_FOLDER)
        gail_fresh = fresh_records(gail_out, [r for rs in gail_cells.values() for r in rs])
        table["gail_table"] = benchmark_table(gail_cells, reps, folder=GAIL_FOLDER, fresh=gail_fresh)
        table["comparison"] = compare(cells, fresh, gail_cells, gail_fresh,
                                      len(gail_cells) * len(benchmark_grid(GAIL_FOLDER)["seeds"]), reps)
    os.makedirs(out, exist_ok=True)
    md = benchmark_markdown(table, table["demo_seeds"], folder)
    saved = {k: v for k, v in table.items() if k != "gail_table"}
    write_json(os.path.join(out, "benchmark.json"), saved)
    write_text_atomic(os.path.join(out, "benchmark.md"), md)
    if any(c["n"] for c in table["cells"]):
        plot_benchmark(cells, table, os.path.join(out, "benchmark.png"), plot_title(folder))
        plot_time_to_expert(table, os.path.join(out, "time_to_expert.png"), plot_title(folder))
    if table.get("comparison") and any("score" in r for r in table["comparison"]["cells"]):
        plot_comparison(table["comparison"], table, table["gail_table"], os.path.join(out, "comparison.png"))
    log(md)
    for f, why in left_out:
        log(f"left out {portable_path(f)}: {why}")
    done = sum(c["n"] for c in table["cells"])
    total = len(cells) * len(benchmark_grid(folder)["seeds"])
    log(f"{done} of {total} runs finished" + ("" if done == total else f"; missing ones: {table['command']}"))
    for r in readmes:
        log(f"filled {r}: blocks {', '.join(fill_readme(r, md, readme_blocks(table)))}")
    return 0
