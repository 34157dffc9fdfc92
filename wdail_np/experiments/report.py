"""``python -m wdail_np report``: the experiments' figures and the claims table, from the committed runs.

Reads every run folder under ``wdail_np/results/`` (trains nothing) and writes

- into ``--figures`` (default ``wdail_np/results/figures``), in the paper's layout (one panel per task,
  the legend in a fourth): ``fig2_exp1_shapes.png`` (Exp. 1, score vs trajectories), ``exp1_shape_bars.png``
  (the six shapes side by side), ``fig3_exp1_curves.png`` (Exp. 1 learning curves with seed bands),
  ``fig4_exp2.png`` and ``fig5_exp2_curves.png`` (Exp. 2), ``exp3_survival_bias.png`` and
  ``exp3_episode_length.png`` (Exp. 3: final scores, and the training episode length that shows the
  survival term at work), ``wdail_exp_n{1,4}_{task}.png`` (WDAIL on the raw D with each critic loss:
  ``wdail_exp/`` and ``wdail_exp_tanh/``), and ``exp3_horizons.png`` once ``python -m wdail_np horizons``
  has scored Exp. 3's policies with and without termination;
- ``--claims`` (default ``wdail_np/results/claims.md``): how far each grid has got, and each of the
  paper's claims (``claims.CLAIMS``) with its verdict and every cell's numbers, read twice: on the runs
  with the authors' critic loss (``tanh_wd``: the three grids and ``wdail_exp_tanh``), and on the runs with
  the paper's loss without tanh (``wd``: ``wdail_exp`` and ``exp3_survival_bias_wd``). GAIL and BC runs
  (no critic loss) count in both; then, apart from the claims, the raw-D table of ``wdail_exp/`` and
  ``wdail_exp_tanh/``.

Only runs made from the demo files shipped now are read (``results.load_runs(..., left_out=...)``: a
run's ``config.json`` records its demo file's sha256); claims.md says how many were left out, per task.

and, with ``--readme wdail_np/results/README.md`` (the results book, ``RESULTS_BOOK``), copies
claims.md's tables into that file's marked blocks (``<!-- name:start -->`` … ``<!-- name:end -->``;
``README_BLOCKS`` lists them), leaving the prose around them to be written by hand. From an
installed package (no clone around it) nothing is written into the package's folder
(``provenance.check_report_target``).
"""
from __future__ import annotations

import os
import re

from ..io.files import check_file, distinct_paths, write_text_atomic
from . import claims as C, figures as F, grids as G, horizons as H, results as R
from .plotting import plot_runs
from .provenance import check_report_target

FIGURES = os.path.join(G.RESULTS_DIR, "figures")
BC_EVERY_PAIR = "bc_every_pair"  # supplementary: Exp. 2's BC on every expert pair (--subsample 1)
# before the default: WDAIL exp on the raw D with each critic loss, 1 and 4 trajectories, seeds 0-2, every task
RAW_D = {"tanh_wd": "wdail_exp_tanh", "wd": "wdail_exp"}  # critic loss -> folder, in the table's order
RAW_D_TRAJS = (4, 1)
CLAIMS_MD = os.path.join(G.RESULTS_DIR, "claims.md")
RESULTS_BOOK = os.path.join(G.RESULTS_DIR, "README.md")  # the results documentation, with its marked blocks


_SHORT = ((r"-v5", ""), (r"WDAIL ", ""), (r" \[(tanh_wd|wd)\]", ""),
          (r" ± [\d.]+ \(\d+ seeds?(; IQM [-\d.]+ \[[-\d.]+, [-\d.]+\])?\)", ""),
          (r" of (\d+) seeds reach ([\d.]+) within 1M steps.*", r"/\1 seeds reach \2"),
          (r"trained and evaluated with termination ([-\d.]+), with a fixed horizon ([-\d.]+) \(.*\)",
           r"\1 with termination, \2 without"))


def brief(cells: list[tuple[str, bool]], show: int = 4) -> str:
    """A few cells in short form for a table: the disagreeing ones first (✗), then agreeing (✓)."""
    ordered = [c for c in cells if not c[1]] + [c for c in cells if c[1]]
    out = []
    for text, ok in ordered[:show]:
        for pat, rep in _SHORT:
            text = re.sub(pat, rep, text)
        out.append(f"{'✓' if ok else '✗'} {text}")
    more = len(ordered) - show
    return "; ".join(out) + (f"; … {more} more" if more > 0 else "") if out else "—"


def all_runs(root: str | None = None, left_out: list | None = None) -> tuple[list, list]:
    """(the authors'-loss runs, the paper's-loss runs): every finished or unfinished run under RESULTS_DIR
    made from the shipped demo files, each configuration and seed once, split by critic loss (GAIL and BC
    in both). The runs made from other demo files go to ``left_out`` when it is a list."""
    root = root or G.RESULTS_DIR
    left_out = [] if left_out is None else left_out
    folders = [G.experiment_dir(n, root) for n in G.EXPERIMENTS] + [os.path.join(root, d) for d in
                                                             ("wdail_exp", "wdail_exp_tanh", "exp3_survival_bias_wd")]
    runs, seen = [], set()
    # the same configuration and seed in two folders is one run (the same command gives the same run: e.g. the
    # paper's-loss exp s0 of exp3_survival_bias_wd is wdail_exp's): count it once, a finished copy first
    for r in sorted(R.load_runs(*folders, left_out=left_out), key=lambda r: not r.finished):
        if (r.key, r.seed) not in seen:
            seen.add((r.key, r.seed))
            runs.append(r)
    runs = R.sort_runs(runs)
    authors = [r for r in runs if r.critic_loss in (None, G.LOSS)]
    paper = [r for r in runs if r.critic_loss in (None, "wd")]
    return authors, paper


def draw_figures(out: str = FIGURES, root: str | None = None) -> list[str]:
    """The experiments' figures (see the module docstring); returns the files written."""
    root = root or G.RESULTS_DIR
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    left: list = []  # runs made from another demo file than the shipped one: not drawn
    e1, e2, e3 = (R.load_experiment(n, root, left_out=left)
                  for n in ("exp1_reward_shapes", "exp2_algorithms", "exp3_survival_bias"))
    e3_wd = R.load_runs(os.path.join(root, "exp3_survival_bias_wd"), left_out=left)
    os.makedirs(out, exist_ok=True)
    jobs = [
        ("fig2_exp1_shapes.png", F.plot_score_vs_trajs, e1, {}, "Experiment 1 (paper Fig. 2): WDAIL, six reward shapes"),
        ("exp1_shape_bars.png", F.plot_shape_bars, e1, {}, "Experiment 1: the six shapes side by side"),
        ("fig3_exp1_curves.png", F.plot_learning_curves, e1, {}, "Experiment 1 (paper Fig. 3): learning curves"),
        ("fig4_exp2.png", F.plot_score_vs_trajs, e2, {}, "Experiment 2 (paper Fig. 4): WDAIL vs GAIL vs BC"),
        ("fig5_exp2_curves.png", F.plot_learning_curves, e2, {}, "Experiment 2 (paper Fig. 5): learning curves "
                                                               "(BC dotted: no env steps)"),
        ("exp3_survival_bias.png", F.plot_shape_bars, e3 + e3_wd, {"envs": ("Hopper-v5",), "shapes": G.EXP3_SHAPES},
         "Experiment 3: Hopper, with and without termination"),
        ("exp3_episode_length.png", F.plot_learning_curves, e3,
         {"envs": ("Hopper-v5",), "column": "train_episode_length", "ylabel": "training episode length"},
         "Experiment 3: training episode length"),
    ]
    written = []
    for name, fn, runs, kw, title in jobs:
        path = os.path.join(out, name)
        fig, _ = fn(runs, title=title, out=path, **kw)
        plt.close(fig)
        written.append(path)
    written += draw_raw_d_figures(out, root)
    rows = H.table(root)
    if rows:  # written by python -m wdail_np horizons
        path = os.path.join(out, "exp3_horizons.png")
        plt.close(H.plot_horizons(rows, out=path))
        written.append(path)
    return written


def raw_d_runs(root: str | None = None, left_out: list | None = None) -> list:
    """The runs of ``wdail_exp/`` (the paper's loss) and ``wdail_exp_tanh/`` (the authors' tanh) made from the
    shipped demo files; the others go to ``left_out`` when it is a list."""
    root = root or G.RESULTS_DIR
    return R.load_runs(*(os.path.join(root, d) for d in RAW_D.values()), left_out=left_out)


def draw_raw_d_figures(out: str = FIGURES, root: str | None = None) -> list[str]:
    """``wdail_exp_n{1,4}_{task}.png``: both critic losses' learning curves, from the shipped-file runs only
    (``plotting.plot_runs``, as ``python -m wdail_np plot`` draws them); a task and count without such a run
    gets no figure."""
    runs, written = raw_d_runs(root, []), []
    for n in RAW_D_TRAJS:
        for env in G.TASKS:
            dirs = [r.path for r in runs if r.env == env and r.num_trajs == n]
            if dirs:
                path = os.path.join(out, f"wdail_exp_n{n}_{env}.png")
                plot_runs(dirs, path, title=f"{env}: WDAIL exp on the raw D, {n} trajector{'ies' if n > 1 else 'y'}")
                written.append(path)
    return written


def raw_d_markdown(root: str | None = None) -> list[str]:
    """The raw-D table: per critic loss, trajectories and task, the final score of each finished seed, their
    mean ± std and the mean best score; a cell whose runs were all made from an earlier demo file says so."""
    left: list = []
    rows = {(r["critic_loss"], r["num_trajs"], r["env"]): r for r in R.aggregate(raw_d_runs(root, left))}
    lines = ["| critic loss | trajectories | task | seeds | final score per seed | final mean ± std | best (mean) |",
             "|---|---|---|---|---|---|---|"]
    for loss in RAW_D:
        for n in RAW_D_TRAJS:
            for env in G.TASKS:
                r = rows.get((loss, n, env))
                stale = sum(x.critic_loss == loss and x.num_trajs == n and x.env == env for x in left)
                again = f"{stale} made from an earlier demo file, to run again" if stale else ""
                if r is None or r["n_seeds"] == 0:
                    lines.append(f"| `{loss}` | {n} | {env} | 0 | {again or 'not run'} | – | – |")
                    continue
                lines.append(f"| `{loss}` | {n} | {env} | {r['n_seeds']} | "
                             + ", ".join(f"{v:.2f}" for v in r["final_scores"]) + (f" ({again})" if again else "")
                             + f" | **{r['final_mean']:.2f}** ± {r['final_std']:.2f} | {r['best_mean']:.2f} |")
    return lines


def horizons_markdown(root: str | None = None) -> list[str]:
    """Experiment 3's policies scored with and without termination (``horizons.csv``), as Markdown."""
    rows = H.table(root)
    if not rows:
        return ["Not evaluated yet: run `python -m wdail_np horizons` once Experiment 3 has finished runs."]
    rand = [r for r in rows if r["algo"] == "random"]
    ex = [r for r in rows if r["algo"] == "expert"]
    lines = ["Each finished run's final policy, deterministic, 10 episodes on the training evaluation's seed "
             "(`python -m wdail_np horizons`, `wdail_np/results/exp3_survival_bias/horizons.csv`). "
             "*terminating*: the registered task, as `train` evaluates; *fixed horizon*: 1000 steps without "
             "termination, normalised with the random policy's fixed-horizon return"
             + (f" ({rand[0]['return_fh']:.0f}; terminating {rand[0]['return_term']:.0f})" if rand else "")
             + "; *healthy*: the share of those 1000 steps inside Hopper's healthy range (the expert: all); "
             "*first fall*: the mean step at which the registered task would have ended the episode; *speed*, "
             "*torso angle*: means over the fixed-horizon steps (the healthy range needs |angle| < 0.2)"
             + (f"; the expert's demonstrations: speed {ex[0]['speed']:.2f}, torso angle {ex[0]['torso_angle']:.3f}"
                if ex else "") + ".", "",
             "| critic loss | shape | trained | seeds | score, terminating | score, fixed horizon | healthy | first fall "
             "| speed | torso angle |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in H.summarize(rows):
        per = lambda k, f="{:.2f}": ", ".join(f.format(v) for v in r[k + "_seeds"])
        lines.append(f"| `{r['critic_loss']}` | {r['reward_shape']} | "
                     f"{'fixed horizon' if r['trained_fixed_horizon'] else 'terminating'} | {r['n_seeds']} | "
                     f"{r['score_term']:.2f} ({per('score_term')}) | {r['score_fh']:.2f} ({per('score_fh')}) | "
                     f"{100 * r['healthy_fraction']:.0f} % | {r['first_unhealthy']:.0f} | {r['speed']:.2f} | "
                     f"{r['torso_angle']:.3f} |")
    return lines


def _status_lines(status: dict[str, dict]) -> list[str]:
    lines = ["| experiment | folder | runs finished | to run again (demo file remade) | commands |",
             "|---|---|---|---|---|"]
    for name, e in G.EXPERIMENTS.items():
        st = status[name]
        borrowed = ", ".join(f"`{k}`" for k in e["borrows"])
        lines.append(f"| {e['title']} | `wdail_np/results/{e['folder']}` | {st['finished']} of {st['expected']}"
                     + (f" (+ runs borrowed from {borrowed})" if borrowed else "") + f" | {st.get('stale', 0)} | "
                     + "<br>".join(f"`{c}`" for c in e["commands"]) + " |")
    return lines


def score_table_markdown(runs: list, envs=G.TASKS) -> list[str]:
    """Rows = configurations (label, trajectories), columns = tasks: mean final score over the finished
    seeds with the seeds in brackets; '…' where a cell has no finished seed yet."""
    table = [r for r in R.aggregate(runs) if r["n_seeds"] > 0]
    rows: dict[tuple, dict] = {}
    for r in table:
        rows.setdefault((r["label"], r["num_trajs"]), {})[r["env"]] = r
    lines = ["| configuration | trajectories | " + " | ".join(envs) + " |", "|---|---|" + "---|" * len(envs)]
    for (label, n), by_env in rows.items():
        cells = [(f"**{c['final_mean']:.2f}** ({', '.join(f'{v:.2f}' for v in c['final_scores'])})" if c else "…")
                 for c in (by_env.get(e) for e in envs)]
        lines.append(f"| {label} | {n} | " + " | ".join(cells) + " |")
    return lines


def claims_markdown(root: str | None = None) -> str:
    """The claims file: grid progress, a summary table (both losses), then every cell of every claim."""
    root = root or G.RESULTS_DIR
    left: list = []
    authors, paper = all_runs(root, left)
    every_pair = os.path.join(root, BC_EVERY_PAIR)
    every_pair_runs = R.load_runs(every_pair, left_out=left) if os.path.isdir(every_pair) else None
    hz = H.table(root)
    status = {n: G.experiment_status(n, root) for n in G.EXPERIMENTS}
    done = [n for n in G.EXPERIMENTS if G.experiment_complete(n, root, status)]
    ca = C.check_claims(authors, [r for r in hz if r["critic_loss"] == G.LOSS], complete_experiments=done)
    cp = C.check_claims(paper, [r for r in hz if r["critic_loss"] == "wd"])  # no grid of its own: "so far"
    lines = ["# The paper's claims against our runs", "",
             "Written by `python -m wdail_np report` from the run folders under `wdail_np/results/` "
             "(nothing typed in). Scores are normalised (random policy 0, expert 1); a cell is one "
             "configuration, its number the mean final score over its finished seeds. Rules and thresholds: "
             f"`wdail_np/experiments/claims.py` (GOOD = {C.GOOD}, POOR = {C.POOR}, SAME = {C.SAME}, LIFT = {C.LIFT}; "
             "an ordering is read by the 95 % bootstrap interval of its difference).", "",
             "## The grids", "", *_status_lines(status), "", R.left_out_summary(left), "",
             "## Summary", "",
             "`tanh_wd`: the authors' critic loss, used by the three grids (and `wdail_exp_tanh`). `wd`: the "
             "paper's Eq. 11 (means for its sums), measured only by `wdail_exp` (exp, 1 and 4 trajectories) and "
             "`exp3_survival_bias_wd` (6 runs). GAIL and BC count under both.", "",
             "| | claim | paper | verdict, `tanh_wd` runs | measured (mean final score per cell; ✗ disagrees) "
             "| verdict, `wd` runs |", "|---|---|---|---|---|---|"]
    for a, p in zip(ca, cp):
        lines.append(f"| {a['id']} | {a['claim']} | {a['source']} | {a['verdict']} | "
                     f"{brief(a['cells'])} | {p['verdict'] if p['cells'] else 'not measured'} |")
    lines += ["", "## Experiment 1: final scores", "",
              "Mean final normalised score over the finished seeds (the seeds in brackets); `…`: none finished yet.", "",
              *score_table_markdown(R.load_experiment("exp1_reward_shapes", root, left_out=[]))]
    lines += ["", "## Experiment 2: final scores", "",
              "Mean final normalised score over the finished seeds (the seeds in brackets); `…`: none finished yet. "
              "The random policy is 0 by definition.", "",
              *score_table_markdown(R.load_experiment("exp2_algorithms", root, left_out=[]))]
    if every_pair_runs is not None:
        lines += ["", "## Supplementary: BC on every expert pair", "",
                  f"`{BC_EVERY_PAIR}/`: BC as in Experiment 2 but with `--subsample 1` (all 1000 pairs of each "
                  "trajectory instead of every 20th); not part of any claim.", "",
                  *score_table_markdown(every_pair_runs)]
    lines += ["", "## Experiment 3 evaluated with and without termination", "", *horizons_markdown(root)]
    lines += ["", "## Before the default: the raw D", "",
              "WDAIL `exp` on the raw critic output, 1M env steps, the authors' settings, every 20th expert pair, "
              "seeds 0–2: `wd` (the paper's Eq. 11, `wdail_np/results/wdail_exp/`) and `tanh_wd` (the authors' "
              "tanh, `wdail_np/results/wdail_exp_tanh/`); final = at 1M steps, best = best of the evaluations "
              "every 50k steps. Only runs made from the shipped demo files; not part of any claim.", "",
              *raw_d_markdown(root)]
    for title, table in (("`tanh_wd` runs", ca), ("`wd` runs", cp)):
        lines += ["", f"## Every cell, {title}", ""]
        for c in table:
            lines += [f"**{c['id']}** {c['claim']} — rule: {c['rule']}. Verdict: {c['verdict']}.", ""]
            lines += [f"- {'agrees' if ok else 'disagrees'}: {text}" for text, ok in c["cells"]] or ["- no finished run"]
            lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def _section(md: str, title: str) -> str:
    m = re.search(r"^## " + re.escape(title) + r"\n(.*?)(?=^## |\Z)", md, flags=re.M | re.S)
    if m is None:
        raise ValueError(f"the claims file has no section '## {title}'")
    return m.group(1).strip()


def _table_lines(text: str) -> str:
    return "\n".join(line for line in text.splitlines() if line.startswith("|"))


# README block name -> its text, made from the claims file
README_BLOCKS = {
    "status": lambda md: ("Progress of the grids (runs finished; borrowed runs are counted where they live):\n\n"
                          + _section(md, "The grids") + "\n\nThe paper's claims against the finished runs (cells, "
                          "rules and thresholds: `wdail_np/results/claims.md`):\n\n" + _section(md, "Summary")),
    "exp1": lambda md: _table_lines(_section(md, "Experiment 1: final scores")),
    "exp2": lambda md: _table_lines(_section(md, "Experiment 2: final scores")),
    "bc_every_pair": lambda md: _table_lines(_section(md, "Supplementary: BC on every expert pair")),
    "horizons": lambda md: _table_lines(_section(md, "Experiment 3 evaluated with and without termination")),
    "raw_d": lambda md: _table_lines(_section(md, "Before the default: the raw D")),
}


def fill_readme(readme: str, md: str, blocks: dict | None = None) -> list[str]:
    """Replace the text between ``<!-- name:start -->`` and ``<!-- name:end -->`` in ``readme`` with
    ``blocks[name](md)`` (default ``README_BLOCKS``) for every block the file has; returns the names
    filled. A file with none of the blocks, or a block opened and not closed, is an error and the
    file is left as it was."""
    blocks = README_BLOCKS if blocks is None else blocks
    text, filled = readme_blocks_in(readme, blocks)
    for name in filled:
        start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
        block = blocks[name](md)
        text = re.sub(re.escape(start) + ".*?" + re.escape(end), lambda m: f"{start}\n{block}\n{end}", text,
                      flags=re.S)
    write_text_atomic(readme, text)
    return filled


def readme_blocks_in(readme: str, names) -> tuple[str, list[str]]:
    """(the text of ``readme``, the names of ``names`` it marks as blocks); a file with none of them,
    a block opened and not closed, or a file that is not UTF-8 text is refused in one line. Commands
    call it before any work, so a bad ``--readme`` stops them before anything is written."""
    try:
        with open(check_file(readme, "--readme file"), encoding="utf-8") as f:
            text = f.read()
    except UnicodeDecodeError:
        raise ValueError(f"--readme {readme!r} is not UTF-8 text: name a Markdown file") from None
    found = []
    for name in names:
        start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
        if (start in text) != (end in text) or text.find(start) > text.find(end):
            raise ValueError(f"{readme}: the block '{name}' needs both {start} and {end}, in that order")
        if start in text:
            found.append(name)
    if not found:
        raise ValueError(f"{readme} has none of the blocks {', '.join(names)} "
                         "(<!-- name:start --> ... <!-- name:end -->)")
    return text, found


def report_main(figures: str = FIGURES, claims_md: str = CLAIMS_MD, root: str | None = None, log=print,
                readme: str | list[str] | None = None) -> int:
    """``python -m wdail_np report``: the figures into ``figures``, the claims into ``claims_md``,
    and the tables into the marked blocks of each ``readme`` file (the results book,
    ``RESULTS_BOOK``). Nothing is written into an installed package's folder."""
    readmes, repeated = distinct_paths([readme] if isinstance(readme, str) else list(readme or []))
    for again, first in repeated:
        log(f"note: --readme {again!r} is {first!r} again: filled once")
    for path, flag in ((figures, "--figures"), (claims_md, "--claims"), *((r, "--readme") for r in readmes)):
        check_report_target(path, "report", flag)
    for r in readmes:  # before any figure is drawn
        readme_blocks_in(r, README_BLOCKS)
    for path in draw_figures(figures, root):
        log(f"wrote {path}")
    md = claims_markdown(root)
    write_text_atomic(claims_md, md)
    log(f"wrote {claims_md}")
    for r in readmes:
        log(f"filled {r}: blocks {', '.join(fill_readme(r, md))}")
    return 0
