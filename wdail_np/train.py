"""``python -m wdail_np train``: one run of WDAIL, GAIL or BC, with its output folder.

DIR receives ``config.json`` (at the start), ``progress.csv`` (a row per iteration, rewritten
atomically as the run goes), ``policy.npz`` (at every evaluation and at the end) and
``summary.json`` (at the end). A folder that already holds a run is refused unless
``overwrite=True``.
"""
from __future__ import annotations

import json
import os
import time

import numpy as np

from .bc import BCConfig, train_bc
from .demos import load_demos, shipped_demos_path
from .envs import check_env_id, make_env
from .evaluation import evaluate_policy, normalized_score
from .runlog import fmt_line, write_csv, write_json
from .wdail import AdversarialImitation, ImitationConfig

ALGOS = ("wdail", "gail", "bc")
RUN_FILES = ("config.json", "progress.csv", "policy.npz", "summary.json")


class RunExistsError(RuntimeError):
    pass


def prepare_out_dir(out: str, overwrite: bool) -> None:
    """Create DIR; refuse one that already holds a run (unless overwrite)."""
    if os.path.isdir(out) and any(os.path.exists(os.path.join(out, f)) for f in RUN_FILES):
        if not overwrite:
            raise RunExistsError(f"output folder {out!r} already holds a run; pass --overwrite to replace it "
                                 "or choose another --out")
        for f in RUN_FILES:
            if os.path.exists(os.path.join(out, f)):
                os.remove(os.path.join(out, f))
    os.makedirs(out, exist_ok=True)


def _progress_line(row: dict, steps_total: int) -> str:
    return fmt_line({"it": row.get("iteration", row.get("updates")), "steps": f"{row['env_steps']}/{steps_total}",
                     "train": row.get("train_return", float("nan")), "eval": row.get("eval_return", float("nan")),
                     "score": row.get("normalized_score", float("nan")), "W": row.get("w_estimate", float("nan")),
                     "steps/s": round(row.get("steps_per_second", 0.0))})


def train_adversarial(cfg: ImitationConfig, out: str, overwrite: bool = False, log=print) -> dict:
    """WDAIL or GAIL into ``out``; returns the summary dict."""
    trainer = AdversarialImitation(cfg)
    prepare_out_dir(out, overwrite)
    write_json(os.path.join(out, "config.json"), {"command": "train", **cfg.to_dict(),
                                                  "num_expert_pairs": len(trainer.demos)})
    rows, t0 = [], time.time()
    log(f"{cfg.algo} on {cfg.env_id}: shape {cfg.reward_shape}, {cfg.num_trajs} trajectories "
        f"({len(trainer.demos)} pairs, every {cfg.subsample}th), {cfg.steps} steps -> {out}")
    while trainer.agent.iteration < cfg.iterations:
        row = trainer.iteration()
        row["wall_seconds"] = time.time() - t0
        row["steps_per_second"] = row["env_steps"] / max(row["wall_seconds"], 1e-9)
        rows.append(row)
        write_csv(os.path.join(out, "progress.csv"), rows)
        if np.isfinite(row["eval_return"]):
            trainer.agent.policy.save(os.path.join(out, "policy.npz"), env_id=cfg.env_id, algo=cfg.algo)
        log(_progress_line(row, cfg.steps))
    return _finish(out, rows, cfg.algo, cfg.env_id, cfg.reward_shape, cfg.num_trajs, cfg.seed,
                   {**{f"time_{k}": v for k, v in trainer.timing.items()}, "subsample": cfg.subsample,
                    "fixed_horizon": cfg.fixed_horizon, "expert_return": trainer.demos.expert_return,
                    "random_return": trainer.demos.random_return}, log)


def _finish(out, rows, algo, env_id, shape, num_trajs, seed, extra, log) -> dict:
    evals = [r for r in rows if np.isfinite(r.get("eval_return", float("nan")))]
    scores = [r["normalized_score"] for r in evals if np.isfinite(r.get("normalized_score", float("nan")))]
    last = rows[-1]
    summary = {"algo": algo, "env": env_id, "reward_shape": shape, "num_trajs": num_trajs, "seed": seed,
               "env_steps": int(last["env_steps"]), "wall_seconds": float(last["wall_seconds"]),
               "steps_per_second": float(last["steps_per_second"]),
               "final_eval_return": float(evals[-1]["eval_return"]) if evals else None,
               "final_normalized_score": float(scores[-1]) if scores else None,
               "best_normalized_score": float(max(scores)) if scores else None, **extra}
    write_json(os.path.join(out, "summary.json"), summary)
    log(f"done: final eval return {summary['final_eval_return']:.1f}, normalised score "
        f"{summary['final_normalized_score'] if summary['final_normalized_score'] is None else round(summary['final_normalized_score'], 3)}"
        f" (best {summary['best_normalized_score']}), {summary['wall_seconds']:.0f} s, "
        f"{summary['steps_per_second']:.0f} env steps/s -> {out}")
    return summary


def train_behavioral_cloning(env_id: str, num_trajs: int, subsample: int, seed: int, out: str, demos: str | None = None,
                             cfg: BCConfig | None = None, eval_episodes: int = 10, eval_every: int | None = None,
                             overwrite: bool = False, log=print) -> dict:
    """BC into ``out`` (``env_steps`` counts evaluation steps only: BC never trains on the env)."""
    cfg = cfg or BCConfig()
    rng = np.random.default_rng(seed)
    d = load_demos(demos or shipped_demos_path(env_id), num_trajs, subsample, rng, env=make_env(env_id))
    prepare_out_dir(out, overwrite)
    write_json(os.path.join(out, "config.json"), {"command": "train", "algo": "bc", "env_id": env_id,
                                                  "num_trajs": num_trajs, "subsample": subsample, "seed": seed,
                                                  "demos": demos, "bc": cfg.to_dict(), "num_expert_pairs": len(d)})
    t0 = time.time()
    eval_every = eval_every or cfg.updates // 4

    def on_log(u, policy):
        row = {"env_steps": 0, "wall_seconds": time.time() - t0, "steps_per_second": 0.0}
        if u % eval_every == 0 or u == cfg.updates:
            ev = evaluate_policy(env_id, policy, eval_episodes, seed=seed + 10_000)
            row.update(eval_return=ev["mean_return"],
                       normalized_score=normalized_score(ev["mean_return"], d.random_return, d.expert_return)
                       if d.random_return is not None else float("nan"))
        log(fmt_line({"updates": u, "eval": row.get("eval_return", float("nan")),
                      "score": row.get("normalized_score", float("nan"))}))
        return row

    log(f"bc on {env_id}: {num_trajs} trajectories ({len(d)} pairs), {cfg.updates} updates -> {out}")
    policy, rows = train_bc(d, cfg, rng, on_log)
    ev = evaluate_policy(env_id, policy, eval_episodes, seed=seed + 10_000)  # the kept (best-val) policy
    final = {"updates": cfg.updates, "env_steps": 0, "wall_seconds": time.time() - t0, "steps_per_second": 0.0,
             "eval_return": ev["mean_return"], "train_loss": float("nan"), "val_loss": float("nan"),
             "normalized_score": normalized_score(ev["mean_return"], d.random_return, d.expert_return)
             if d.random_return is not None else float("nan")}
    rows.append(final)
    write_csv(os.path.join(out, "progress.csv"), rows)
    policy.save(os.path.join(out, "policy.npz"), env_id=env_id, algo="bc")
    return _finish(out, rows, "bc", env_id, None, num_trajs, seed,
                   {"subsample": subsample, "updates": cfg.updates, "expert_return": d.expert_return,
                    "random_return": d.random_return}, log)


def train_main(algo: str, env_id: str, out: str, reward_shape: str = "exp", num_trajs: int = 4,
               subsample: int = 20, steps: int | None = None, seed: int = 0, demos: str | None = None,
               overwrite: bool = False, log=print, **kw) -> dict:
    """What ``python -m wdail_np train`` runs; checks the arguments first."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; valid: {list(ALGOS)}")
    check_env_id(env_id)
    if algo == "bc":
        cfg = BCConfig(updates=steps) if steps else BCConfig()
        if cfg.updates <= 0:
            raise ValueError(f"--steps must be positive, got {cfg.updates}")
        return train_behavioral_cloning(env_id, num_trajs, subsample, seed, out, demos, cfg, overwrite=overwrite, log=log)
    cfg = ImitationConfig(algo=algo, env_id=env_id, reward_shape=reward_shape, num_trajs=num_trajs,
                          subsample=subsample, steps=steps or 1_000_000, seed=seed, demos=demos, **kw)
    return train_adversarial(cfg, out, overwrite=overwrite, log=log)
