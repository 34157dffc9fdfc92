"""WDAIL and GAIL side by side on the benchmark's grid (both with today's defaults), and what that
says of the paper's two claims about them: WDAIL does at least as well as GAIL with few expert
trajectories, and it converges within 1M environment interactions.

Per task and number of trajectories: the final score's IQM of each method with its 95 %
stratified-bootstrap interval, the IQM of the difference (WDAIL − GAIL) with its interval (each
method's seeds resampled within the method and task, ``stats.stratified_bootstrap_ci``), and each
method's env steps to 0.9 (``time_to_expert``). The final score is the 100-episode score
(``reevaluate``) where every run of both methods in the cell (or, pooled, in every cell pooled)
has one, else the runs' own 10-episode score for both; the ``score`` column says which. A cell
without runs of one method is left out of the pooled rows and the claims.
"""
from __future__ import annotations

import numpy as np

from .stats import iqm, stratified_bootstrap_ci, summarize
from .time_to_expert import EXPERT_TAU, iqm_text, kilo_steps, plot_times, summarize_times, time_to_expert

FRESH, OWN = "100 episodes", "own 10 episodes"


def cell_scores(runs: list, fresh: dict) -> tuple[list[float], list[float] | None]:
    """(the runs' own final scores, their 100-episode scores or None unless every run has one)."""
    own = [r.final_score for r in runs]
    recs = [fresh.get(r.path, {}).get("policy.npz") for r in runs]
    return own, ([x["normalized_score"] for x in recs] if recs and all(recs) else None)


def difference(wdail: dict, gail: dict, reps: int = 5000, center=iqm) -> dict:
    """center(WDAIL) − center(GAIL) of the scores ({task: scores} for each; ``center`` the IQM, or
    e.g. the mean) with its 95 % interval: every resample draws each method's runs within each
    task, as many as it has."""
    k = sum(len(v) for v in wdail.values())
    groups = {**{("wdail", t): v for t, v in wdail.items()}, **{("gail", t): v for t, v in gail.items()}}
    stat = lambda row: center(row[:k]) - center(row[k:])
    pooled = lambda d: np.concatenate([np.asarray(v, float) for v in d.values()])
    return {"diff": center(pooled(wdail)) - center(pooled(gail)),
            "diff_ci95": list(stratified_bootstrap_ci(groups, stat, reps=reps))}


def verdict(d: dict) -> str:
    """'WDAIL higher' / 'GAIL higher' when the interval of the difference excludes 0, else 'within noise'."""
    lo, hi = d["diff_ci95"]
    return "WDAIL higher" if lo > 0 else "GAIL higher" if hi < 0 else "within noise"


def compare(wdail_cells: dict, wdail_fresh: dict, gail_cells: dict, gail_fresh: dict, runs_per_method: int,
            reps: int = 5000) -> dict:
    """{"cells": [...], "pooled": [...], "gail_runs", "wdail_runs", "runs_per_method"}: a row per
    (task, trajectories) of the benchmark's grid and one per number of trajectories pooled over
    the cells both methods have runs in (see the module's docstring); ``runs_per_method``: the
    grid's size."""
    rows, both = [], {}
    for key in wdail_cells:
        w, g = wdail_cells[key], gail_cells.get(key, [])
        row = {"env": key[0], "num_trajs": key[1], "n_wdail": len(w), "n_gail": len(g)}
        if w and g:
            (wo, wf), (go, gf) = cell_scores(w, wdail_fresh), cell_scores(g, gail_fresh)
            kind = FRESH if wf is not None and gf is not None else OWN
            ws, gs = (wf, gf) if kind == FRESH else (wo, go)
            both[key] = {"wdail": (wo, wf), "gail": (go, gf)}
            row.update(score=kind, wdail=summarize({key[0]: ws}, reps=reps), gail=summarize({key[0]: gs}, reps=reps),
                       **difference({key[0]: ws}, {key[0]: gs}, reps))
            row["verdict"] = verdict(row)
        else:  # one method only: its own best score, not compared
            for name, runs in (("wdail", w), ("gail", g)):
                if runs:
                    own, f = cell_scores(runs, wdail_fresh if name == "wdail" else gail_fresh)
                    row[name] = {**summarize({key[0]: own if f is None else f}, reps=reps), "score": OWN if f is None else FRESH}
        for name, runs in (("wdail", w), ("gail", g)):
            row[f"{name}_time"] = summarize_times([time_to_expert(r) for r in runs], reps=reps) if runs else None
        rows.append(row)
    pooled = []
    for n in sorted({k[1] for k in wdail_cells}, reverse=True):
        keys = [k for k in both if k[1] == n]
        if not keys:
            continue
        kind = FRESH if all(both[k][m][1] is not None for k in keys for m in ("wdail", "gail")) else OWN
        pick = lambda m: {k[0]: both[k][m][1] if kind == FRESH else both[k][m][0] for k in keys}
        row = {"num_trajs": n, "tasks": sorted(k[0] for k in keys), "score": kind,
               "n_wdail": sum(len(wdail_cells[k]) for k in keys), "n_gail": sum(len(gail_cells[k]) for k in keys),
               "wdail": summarize(pick("wdail"), reps=reps), "gail": summarize(pick("gail"), reps=reps),
               **difference(pick("wdail"), pick("gail"), reps)}
        row["verdict"] = verdict(row)
        for name, cells in (("wdail", wdail_cells), ("gail", gail_cells)):
            row[f"{name}_time"] = summarize_times({k[0]: [time_to_expert(r) for r in cells[k]] for k in keys}, reps=reps)
        pooled.append(row)
    runs = lambda cells: sum(len(v) for v in cells.values())
    return {"cells": rows, "pooled": pooled, "wdail_runs": runs(wdail_cells), "gail_runs": runs(gail_cells),
            "runs_per_method": runs_per_method,
            "expert_tau": EXPERT_TAU}


def _score(s: dict) -> str:
    lo, hi = s["iqm_ci95"]
    return f"**{s['iqm']:.2f}** [{lo:.2f}, {hi:.2f}]"


def _diff(r: dict) -> str:
    lo, hi = r["diff_ci95"]
    return f"{r['diff']:+.3f} [{lo:+.3f}, {hi:+.3f}]"


def _time(t: dict | None) -> str:
    if t is None:
        return "–"
    return f"{iqm_text(t, 'steps', kilo_steps)} ({t['never']} never)"


def comparison_table(comp: dict) -> list[str]:
    """One table: per task and number of trajectories, and pooled, the runs of each method, the
    final score's IQM [95 % CI] of each and of the difference, and the steps to 0.9."""
    lines = ["| task | trajectories | runs WDAIL / GAIL | score | WDAIL final IQM [95 % CI] | GAIL final IQM [95 % CI] | "
             f"WDAIL − GAIL [95 % CI] | WDAIL steps to ≥ {comp['expert_tau']} IQM [95 % CI] | GAIL steps to ≥ "
             f"{comp['expert_tau']} IQM [95 % CI] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in comp["cells"]:
        if "score" not in r:
            one = lambda m: f"{_score(r[m])} ({r[m]['score']})" if m in r else "not run yet"
            lines.append(f"| {r['env']} | {r['num_trajs']} | {r['n_wdail']} / {r['n_gail']} | | {one('wdail')} | "
                         f"{one('gail')} | not compared | {_time(r['wdail_time'])} | {_time(r['gail_time'])} |")
            continue
        lines.append(f"| {r['env']} | {r['num_trajs']} | {r['n_wdail']} / {r['n_gail']} | {r['score']} | "
                     f"{_score(r['wdail'])} | {_score(r['gail'])} | {_diff(r)} ({r['verdict']}) | "
                     f"{_time(r['wdail_time'])} | {_time(r['gail_time'])} |")
    for r in comp["pooled"]:
        lines.append(f"| all ({', '.join(r['tasks'])}) | {r['num_trajs']} | {r['n_wdail']} / {r['n_gail']} | "
                     f"{r['score']} | {_score(r['wdail'])} | {_score(r['gail'])} | {_diff(r)} ({r['verdict']}) | "
                     f"{_time(r['wdail_time'])} | {_time(r['gail_time'])} |")
    return lines


def _cells(rows: list[dict]) -> str:
    return "; ".join(f"{r['env']} {r['num_trajs']} traj ({_diff(r)})" for r in rows)


def claims_text(comp: dict, wdail_table: dict, gail_table: dict) -> str:
    """What the side-by-side table says of the paper's two claims, computed from it: WDAIL ≥ GAIL
    with few trajectories (1 and 4 here), and convergence within the 1M-step budget (a first
    evaluation ≥ 0.9, and a final score ≥ 0.9, on the 100-episode score where it exists)."""
    cells = [r for r in comp["cells"] if "score" in r]
    partial = (f" GAIL's grid is partial ({comp['gail_runs']} of {comp['runs_per_method']} runs), so this reads "
               "the cells both methods have runs in and may change as the rest land."
               if comp["gail_runs"] < comp["runs_per_method"] else "")
    if not cells:
        first = ("**WDAIL ≥ GAIL with few trajectories:** not measured yet: no cell has runs of both methods."
                 + partial)
    else:
        worse = [r for r in cells + comp["pooled"] if r["verdict"] == "GAIL higher"]
        better = [r for r in cells if r["verdict"] == "WDAIL higher"]
        lower = [r for r in cells if r["diff"] < 0 and r["verdict"] == "within noise"]
        pooled = "; ".join(f"{r['num_trajs']} traj {_diff(r)} ({r['verdict']}, {r['score']})" for r in comp["pooled"])
        kinds = sorted({r["score"] for r in cells})
        first = (f"**WDAIL ≥ GAIL with few trajectories (1 and 4):** over the {len(cells)} cells with runs of both "
                 f"(score: {', '.join(kinds)}), " + (
                     "the data contradict it where GAIL's IQM is higher beyond the 95 % interval of the difference: "
                     + "; ".join(f"{r.get('env', 'pooled')} {r['num_trajs']} traj ({_diff(r)})" for r in worse)
                     + f" (GAIL ahead by at most {max(-r['diff'] for r in worse):.3f} of the expert's normalised score)."
                     if worse else
                     "the data confirm it: WDAIL's IQM is at least GAIL's in every cell" if not lower else
                     "the data do not contradict it (GAIL is nowhere higher beyond the interval of the difference) "
                     f"but do not confirm it everywhere: GAIL's IQM is higher within noise in {_cells(lower)}")
                 + ("" if worse else (f"; WDAIL is higher beyond the interval in {_cells(better)}." if better else
                                      "; no difference is beyond its interval, so the methods are level at this "
                                      "number of seeds."))
                 + f" Pooled over the tasks (WDAIL − GAIL): {pooled}." + partial)
    second = []
    for name, table in (("WDAIL", wdail_table), ("GAIL", gail_table)):
        runs = [(c, s, t) for c in table["cells"] if c["n"] for s, t in zip(c["seeds"], c["time_to_expert"]["runs"])]
        if not runs:
            second.append(f"{name}: no runs yet.")
            continue
        never = [f"{c['env']} {c['num_trajs']} traj seed {s}" for c, s, t in runs if t["steps"] is None]
        final = [(x, f) for c in table["cells"] if c["n"] for x, f in _final_scores(c)]
        ok = sum(x >= EXPERT_TAU for x, _ in final)
        kinds = ", ".join(f"{k}: {sum(f == k for _, f in final)} runs" for k in (FRESH, OWN) if any(f == k for _, f in final))
        second.append(f"{name}: {len(runs) - len(never)} of {len(runs)} runs reach ≥ {EXPERT_TAU} within the budget"
                      + (f" (never: {'; '.join(never)})" if never else "")
                      + f", and {ok} of {len(final)} end there (final score ≥ {EXPERT_TAU}; {kinds}).")
    w_cells = [r for r in comp["cells"] if r["wdail_time"] and r["gail_time"]
               and r["wdail_time"]["steps_iqm"] is not None and r["gail_time"]["steps_iqm"] is not None]
    sooner = sum(r["wdail_time"]["steps_iqm"] < r["gail_time"]["steps_iqm"] for r in w_cells)
    conv = (f"**Convergence within 1M environment interactions** (read as a first evaluation ≥ {EXPERT_TAU} within "
            "the 1M-step budget): " + " ".join(second)
            + (f" WDAIL's IQM of the steps to ≥ {EXPERT_TAU} is lower than GAIL's in {sooner} of the "
               f"{len(w_cells)} cells both have." if w_cells else ""))
    return first + "\n\n" + conv


def _final_scores(c: dict) -> list[tuple[float, str]]:
    """(final score, which) of every run of a benchmark cell: the 100-episode score where it has one."""
    f = c["fresh"]
    fresh = dict(zip(f["seeds"], f.get("scores", [])))
    return [(fresh[s], FRESH) if s in fresh else (x, OWN) for s, x in zip(c["seeds"], c["scores"])]


def plot_comparison(comp: dict, wdail_table: dict, gail_table: dict, out: str) -> str:
    """``comparison.png``: per cell, each method's final score (the table's: IQM with its interval,
    every seed; left) and its env steps to 0.9 (right; ``time_to_expert.plot_times``)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 3.8))
    for off, name, color in ((-0.2, "wdail", "tab:blue"), (0.2, "gail", "tab:orange")):
        first = True
        for i, r in enumerate(comp["cells"]):
            if "score" not in r:
                continue
            s = r[name]
            lo, hi = s["iqm_ci95"]
            a1.bar(i + off, s["iqm"], width=0.35, color=color, alpha=0.4, label=name.upper() if first else None)
            a1.errorbar(i + off, s["iqm"], yerr=[[s["iqm"] - lo], [hi - s["iqm"]]], color=color, capsize=3)
            a1.scatter(i + off + np.linspace(-0.08, 0.08, len(s["scores"])), s["scores"], color="k", s=8, zorder=3)
            first = False
        plot_times(wdail_table if name == "wdail" else gail_table, a2, None, color=color, offset=off, width=0.35,
                   label=name.upper())
    labels = [f"{r['env'].split('-')[0]}\n{r['num_trajs']} traj\n{r['n_wdail']}/{r['n_gail']} runs" for r in comp["cells"]]
    for ax in (a1, a2):
        ax.set_xticks(range(len(labels)), labels, fontsize=8)
        ax.legend(loc="lower right", fontsize=8)
    a1.set_ylim(0, 1.1)
    a1.axhline(1.0, color="0.5", lw=0.8, ls=":")
    a1.set_ylabel("final normalised score (IQM)")
    a1.set_title("final score: IQM with 95 % CI, seeds (cells with runs of both)", fontsize=10)
    a2.set_ylim(0, 1100)
    a2.set_ylabel("thousand env steps")
    a2.set_title(f"env steps to ≥ {EXPERT_TAU}: IQM with 95 % CI, seeds (red x: never)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
