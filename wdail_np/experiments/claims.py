"""The paper's claims (paper §4; notes §1.5) next to what the committed runs measure.

Each claim is tested cell by cell: a *cell* is one configuration (task, algorithm or shape, number
of trajectories, ...) with at least one finished seed, and the claim's rule says what its mean
final normalised score should be. ``check_claims(runs)`` gives every claim a verdict:

- ``not yet measured``: no finished run bears on it (nothing is ever filled in);
- ``confirmed`` / ``not confirmed``: every measured cell agrees / disagrees; ``partly``: some do;
  each with how many, e.g. ``partly (13 of 14 cells agree)``, and ``, so far`` while a grid the claim
  reads (``CLAIM_EXPERIMENTS``) is unfinished: the grids (``grids.EXPERIMENTS``) fill in over several
  sessions, and a cell measured with one seed is a first reading. The
thresholds are ours (the paper reads its figures by eye): a mean final score ≥ ``GOOD`` "imitates
well", ≤ ``POOR`` is "random level", two means within ``SAME`` "perform the same", and in Exp. 3 a
fixed horizon "lifts" a shape whose mean rises by ``LIFT`` or more. Every cell is listed with its
numbers, so a reader can apply a different threshold.
"""
from __future__ import annotations

import numpy as np

from ..imitation.rewards import SHAPES
from .comparison import difference
from .horizons import summarize
from .results import aggregate, config_label, curve, GROUP_KEYS, group_runs, POSITIVE_SHAPES, Run, select, TASKS

GOOD = 0.8   # a mean final score at or above this "imitates well"
POOR = 0.2   # at or below this "stays at random level"
SAME = 0.15  # two means closer than this "perform the same"
LIFT = 0.3   # Exp. 3: a fixed horizon "lifts" a shape when its mean rises by at least this


def _cell_text(r) -> str:
    return f"{config_label(r, with_env=True, with_trajs=True)}: {r['final']}"


# which experiments' grids each claim reads: its verdict is final once they are all complete
CLAIM_EXPERIMENTS = {"C1": ("exp1_reward_shapes",), "C2": ("exp1_reward_shapes",), "C3": ("exp1_reward_shapes",),
                     "C4": ("exp1_reward_shapes",), "C5": ("exp1_reward_shapes", "exp2_algorithms"),
                     "C6": ("exp2_algorithms",), "C7": ("exp2_algorithms",), "C8": ("exp2_algorithms",),
                     "C9": ("exp3_survival_bias",)}


def verdict(cells: list[tuple[str, bool]], complete: bool = False) -> str:
    """'not yet measured' without cells; else 'confirmed' (every cell agrees), 'not confirmed' (none
    does) or 'partly', with how many cells agree, and ', so far' unless ``complete``."""
    if not cells:
        return "not yet measured"
    ok = sum(m for _, m in cells)
    word = "confirmed" if ok == len(cells) else "not confirmed" if ok == 0 else "partly"
    return f"{word} ({ok} of {len(cells)} cells agree{'' if complete else ', so far'})"


def _summarise(cells: list[tuple[str, bool]], show: int = 4) -> str:
    if not cells:
        return "no runs yet"
    bad = [c for c, m in cells if not m]
    good = [c for c, m in cells if m]
    parts = [f"{len(good)} of {len(cells)} cells agree"]
    if bad:
        parts.append("disagree: " + "; ".join(bad[:show]) + (f"; … {len(bad) - show} more" if len(bad) > show else ""))
    if good:
        parts.append("agree: " + "; ".join(good[:show]) + (f"; … {len(good) - show} more" if len(good) > show else ""))
    return " | ".join(parts)


def _threshold_cells(table, expectations) -> list[tuple[str, bool]]:
    """expectations: [(filter dict, predicate on the mean)] -> [(cell text, agrees)]."""
    cells = []
    for filt, pred in expectations:
        for r in table:
            if all((r[k] in v) if isinstance(v, tuple) else r[k] == v for k, v in filt.items()):
                cells.append((_cell_text(r), bool(pred(r["final_mean"], r))))
    return cells


def _claim_positive(table, runs, horizons=None):
    return _threshold_cells(table, [({"algo": "wdail", "reward_shape": POSITIVE_SHAPES, "env": TASKS,
                                      "fixed_horizon": False}, lambda m, r: m >= GOOD)])


def _claim_unbiased(table, runs, horizons=None):
    f = {"algo": "wdail", "reward_shape": ("linear", "log_sigmoid"), "fixed_horizon": False}
    return _threshold_cells(table, [({**f, "env": "HalfCheetah-v5"}, lambda m, r: m >= GOOD),
                                    ({**f, "env": ("Hopper-v5", "Walker2d-v5")}, lambda m, r: m <= POOR)])


def _claim_neg_exp(table, runs, horizons=None):
    f = {"algo": "wdail", "reward_shape": "neg_exp", "fixed_horizon": False}
    return _threshold_cells(table, [({**f, "env": "HalfCheetah-v5"},
                                     lambda m, r: m >= GOOD if r["num_trajs"] == 1 else m < GOOD),
                                    ({**f, "env": ("Hopper-v5", "Walker2d-v5")}, lambda m, r: m <= POOR)])


def _claim_same(table, runs, horizons=None):
    cells = []
    for r in table:
        if r["algo"] == "wdail" and r["reward_shape"] == "log_sigmoid" and not r["fixed_horizon"]:
            twin = [t for t in table if t["reward_shape"] == "linear" and
                    all(t[k] == r[k] for k in ("env", "algo", "num_trajs", "fixed_horizon", "critic_loss"))]
            if twin:
                d = r["final_mean"] - twin[0]["final_mean"]
                cells.append((f"{r['env']} {r['num_trajs']} traj: log_sigmoid {r['final_mean']:.2f} vs linear "
                              f"{twin[0]['final_mean']:.2f}", abs(d) <= SAME))
    return cells


def _claim_converge(table, runs, horizons=None):
    cells = []
    for key, group in group_runs(select(runs, algo="wdail", reward_shape=POSITIVE_SHAPES, fixed_horizon=False,
                                        finished=True)).items():
        hits = []
        for r in group:
            x, y = curve(r.rows)
            reached = x[(y >= GOOD) & (x <= 1_000_000)]
            hits.append(reached[0] if reached.size else None)
        k = sum(h is not None for h in hits)
        first = [f"{h / 1e3:.0f}k" for h in hits if h is not None]
        row = dict(zip(GROUP_KEYS, key))
        text = (f"{config_label(row, with_env=True, with_trajs=True)}: {k} of {len(group)} seeds reach {GOOD} "
                f"within 1M steps" + (f" (first at {', '.join(first)})" if first else ""))
        cells.append((text, k == len(group)))
    return cells


def _losses(table) -> list[str]:
    """The critic losses of the WDAIL exp cells present ("wd", "tanh_wd"); WDAIL claims are read per loss."""
    return sorted({r["critic_loss"] for r in table if r["algo"] == "wdail" and r["reward_shape"] == "exp"})


def _ordered(name: str, a: list, b: list) -> tuple[str, bool]:
    """'a ≥ b' read by the 95 % bootstrap interval of mean(a) − mean(b) (``comparison.difference``;
    one seed a side: that one difference): contradicted only when the whole interval is below 0."""
    lo, hi = difference({"": a}, {"": b}, reps=2000, center=np.mean)["diff_ci95"]
    return f"{name} [{lo:+.2f}, {hi:+.2f}]" + (" within noise" if lo < 0 <= hi else ""), hi >= 0


def _claim_order(table, runs, horizons=None):
    cells = []
    for env in TASKS:
        for n in (1, 5):
            get = lambda algo, **kw: [r for r in table if r["env"] == env and r["num_trajs"] == n and r["algo"] == algo
                                      and not r["fixed_horizon"] and all(r[k] == v for k, v in kw.items())]
            g, b = get("gail"), get("bc")
            for loss in _losses(table):
                w = get("wdail", reward_shape="exp", critic_loss=loss)
                if w and g and b:
                    wm, gm, bm = w[0]["final_mean"], g[0]["final_mean"], b[0]["final_mean"]
                    wg, ok_wg = _ordered("WDAIL−GAIL", w[0]["final_scores"], g[0]["final_scores"])
                    gb, ok_gb = _ordered("GAIL−BC", g[0]["final_scores"], b[0]["final_scores"])
                    cells.append((f"{env} {n} traj: WDAIL [{loss}] {wm:.2f}, GAIL {gm:.2f}, BC {bm:.2f} ({wg}; {gb})",
                                  ok_wg and ok_gb))
    return cells


def _claim_bc(table, runs, horizons=None):
    cells = []
    for env in TASKS:
        few = [r for r in table if r["env"] == env and r["algo"] == "bc" and r["num_trajs"] == 1]
        many = [r for r in table if r["env"] == env and r["algo"] == "bc" and r["num_trajs"] == 50]
        if few and many:
            f, m = few[0]["final_mean"], many[0]["final_mean"]
            cells.append((f"{env}: BC 1 traj {f:.2f}, 50 traj {m:.2f}", m >= GOOD and f < GOOD))
    return cells


def _claim_flat(table, runs, horizons=None):
    cells = []
    for env in TASKS:
        for loss in _losses(table):
            rows = [r for r in table if r["env"] == env and r["algo"] == "wdail" and r["reward_shape"] == "exp"
                    and r["critic_loss"] == loss and not r["fixed_horizon"]]
            if len({r["num_trajs"] for r in rows}) >= 2:
                means = {r["num_trajs"]: r["final_mean"] for r in rows}
                spread = max(means.values()) - min(means.values())
                cells.append((f"{env}: WDAIL exp [{loss}] " +
                              ", ".join(f"{n} traj {m:.2f}" for n, m in sorted(means.items())),
                              spread <= SAME and min(means.values()) >= GOOD))
    return cells


def _claim_survival(table, runs, horizons=None):
    """Exp. 3, from ``horizons.csv`` (both evaluations of each policy): a policy is scored on the task it
    was trained on, with termination for the terminating runs and without for the fixed-horizon ones
    (``train`` itself evaluates everything with termination, which a fixed-horizon policy never met)."""
    cells = []
    summ = summarize(horizons or [])
    for r in summ:
        if r["trained_fixed_horizon"] and SHAPES[r["reward_shape"]].sign != "positive":
            twin = [t for t in summ if not t["trained_fixed_horizon"] and t["reward_shape"] == r["reward_shape"]
                    and t["critic_loss"] == r["critic_loss"]]
            if twin:
                a, b = twin[0]["score_term"], r["score_fh"]
                cells.append((f"Hopper {r['reward_shape']} 4 traj [{r['critic_loss']}]: trained and evaluated with "
                              f"termination {a:.2f}, with a fixed horizon {b:.2f} (that policy with termination: "
                              f"{r['score_term']:.2f}; {r['n_seeds']} seeds)", b - a >= LIFT))
    return cells


CLAIMS = (
    ("C1", "The positive shapes σ(x), e^x, −log(1−σ(x)) imitate well on all three tasks, with few and many "
           "trajectories", "§4.1, Fig. 2", f"every cell's mean final score ≥ {GOOD}", _claim_positive),
    ("C2", "x (unbiased) and log σ(x) do well on HalfCheetah but stay at random level on Hopper and Walker2d",
     "§4.1, Fig. 2", f"HalfCheetah ≥ {GOOD}; Hopper, Walker2d ≤ {POOR}", _claim_unbiased),
    ("C3", "−e^(−x) imitates HalfCheetah with 1 trajectory but not with more, and fails on Hopper and Walker2d",
     "§4.1, Fig. 2", f"HalfCheetah 1 traj ≥ {GOOD}, more < {GOOD}; Hopper, Walker2d ≤ {POOR}", _claim_neg_exp),
    ("C4", "log σ(x) performs the same as x on all three tasks", "§4.1, Fig. 2",
     f"|difference of means| ≤ {SAME}", _claim_same),
    ("C5", "With a positive shape WDAIL converges within 1M environment interactions", "§4.1, Fig. 3 and 5",
     f"every seed's evaluation reaches {GOOD} by 1M steps", _claim_converge),
    ("C6", "With few trajectories WDAIL ≥ GAIL ≥ BC", "§4.2, Fig. 4", "at 1 and 5 trajectories no difference WDAIL − GAIL, GAIL − BC lies below 0 with its whole 95 % "
     "bootstrap interval (an interval across 0 is within noise and does not contradict ≥)",
     _claim_order),
    ("C7", "BC imitates well only with many trajectories", "§4.2, Fig. 4",
     f"BC 50 traj ≥ {GOOD} and BC 1 traj < {GOOD}", _claim_bc),
    ("C8", "WDAIL performs equally well for 1 to 50 trajectories", "§4.2, Fig. 4",
     f"all sizes ≥ {GOOD} and spread ≤ {SAME}", _claim_flat),
    ("C9", "The positive shapes win on Hopper because they pay a survival bonus: without termination, the "
           "signed and negative shapes should imitate too", "§3.3 (Exp. 3)",
     f"trained and evaluated with a fixed horizon ≥ {LIFT} above the same shape trained and evaluated with "
     "termination (Exp. 3's horizons.csv)", _claim_survival),
)


def check_claims(runs: list[Run], horizons: list[dict] | None = None, complete_experiments=()) -> list[dict]:
    """Each claim of the paper next to what the given (finished) runs say (C9: what ``horizons``, the
    rows of Exp. 3's ``horizons.csv``, say): ``id``, ``claim``,
    ``source``, ``rule`` (the test applied to each cell), ``cells`` [(text, agrees)], ``measured``
    (a summary) and ``verdict`` (``verdict``: 'not yet measured', 'confirmed', 'not confirmed' or
    'partly', with ', so far' unless every experiment of ``CLAIM_EXPERIMENTS[id]`` is among
    ``complete_experiments``). Numbers come only from the runs; nothing is filled in."""
    table = [r for r in aggregate(runs) if r["n_seeds"] > 0]
    out = []
    for cid, claim, source, rule, fn in CLAIMS:
        cells = fn(table, runs, horizons)
        complete = all(name in complete_experiments for name in CLAIM_EXPERIMENTS[cid])
        out.append({"id": cid, "claim": claim, "source": source, "rule": rule, "cells": cells,
                    "measured": _summarise(cells), "verdict": verdict(cells, complete)})
    return out
