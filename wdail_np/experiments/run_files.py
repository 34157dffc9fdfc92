"""The files of a run folder and what is written into them at the end: the names (``RUN_FILES``),
the line a refusal gives for a folder that holds a run, the progress line, when
``policy_best.npz`` is rewritten, and ``summary.json`` (final and best scores, the expert
data's references and picked returns)."""
from __future__ import annotations

import json
import os
import shlex

import numpy as np

from ..imitation.demos import spread_warning
from ..io.files import fmt_line, write_json
from ..io.files import not_an_option, read_npz

CHECKPOINT = "checkpoint.npz"
BEST_POLICY = "policy_best.npz"
RUN_FILES = ("config.json", "progress.csv", "policy.npz", BEST_POLICY, "summary.json", CHECKPOINT)


def resume_command(out: str) -> str:
    return f"python -m wdail_np train --resume {shlex.quote(not_an_option(out))}"


def describe_existing(out: str) -> str:
    """What the run in ``out`` is, for the message refusing to replace it."""
    if os.path.lexists(os.path.join(out, "summary.json")):
        return f"output folder {out!r} already holds a finished run"
    ckpt = os.path.join(out, CHECKPOINT)
    if os.path.lexists(ckpt):
        try:
            it = json.loads(str(read_npz(ckpt, "checkpoint")["checkpoint/meta"]))["iteration"]
            where = f" (checkpoint at iteration {it})"
        except (ValueError, KeyError, TypeError, OSError):
            where = ""
        return (f"output folder {out!r} already holds an unfinished run{where}; continue it with "
                f"'{resume_command(out)}'")
    return f"output folder {out!r} already holds a run"


def progress_line(row: dict, steps_total: int) -> str:
    return fmt_line({"it": row.get("iteration", row.get("updates")), "steps": f"{row['env_steps']}/{steps_total}",
                     "train": row.get("train_return", float("nan")), "eval": row.get("eval_return", float("nan")),
                     "score": row.get("normalized_score", float("nan")), "W": row.get("w_estimate", float("nan")),
                     "steps/s": round(row.get("steps_per_second", 0.0))})


def is_new_best(rows: list[dict]) -> bool:
    """Whether the last row's evaluation beats every earlier one (the first evaluation does):
    then ``policy_best.npz`` is (re)written. Read from the rows, so a resumed run agrees."""
    evals = [r["eval_return"] for r in rows if np.isfinite(r.get("eval_return", float("nan")))]
    return bool(evals) and np.isfinite(rows[-1].get("eval_return", float("nan"))) and \
        (len(evals) == 1 or evals[-1] > max(evals[:-1]))


def demo_summary(d) -> dict:
    """What summary.json says of the expert data: the references of the normalised score, the
    returns of every picked trajectory and of those ``demos.leave_out_weak`` left out."""
    return {"expert_return": d.expert_return, "random_return": d.random_return,
            "random_return_measured": bool(d.random_return_measured),
            "picked_returns": [float(r) for r in d.picked_returns],
            "picked_return_mean": float(np.mean(d.picked_returns)) if len(d.picked_returns) else None,
            "left_out_returns": d.left_out_returns}


def log_demo_notes(d, log) -> None:
    if d.random_return_measured:
        log(f"note: the demo file holds no random-policy return; measured {d.random_return:.1f} "
            "(uniform random actions, 50 episodes) for the normalised score")
    warn = spread_warning(d)
    if warn:
        log(warn)


def write_summary(out, rows, algo, env_id, shape, num_trajs, seed, extra, log) -> dict:
    evals = [r for r in rows if np.isfinite(r.get("eval_return", float("nan")))]
    scores = [r["normalized_score"] for r in evals if np.isfinite(r.get("normalized_score", float("nan")))]
    best = max(evals, key=lambda r: r["eval_return"]) if evals else None  # the first of equal returns
    last = rows[-1]
    summary = {"algo": algo, "env": env_id, "reward_shape": shape, "num_trajs": num_trajs, "seed": seed,
               "env_steps": int(last["env_steps"]), "wall_seconds": float(last["wall_seconds"]),
               "steps_per_second": float(last["steps_per_second"]),
               "final_eval_return": float(evals[-1]["eval_return"]) if evals else None,
               "final_normalized_score": float(scores[-1]) if scores else None,
               "best_normalized_score": float(max(scores)) if scores else None,
               "best_eval_return": float(best["eval_return"]) if best else None,
               "best_env_steps": int(best["env_steps"]) if best else None, **extra}
    write_json(os.path.join(out, "summary.json"), summary)
    log(f"done: final eval return {summary['final_eval_return']:.1f}, normalised score "
        f"{summary['final_normalized_score'] if summary['final_normalized_score'] is None else round(summary['final_normalized_score'], 3)}"
        f" (best {summary['best_normalized_score'] if summary['best_normalized_score'] is None else round(summary['best_normalized_score'], 3)}), {summary['wall_seconds']:.0f} s, "
        f"{summary['steps_per_second']:.0f} env steps/s -> {out}")
    return summary
