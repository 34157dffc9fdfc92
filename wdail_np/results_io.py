"""The experiments' results: find every run, group the seeds, average them, draw the paper's figures.

Where the results live (``RESULTS_DIR`` = ``wdail_np/results/``)
----------------------------------------------------------------
``python -m wdail_np sweep ... --out DIR`` writes one folder per run,
``DIR/<env>/<algo>[-<shape>]-n<num_trajs>-s<seed>[-fh]/``, holding ``config.json`` (from the start),
``progress.csv`` (a row per iteration, rewritten as the run goes) and ``summary.json`` (once it has
finished). The folders of issue 6 ("reproduce the paper's experiments"):

    folder                    what                                                     paper
    wdail_exp/                WDAIL, shape exp, the paper's critic loss (``wd``),      (authors' default
                              4 trajectories, seeds 0-2, Hopper/Walker2d/HalfCheetah    setting)
    wdail_exp_tanh/           the same with --critic-loss tanh_wd (the authors' code)
    exp1_reward_shapes/       Experiment 1: the six shapes x 3 tasks x {1, 10} traj.   Fig. 2 and 3
    exp2_algorithms/          Experiment 2: WDAIL (exp), GAIL, BC x {1, 5, 10, 50}     Fig. 4 and 5
    exp3_survival_bias/       Experiment 3: Hopper, linear / log_sigmoid / neg_exp /   beyond the paper
                              exp, with and without --fixed-horizon (no termination)
    exp3_survival_bias_wd/    Exp. 3's first 6 runs, made with the paper's loss ``wd``  (supplementary)
                              before the grids moved to tanh_wd
    bc_every_pair/            Exp. 2's BC with --subsample 1 (every expert pair)      (supplementary)

Which critic loss: the WDAIL runs of Exp. 1-3 use ``--critic-loss tanh_wd``, the loss of the
authors' code, which produced the paper's figures. With the loss as the paper writes it (``wd``)
Hopper learns in 1 of 3 seeds whatever the shape (wdail_exp: 0.98, 0.02, 0.03; the critic's gap
grows until e^D is a sparse reward), so a shape comparison on 2 seeds would measure that failure,
not the shapes. ``wdail_exp`` vs ``wdail_exp_tanh`` keeps the comparison of the two losses.

The paper's figures, counted in the order of ``paper/wdail-paper.tex``: Fig. 1 the reward shapes,
Fig. 2 / Fig. 4 the normalised score against the number of trajectories (Exp. 1 / Exp. 2),
Fig. 3 / Fig. 5 the learning curves. Each figure has one panel per task and a fourth panel for the
legend; the functions below draw the same layout.

``EXPERIMENTS`` holds the exact sweep commands of Exp. 1-3 (run them from the repository root;
each is resumable, so re-running one continues an unfinished grid). ``python -m wdail_np.results_io``
prints them with how far each grid has got. Exp. 2 borrows WDAIL exp at 1 and 10 trajectories from
Exp. 1, and Exp. 3 its terminating exp runs from ``wdail_exp_tanh``, instead of running the same
command twice; ``load_experiment(name)`` returns an experiment's runs, borrowed ones included.

Reading is tolerant: a folder with only ``config.json`` is a run that has just started, one without
``summary.json`` is unfinished (its score so far is kept, flagged ``finished=False``), an unreadable
one is skipped and reported. Every figure function works with whatever runs exist (none: panels that
say "no runs yet") and returns ``(fig, table)``, the table being the list of dicts it drew.

``wdail_np.claims`` sets the paper's claims against these tables.

Scores are normalised (random policy 0, expert 1). A run's *final* score is its last evaluation
(10 deterministic episodes at the end of the budget); *best* is its best evaluation. Means and stds
are over seeds, std with ddof=0 (with 2 seeds: half their difference), and only finished runs count.
"""
from __future__ import annotations

import csv
import json
import os
import re
from dataclasses import dataclass, field

import numpy as np

from .rewards import PAPER_SHAPES, SHAPES
from .runlog import read_csv

RESULTS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")
TASKS = ("Hopper-v5", "Walker2d-v5", "HalfCheetah-v5")
ALGO_ORDER = ("wdail", "gail", "bc")
GROUP_KEYS = ("env", "algo", "reward_shape", "num_trajs", "fixed_horizon", "critic_loss")
POSITIVE_SHAPES = tuple(s for s in PAPER_SHAPES if SHAPES[s].sign == "positive")  # sigmoid, exp, softplus
_NAME = re.compile(r"^(?P<algo>wdail|gail|bc)(?:-(?P<shape>[a-z_]+))?-n(?P<n>\d+)-s(?P<seed>\d+)(?P<fh>-fh)?$")


# ---------------------------------------------------------------------------------------------
# The experiments' grids
# ---------------------------------------------------------------------------------------------
def sweep_command(out: str, envs, algos, shapes, num_trajs, seeds, steps: int = 1_000_000,
                  fixed_horizon: bool = False, jobs: int = 2, critic_loss: str | None = None) -> str:
    """The ``python -m wdail_np sweep`` command line of one grid."""
    from .sweep import command_line
    return command_line(envs, algos, shapes, num_trajs, seeds, steps, jobs, out, fixed_horizon=fixed_horizon,
                        critic_loss=critic_loss)


def _experiment(title, paper, folder, grids, note, borrows=None):
    """``borrows``: {folder under RESULTS_DIR: select() criteria} of runs made by the same command elsewhere."""
    out = f"wdail_np/results/{folder}"
    return {"title": title, "paper": paper, "folder": folder, "grids": grids, "note": note,
            "borrows": borrows or {}, "commands": [sweep_command(out, **g) for g in grids]}


LOSS = "tanh_wd"  # the WDAIL runs of Exp. 1-3 (see the module docstring for why)
EXP3_SHAPES = ("linear", "log_sigmoid", "neg_exp", "exp")


EXPERIMENTS: dict[str, dict] = {
    "exp1_reward_shapes": _experiment(
        "Experiment 1: the six reward shapes", "Fig. 2 (score vs trajectories), Fig. 3 (learning curves)",
        "exp1_reward_shapes",
        [dict(envs=TASKS, algos=("wdail",), shapes=PAPER_SHAPES, num_trajs=(1, 10), seeds=(0, 1), critic_loss=LOSS)],
        "6 shapes x 3 tasks x 2 sizes x 2 seeds = 72 WDAIL runs of 1M steps (the paper: 4 sizes, 4 seeds)."),
    "exp2_algorithms": _experiment(
        "Experiment 2: WDAIL vs GAIL vs BC", "Fig. 4 (score vs trajectories), Fig. 5 (learning curves)",
        "exp2_algorithms",
        [dict(envs=TASKS, algos=("gail", "bc"), shapes=("exp",), num_trajs=(1, 5, 10, 50), seeds=(0, 1)),
         dict(envs=TASKS, algos=("wdail",), shapes=("exp",), num_trajs=(5, 50), seeds=(0, 1), critic_loss=LOSS)],
        "GAIL and BC x 4 sizes x 3 tasks x 2 seeds (48 runs, the 24 BC ones about a minute each) and WDAIL exp at "
        "5 and 50 trajectories (12 runs); WDAIL exp at 1 and 10 trajectories is borrowed from Experiment 1 (the "
        "same command and seed give the same run, so running it twice would only cost 12 x 1M steps). exp is "
        "the authors' default positive shape; should Experiment 1 find another positive shape clearly better, "
        "run it here at all four sizes and change 'borrows'. The random policy is 0 by the definition of the "
        "normalised score: no runs needed. GAIL's discriminator has the critic's size (100-100, as the paper says) "
        "and its gradient penalty (lambda 10, ImitationConfig.gp_lambda), as the GAIL code the authors' code grew "
        "from; without the penalty it saturates in the warm-up and Hopper stays at 0.00-0.04.",
        borrows={"exp1_reward_shapes": {"algo": "wdail", "reward_shape": "exp", "num_trajs": (1, 10),
                                        "critic_loss": LOSS}}),
    "exp3_survival_bias": _experiment(
        "Experiment 3: survival bias (beyond the paper)", "explains Fig. 2 (§3.3; REFERENCE §3)",
        "exp3_survival_bias",
        [dict(envs=("Hopper-v5",), algos=("wdail",), shapes=EXP3_SHAPES[:3], num_trajs=(4,), seeds=(0, 1, 2),
              critic_loss=LOSS),
         dict(envs=("Hopper-v5",), algos=("wdail",), shapes=EXP3_SHAPES, num_trajs=(4,), seeds=(0, 1, 2),
              fixed_horizon=True, critic_loss=LOSS)],
        "Hopper only: 4 shapes x with/without a fixed horizon x 3 seeds = 24 runs, 4 trajectories (the authors' "
        "default); the 3 terminating exp runs are borrowed from wdail_exp_tanh (the same command), so 21 are run "
        "here. Three seeds, not two: the committed Hopper runs (wdail_exp) end anywhere from 0.02 to 0.98. "
        "--fixed-horizon trains with terminate_when_unhealthy=False; evaluation keeps termination.",
        borrows={"wdail_exp_tanh": {"env": "Hopper-v5", "algo": "wdail", "reward_shape": "exp", "num_trajs": 4,
                                    "fixed_horizon": False, "critic_loss": LOSS}}),
}


def experiment_dir(name: str, root: str = RESULTS_DIR) -> str:
    return os.path.join(root, EXPERIMENTS[name]["folder"])


def experiment_status(name: str, root: str = RESULTS_DIR) -> dict:
    """How far an experiment's own grids have got: {"expected", "finished", "running", "missing"}
    (counts of run folders; borrowed runs are counted by the experiment that owns them)."""
    from .sweep import grid, is_done
    out = experiment_dir(name, root)
    folders = [f for g in EXPERIMENTS[name]["grids"] for f, _ in
               grid(g["envs"], g["algos"], g["shapes"], g["num_trajs"], g["seeds"], 1, out,
                    fixed_horizon=g.get("fixed_horizon", False))]
    done = sum(is_done(f) for f in folders)
    started = sum(os.path.isdir(f) and not is_done(f) for f in folders)
    return {"expected": len(folders), "finished": done, "running": started, "missing": len(folders) - done - started}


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

    @property
    def key(self) -> tuple:
        return tuple(getattr(self, k) for k in GROUP_KEYS)

    def curve(self, column: str = "normalized_score") -> tuple[np.ndarray, np.ndarray]:
        """(env_steps, column) at the rows where the column is a finite number."""
        pts = [(r["env_steps"], r[column]) for r in self.rows
               if isinstance(r.get(column), (int, float)) and np.isfinite(r[column])]
        x, y = (zip(*pts) if pts else ((), ()))
        return np.asarray(x, dtype=float), np.asarray(y, dtype=float)


def _read_json(path):
    return json.load(open(path)) if os.path.exists(path) else None


def _finite(v) -> float:
    return float(v) if isinstance(v, (int, float)) and v is not None and np.isfinite(v) else float("nan")


def load_run(folder: str) -> Run:
    """Read one run folder (raises ValueError / OSError when it is not one)."""
    cfg = _read_json(os.path.join(folder, "config.json")) or {}
    summ = _read_json(os.path.join(folder, "summary.json"))
    prog = os.path.join(folder, "progress.csv")
    rows = read_csv(prog) if os.path.exists(prog) else []
    m = _NAME.match(os.path.basename(os.path.normpath(folder)))
    if not cfg and not summ and m is None:
        raise ValueError("no config.json or summary.json, and the folder name is not <algo>[-<shape>]-n<N>-s<seed>")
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
    scores = [r["normalized_score"] for r in rows if np.isfinite(_finite(r.get("normalized_score")))]
    if summ is not None:
        final, best = _finite(summ.get("final_normalized_score")), _finite(summ.get("best_normalized_score"))
    else:
        final = float(scores[-1]) if scores else float("nan")
        best = float(max(scores)) if scores else float("nan")
    env_steps = int(rows[-1]["env_steps"]) if rows and np.isfinite(_finite(rows[-1].get("env_steps"))) else 0
    return Run(path=folder, env=env, algo=algo, reward_shape=shape, num_trajs=num_trajs, seed=seed,
               fixed_horizon=fixed_horizon, critic_loss=critic_loss, finished=summ is not None, env_steps=env_steps,
               steps_planned=cfg.get("steps") if algo != "bc" else None, final_score=final, best_score=best, rows=rows)


def find_run_dirs(root: str) -> list[str]:
    """Every folder under ``root`` holding a config.json, progress.csv or summary.json, sorted."""
    found = []
    for d, _, files in os.walk(root):
        if {"config.json", "progress.csv", "summary.json"} & set(files):
            found.append(d)
    return sorted(found)


def load_runs(*roots: str, problems: list | None = None) -> list[Run]:
    """Every run under the given folders (missing folders give no runs). Folders that cannot be read
    are skipped; pass a list as ``problems`` to receive ``(folder, reason)`` for each."""
    runs = []
    for root in roots:
        for d in find_run_dirs(root):
            try:
                runs.append(load_run(d))
            except (ValueError, KeyError, TypeError, OSError, csv.Error) as e:  # JSONDecodeError is a ValueError
                if problems is not None:
                    problems.append((d, f"{type(e).__name__}: {e}"))
    return sort_runs(runs)


def load_experiment(name: str, root: str = RESULTS_DIR, problems: list | None = None) -> list[Run]:
    """An experiment's runs: its own folder's, and those it borrows from another experiment."""
    runs = load_runs(experiment_dir(name, root), problems=problems)
    for other, criteria in EXPERIMENTS[name]["borrows"].items():  # other: a folder under root
        runs += select(load_runs(os.path.join(root, other), problems=problems), **criteria)
    return sort_runs(runs)


def _sort_key(key: tuple) -> tuple:
    env, algo, shape, n, fh, loss = key
    order = list(TASKS) + [env]
    shapes = list(PAPER_SHAPES) + ["gail", None, shape]
    algos = list(ALGO_ORDER) + [algo]
    return (order.index(env), env, algos.index(algo), shapes.index(shape), n, fh, str(loss))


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
    if get("fixed_horizon"):
        label += ", fixed horizon"
    if with_trajs:
        label += f", {get('num_trajs')} traj"
    if with_env:
        label = f"{get('env')}: {label}"
    return label


def score_text(mean: float, std: float, n: int) -> str:
    """'0.34 ± 0.45 (3 seeds)', or 'not yet measured' without seeds."""
    if n == 0 or not np.isfinite(mean):
        return "not yet measured"
    return f"{mean:.2f} ± {std:.2f} ({n} seed{'s' if n != 1 else ''})"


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
        row["final"] = score_text(row["final_mean"], row["final_std"], row["n_seeds"])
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
        curves = [c for c in (r.curve(column) for r in group) if c[0].size]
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


def main() -> int:
    """``python -m wdail_np.results_io``: the experiments' commands and how far each grid has got."""
    for name, e in EXPERIMENTS.items():
        st = experiment_status(name)
        print(f"# {e['title']} ({e['paper']}) -> wdail_np/results/{e['folder']}: {st['finished']} of "
              f"{st['expected']} runs finished, {st['running']} started, {st['missing']} not started")
        print(f"# {e['note']}")
        for c in e["commands"]:
            print(c)
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
