"""The experiments' results: find every run, group the seeds, average them.

Reading is tolerant: a folder with only ``config.json`` is a run that has just started, one without
``summary.json`` is unfinished (its score so far is kept, flagged ``finished=False``), an unreadable
one is skipped and reported. Every figure function works with whatever runs exist (none: panels that
say "no runs yet") and returns ``(fig, table)``, the table being the list of dicts it drew.

``wdail_np.claims`` sets the paper's claims against these tables.

Runs are pooled only when made from the same demonstrations: ``load_runs(..., left_out=[])`` keeps the
runs whose ``config.json`` records the sha256 of the demo file shipped now for their task
(``on_shipped_data``) and hands the others to ``left_out``; the report and the claims read runs that way.

Scores are normalised (random policy 0, expert 1). A run's *final* score is its last evaluation
(10 deterministic episodes at the end of the budget); *best* is its best evaluation. Means and stds
are over seeds, std with ddof=0 (with 2 seeds: half their difference), and only finished runs count.
"""
from __future__ import annotations

import csv
import os
import re
from dataclasses import dataclass, field

import numpy as np

from ..imitation.rewards import PAPER_SHAPES, SHAPES
from ..imitation.config import ALGOS
from ..imitation.wdail import AdversarialImitation
from ..imitation.critic import critic_normalizer
from ..io.files import distinct_paths, read_csv, read_json
from ..rl.policy import load_policy
from .grids import experiment_dir, EXPERIMENTS, RESULTS_DIR, TASKS
from .provenance import recorded_demo_file, shipped_sha256
from .records import config_from_record, LEGACY
from .stats import iqm, stratified_bootstrap_ci

ALGO_ORDER = ALGOS
GROUP_KEYS = ("env", "algo", "reward_shape", "num_trajs", "fixed_horizon", "critic_loss", "reward_input")
POSITIVE_SHAPES = tuple(s for s in PAPER_SHAPES if SHAPES[s].sign == "positive")  # sigmoid, exp, softplus
_NAME = re.compile(r"^(?P<algo>wdail|gail|bc)(?:-(?P<shape>[a-z_]+))?-n(?P<n>\d+)-s(?P<seed>\d+)(?P<fh>-fh)?$")


# ---------------------------------------------------------------------------------------------
# Runs
# ---------------------------------------------------------------------------------------------
@dataclass
class Run:
    """One run folder. ``final_score`` / ``best_score`` are NaN before the first evaluation; for an
    unfinished run they are the scores so far."""

    path: str
    env: str
    algo: str
    reward_shape: str | None  # None for BC; "gail" for GAIL
    num_trajs: int
    seed: int
    fixed_horizon: bool
    critic_loss: str | None   # "wd" or "tanh_wd" for WDAIL, None otherwise
    finished: bool
    env_steps: int            # done so far (0 for BC, which never steps the env to learn)
    steps_planned: int | None
    final_score: float
    best_score: float
    rows: list[dict] = field(default_factory=list, repr=False)
    demos_sha256: str | None = None  # of the demo file the run learned from (None: not recorded)
    reward_input: str | None = None  # "standardized" or "raw" for WDAIL (runs recorded before it: raw)

    @property
    def key(self) -> tuple:
        return tuple(getattr(self, k) for k in GROUP_KEYS)



def curve(rows: list[dict], column: str = "normalized_score") -> tuple[np.ndarray, np.ndarray]:
    """(env_steps, column) at the progress rows where the column is a finite number: a run's
    learning curve (by default its evaluated normalised score), from ``Run.rows`` or from rows
    still in memory."""
    pts = [(r["env_steps"], r[column]) for r in rows
           if isinstance(r.get(column), (int, float)) and np.isfinite(r[column])]
    x, y = (zip(*pts) if pts else ((), ()))
    return np.asarray(x, dtype=float), np.asarray(y, dtype=float)


def _read_record(folder: str, name: str):
    """A run folder's JSON file ``name`` (None when absent); a damaged one is refused naming it."""
    path = os.path.join(folder, name)
    return read_json(path, name) if os.path.lexists(path) else None


def _finite(v) -> float:
    return float(v) if isinstance(v, (int, float)) and v is not None and np.isfinite(v) else float("nan")


def load_run(folder: str) -> Run:
    """Read one run folder: config.json, summary.json (there once the run finished) and progress.csv,
    each optional. A damaged file, a progress row without its env_steps, or a folder that is no run
    at all raises ValueError / OSError in one line naming it (``load_runs`` reports and skips it)."""
    cfg = _read_record(folder, "config.json") or {}
    summ = _read_record(folder, "summary.json")
    prog = os.path.join(folder, "progress.csv")
    rows = read_csv(prog, "progress.csv") if os.path.lexists(prog) else []
    for i, r in enumerate(rows):
        v = r.get("env_steps")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise ValueError(f"progress.csv {prog!r}: row {i + 1} has no env_steps (a column of every progress "
                             "file): the file was edited or is not a progress file")
    m = _NAME.match(os.path.basename(os.path.normpath(folder)))
    if not cfg and not summ and m is None:
        raise ValueError(f"{folder!r}: no config.json or summary.json, and the folder name is not "
                         "<algo>[-<shape>]-n<N>-s<seed>: not a run folder")
    src = {**cfg, **(summ or {})}
    algo = src.get("algo") or m["algo"]
    env = src.get("env") or src.get("env_id") or os.path.basename(os.path.dirname(os.path.normpath(folder)))
    shape = src.get("reward_shape", m["shape"] if m else None) if algo != "bc" else None
    if algo == "gail":
        shape = "gail"
    num_trajs = int(src["num_trajs"] if "num_trajs" in src else m["n"])
    seed = int(src["seed"] if "seed" in src else m["seed"])
    fixed_horizon = bool(src.get("fixed_horizon", bool(m and m["fh"])))
    critic_loss = cfg.get("critic_loss", "wd") if algo == "wdail" else None
    reward_input = cfg.get("reward_input", LEGACY["reward_input"]) if algo == "wdail" else None
    scores = [r["normalized_score"] for r in rows if np.isfinite(_finite(r.get("normalized_score")))]
    if summ is not None:
        final, best = _finite(summ.get("final_normalized_score")), _finite(summ.get("best_normalized_score"))
    else:
        final = float(scores[-1]) if scores else float("nan")
        best = float(max(scores)) if scores else float("nan")
    env_steps = int(rows[-1]["env_steps"]) if rows else 0
    return Run(path=folder, env=env, algo=algo, reward_shape=shape, num_trajs=num_trajs, seed=seed,
               fixed_horizon=fixed_horizon, critic_loss=critic_loss, finished=summ is not None, env_steps=env_steps,
               steps_planned=cfg.get("steps") if algo != "bc" else None, final_score=final, best_score=best, rows=rows,
               demos_sha256=cfg.get("demos_sha256"), reward_input=reward_input)


def on_shipped_data(run: Run) -> bool:
    """Was ``run`` made from the demo file shipped now for its task?"""
    return run.demos_sha256 is not None and run.demos_sha256 == shipped_sha256(run.env)


def observation_views(folder: str) -> tuple:
    """(the observation normaliser the final policy of the run in ``folder`` reads, the one its critic
    read at the end), from ``policy.npz`` and ``config.json``. The critic's is rebuilt as the run built
    it (``imitation.wdail.critic_normalizer``: with ``obs_norm`` 'frozen_critic_expert', the policy's statistics with
    the run's own expert picks merged in), so the demo file must be at hand with the recorded bytes."""
    saved = read_json(os.path.join(folder, "config.json"), "config.json")
    demos = recorded_demo_file(saved.get("demos", ""), saved.get("demos_sha256", ""))
    if demos is None:
        raise FileNotFoundError(f"{folder!r}: the run's demo file {saved.get('demos')!r} is not in the repository "
                                "with the bytes the run recorded, so its critic's view cannot be rebuilt")
    run = AdversarialImitation(config_from_record({**saved, "demos": demos}))  # the same seed: the same picks
    run.close()
    policy, _ = load_policy(os.path.join(folder, "policy.npz"))
    return policy.obs_norm, critic_normalizer(policy, run.demos, run.critic_expert_count)


def left_out_summary(left_out: list[Run]) -> str:
    """One sentence: how many runs were left out as not made from the shipped data, per task, and why."""
    runs = list({os.path.normpath(r.path): r for r in left_out}.values())  # a run read twice counts once
    if not runs:
        return "Every run was made from the demo files shipped now (their sha256 matches)."
    envs = [r.env for r in runs]
    unrecorded = sum(r.demos_sha256 is None for r in runs)
    tasks = ", ".join(f"{e}: {envs.count(e)}" for e in sorted(set(envs), key=_task_index))
    return (f"{len(runs)} run{'s' if len(runs) != 1 else ''} left out of every table, figure and claim "
            f"({tasks}): the sha256 of the demo file they learned from (in their config.json) is not that of the "
            "file shipped now for their task, so they were made from an earlier version of a remade demo file "
            "or from another file" + (f" ({unrecorded} recorded no sha256)" if unrecorded else "") + ".")


def _task_index(env: str) -> tuple:
    return (TASKS.index(env) if env in TASKS else len(TASKS), env)


def find_run_dirs(root: str) -> list[str]:
    """Every folder under ``root`` holding a config.json, progress.csv or summary.json, sorted."""
    found = []
    for d, _, files in os.walk(root):
        if {"config.json", "progress.csv", "summary.json"} & set(files):
            found.append(d)
    return sorted(found)


def load_runs(*roots: str, problems: list | None = None, left_out: list | None = None) -> list[Run]:
    """Every run under the given folders, each once (missing folders give no runs). Folders that cannot be read
    are skipped; pass a list as ``problems`` to receive ``(folder, reason)`` for each. Pass a list as
    ``left_out`` to keep only the runs made from the shipped demo files (``on_shipped_data``): the
    others are appended to it instead of returned."""
    runs = []
    for d in distinct_paths([d for root in roots for d in find_run_dirs(root)])[0]:  # nested roots: once
        try:
            runs.append(load_run(d))
        except (ValueError, KeyError, TypeError, OSError, csv.Error) as e:  # JSONDecodeError is a ValueError
            if problems is not None:
                problems.append((d, f"{type(e).__name__}: {e}"))
    if left_out is not None:
        left_out += [r for r in runs if not on_shipped_data(r)]
        runs = [r for r in runs if on_shipped_data(r)]
    return sort_runs(runs)


def load_experiment(name: str, root: str = RESULTS_DIR, problems: list | None = None,
                    left_out: list | None = None) -> list[Run]:
    """An experiment's runs: its own folder's, and those it borrows from another experiment
    (``problems``, ``left_out``: as for ``load_runs``)."""
    runs = load_runs(experiment_dir(name, root), problems=problems, left_out=left_out)
    for other, criteria in EXPERIMENTS[name]["borrows"].items():  # other: a folder under root
        runs += select(load_runs(os.path.join(root, other), problems=problems, left_out=left_out), **criteria)
    return sort_runs(runs)


def _sort_key(key: tuple) -> tuple:
    env, algo, shape, n, fh, loss, x_input = key
    order = list(TASKS) + [env]
    shapes = list(PAPER_SHAPES) + ["gail", None, shape]
    algos = list(ALGO_ORDER) + [algo]
    return (order.index(env), env, algos.index(algo), shapes.index(shape), n, fh, str(loss), str(x_input))


def sort_runs(runs: list[Run]) -> list[Run]:
    return sorted(runs, key=lambda r: (_sort_key(r.key), r.seed))


def select(runs: list[Run], **criteria) -> list[Run]:
    """The runs whose attributes match: ``select(runs, algo="wdail", env=("Hopper-v5", "Walker2d-v5"))``
    (a tuple, list or set means "any of these")."""
    def ok(r):
        for k, want in criteria.items():
            v = getattr(r, k)
            if isinstance(want, (tuple, list, set, frozenset)):
                if v not in want:
                    return False
            elif v != want:
                return False
        return True
    return [r for r in runs if ok(r)]


def group_runs(runs: list[Run]) -> dict[tuple, list[Run]]:
    """{configuration key (GROUP_KEYS): its runs, one per seed}, in the paper's order."""
    groups: dict[tuple, list[Run]] = {}
    for r in sort_runs(runs):
        groups.setdefault(r.key, []).append(r)
    return groups


def config_label(row, with_env: bool = False, with_trajs: bool = False) -> str:
    """'WDAIL exp', 'WDAIL exp [tanh_wd]', 'GAIL', 'BC', '... fixed horizon' (a Run or a table row)."""
    get = (lambda k: getattr(row, k)) if isinstance(row, Run) else row.get
    algo = get("algo")
    label = algo.upper()
    if algo == "wdail":
        label += f" {get('reward_shape')}"
        if get("critic_loss") not in (None, "wd"):
            label += f" [{get('critic_loss')}]"
        if get("reward_input") == "standardized":
            label += " (standardized D)"
    if get("fixed_horizon"):
        label += ", fixed horizon"
    if with_trajs:
        label += f", {get('num_trajs')} traj"
    if with_env:
        label = f"{get('env')}: {label}"
    return label


def score_text(mean: float, std: float, n: int, iqm_ci: tuple | None = None) -> str:
    """'0.34 ± 0.45 (3 seeds; IQM 0.03 [0.02, 0.98])', or 'not yet measured' without seeds."""
    if n == 0 or not np.isfinite(mean):
        return "not yet measured"
    extra = f"; IQM {iqm_ci[0]:.2f} [{iqm_ci[1]:.2f}, {iqm_ci[2]:.2f}]" if iqm_ci else ""
    return f"{mean:.2f} ± {std:.2f} ({n} seed{'s' if n != 1 else ''}{extra})"


# ---------------------------------------------------------------------------------------------
# Aggregation
# ---------------------------------------------------------------------------------------------
def aggregate(runs: list[Run]) -> list[dict]:
    """One row per configuration: final and best normalised score, mean ± std over its finished
    seeds, their number and the per-seed values. ``n_running`` counts the seeds left out (unfinished,
    or finished without an evaluation) and ``running_steps`` how far the unfinished ones have got."""
    table = []
    for key, group in group_runs(runs).items():
        done = [r for r in group if r.finished and np.isfinite(r.final_score)]
        final = np.array([r.final_score for r in done])
        best = np.array([r.best_score for r in done])
        row = dict(zip(GROUP_KEYS, key))
        row.update(label=config_label(row), n_seeds=len(done), seeds=[r.seed for r in done],
                   final_mean=float(final.mean()) if done else float("nan"),
                   final_std=float(final.std()) if done else float("nan"),
                   best_mean=float(best.mean()) if done else float("nan"),
                   best_std=float(best.std()) if done else float("nan"),
                   final_scores=[float(v) for v in final], best_scores=[float(v) for v in best],
                   n_running=len(group) - len(done),
                   running_steps=[r.env_steps for r in group if not r.finished])
        if done:  # the interquartile mean and its 95 % bootstrap interval, as the benchmark reports them
            row["final_iqm"] = iqm(final)
            row["final_iqm_ci95"] = list(stratified_bootstrap_ci(final, reps=2000))
        row["final"] = score_text(row["final_mean"], row["final_std"], row["n_seeds"],
                                  (row["final_iqm"], *row["final_iqm_ci95"]) if done else None)
        table.append(row)
    return table


def learning_curves(runs: list[Run], column: str = "normalized_score", grid=None) -> list[dict]:
    """Per configuration, ``column`` against env steps on a common grid, mean ± std over seeds.

    The grid is the union of the seeds' evaluation steps (or ``grid``). Each seed is interpolated
    linearly inside the steps it has reached and is missing beyond them (no extrapolation), so
    unfinished seeds count only as far as they got; ``n`` says how many seeds each point averages.
    BC never steps the env: its row has empty arrays and ``flat`` = its mean final score."""
    out = []
    for key, group in group_runs(runs).items():
        row = dict(zip(GROUP_KEYS, key))
        row.update(label=config_label(row), n_seeds=len(group), n_finished=sum(r.finished for r in group),
                   steps=np.zeros(0), mean=np.zeros(0), std=np.zeros(0), n=np.zeros(0, dtype=int), flat=float("nan"))
        curves = [c for c in (curve(r.rows, column) for r in group) if c[0].size]
        if row["algo"] == "bc" or all(np.all(x == 0) for x, _ in curves):
            finals = [r.final_score for r in group if r.finished and np.isfinite(r.final_score)]
            row["flat"] = float(np.mean(finals)) if finals else float("nan")
            out.append(row)
            continue
        g = np.unique(np.concatenate([x for x, _ in curves])) if grid is None else np.asarray(grid, dtype=float)
        ys = np.full((len(curves), g.size), np.nan)
        for i, (x, y) in enumerate(curves):
            inside = (g >= x[0]) & (g <= x[-1])
            ys[i, inside] = np.interp(g[inside], x, y)
        n = np.isfinite(ys).sum(axis=0)
        keep = n > 0
        ys = ys[:, keep]
        row.update(steps=g[keep], mean=np.nanmean(ys, axis=0), std=np.nanstd(ys, axis=0), n=n[keep])
        out.append(row)
    return out


def format_table(rows: list[dict], columns: list[str]) -> str:
    """A fixed-width text table of ``columns`` (floats with 3 decimals)."""
    def fmt(v):
        if isinstance(v, float):
            return "-" if not np.isfinite(v) else f"{v:.3f}"
        if isinstance(v, list):
            return " ".join(fmt(x) for x in v)
        return "-" if v is None else str(v)
    cells = [[fmt(r.get(c)) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths)), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join(lines)
