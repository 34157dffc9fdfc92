"""Final scores that hold on fresh episodes: a finished run's policies scored again on seeds no
training touched (``python -m wdail_np benchmark --reevaluate``; trains nothing).

A run's own final score is its deterministic policy over 10 episodes of one env seeded
``seed + EVAL_SEED_OFFSET``, the same seed at every evaluation of the run, and its best policy was
picked on those very episodes. Here each of ``policy.npz`` (final) and ``policy_best.npz`` plays
``EPISODES`` episodes, episode k on its own env seeded ``FRESH_SEED + k``
(``rl.evaluation.evaluate_policy(env_id, policy, 1, seed=FRESH_SEED + k)``, the package's own
evaluation, so the numbers are its numbers for those seeds). Every run and every policy meets the
same 100 starting states. The seeds a run's making uses (``training_seeds``: the training env's
``seed``, the evaluations' ``seed + 10_000``, the expert recording's ``seed + 20_000`` and
``seed + 20_001``, the random baseline's 20_001, the weak-pick check's ``seed + 30_000``) are all
below ``FRESH_SEED`` for any run seed below 960_000, and ``fresh_seeds`` refuses a run whose seeds
meet them.

Each (run, policy) writes one small JSON, atomically, as it finishes:
``<benchmark folder>/reevaluation/<env>/<run>.<policy>.json`` (``record_path``) with every
episode's return, length and normalised score (the run's own expert and random returns, from its
``summary.json``), their mean, and the failure rate: the share of episodes whose normalised
return is below ``FAIL_BELOW`` (half the expert's). A record is reused only while the policy
file's sha256 and the seeds match (``is_current``), so the command resumes where it stopped and
re-scores a policy that was remade. A ``policy_best.npz`` holding the final policy's arrays (a
run whose last evaluation was its best) shares the final policy's episodes (``same_episodes_as``).

The policy acts on one observation at a time, as in training's evaluation: a batched forward pass
over envs stepping in lockstep gives other last bits than the one-row pass (measured on the
benchmark's policies), which a long episode can grow into another return, and the policy costs
a fraction of an env step, so the two cores are used by running two (run, policy) jobs at once
(``jobs=2``) instead.
"""
from __future__ import annotations

import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

from .experts import RECORD_SEED_OFFSET
from ..rl.evaluation import EVAL_SEED_OFFSET, evaluate_policy, normalized_score, RANDOM_BASELINE_SEED
from ..io.files import portable_path, read_json, write_json
from ..io.limits import check_int
from ..rl.policy import load_policy
from ..io.files import read_npz
from .provenance import file_sha256
from .run_files import BEST_POLICY
from .weak_pick import WEAK_SEED_OFFSET

EPISODES = 100
FRESH_SEED = 1_000_000  # episode k of a re-evaluation runs on an env seeded FRESH_SEED + k
FAIL_BELOW = 0.5  # an episode fails below half the expert's normalised return
POLICIES = ("policy.npz", BEST_POLICY)
FOLDER = "reevaluation"


def training_seeds(seed: int) -> set[int]:
    """The env seeds that making a run with ``seed`` uses (see the module's docstring)."""
    return {seed, seed + EVAL_SEED_OFFSET, seed + RECORD_SEED_OFFSET, seed + RECORD_SEED_OFFSET + 1,
            RANDOM_BASELINE_SEED, seed + WEAK_SEED_OFFSET}


def fresh_seeds(run_seed: int, episodes: int = EPISODES, first: int = FRESH_SEED) -> list[int]:
    """The seeds of the ``episodes`` re-evaluation episodes; refused if one of them is a seed the
    run's making used."""
    seeds = list(range(first, first + episodes))
    met = sorted(training_seeds(run_seed) & set(seeds))
    if met:
        raise ValueError(f"re-evaluation seeds {first}..{first + episodes - 1} meet seeds run seed {run_seed} "
                         f"trained or evaluated on ({met}): choose another first seed")
    return seeds


def record_path(bench_folder: str, run_folder: str, policy: str) -> str:
    """Where the re-evaluation of ``policy`` (a file name of ``POLICIES``) of ``run_folder`` is written."""
    run_folder = os.path.normpath(run_folder)
    env, name = os.path.basename(os.path.dirname(run_folder)), os.path.basename(run_folder)
    return os.path.join(bench_folder, FOLDER, env, f"{name}.{policy.removesuffix('.npz')}.json")


def is_current(record: dict | None, policy_sha256: str, episodes: int, first: int) -> bool:
    """Whether ``record`` scores the policy with that sha256 over those seeds."""
    return (isinstance(record, dict) and record.get("policy_sha256") == policy_sha256
            and record.get("episodes") == episodes and record.get("first_seed") == first)


def read_record(path: str) -> dict | None:
    """The record at ``path`` (None when absent or unreadable: it is then scored again)."""
    try:
        return read_json(path, "re-evaluation record") if os.path.exists(path) else None
    except (ValueError, OSError):
        return None


def current_record(bench_folder: str, run_folder: str, policy: str, episodes: int = EPISODES,
                   first: int = FRESH_SEED) -> dict | None:
    """The record of ``policy`` of ``run_folder`` if it scores today's file over those seeds, else None."""
    path = os.path.join(run_folder, policy)
    if not os.path.exists(path):
        return None
    record = read_record(record_path(bench_folder, run_folder, policy))
    return record if is_current(record, file_sha256(path), episodes, first) else None


def score_policy(env_id: str, policy, seeds: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """(returns, lengths) of the deterministic ``policy``, one episode per seed, each on its own env
    (``evaluate_policy`` with one episode)."""
    evs = [evaluate_policy(env_id, policy, 1, seed=s) for s in seeds]
    return np.array([e["mean_return"] for e in evs]), np.array([int(e["mean_length"]) for e in evs])


def same_acting_arrays(path: str, other: str) -> bool:
    """Whether the policy files ``path`` and ``other`` hold the same arrays (their metadata aside):
    then they act alike on every episode, and one scoring serves both."""
    a, b = read_npz(path, "policy file"), read_npz(other, "policy file")
    keys = set(a) - {"meta"}
    return keys == set(b) - {"meta"} and all(np.array_equal(a[k], b[k]) for k in keys)


def reevaluate_run(bench_folder: str, run_folder: str, policies=POLICIES, episodes: int = EPISODES,
                   first: int = FRESH_SEED) -> list[dict]:
    """Score ``policies`` of the finished run in ``run_folder`` on the fresh seeds and write each
    one's record as it finishes (a policy with the arrays of one of the run's policies scored before, here
    or in an earlier call, shares its episodes)."""
    summary = read_json(os.path.join(run_folder, "summary.json"), "summary.json")
    seeds = fresh_seeds(int(summary["seed"]), episodes, first)
    lo, hi = float(summary["random_return"]), float(summary["expert_return"])
    records: list[dict] = []
    for policy in policies:
        t0 = time.perf_counter()
        path = os.path.join(run_folder, policy)
        pol, meta = load_policy(path)
        env_id = meta.get("env_id") or summary["env"]
        scored = records + [r for r in (current_record(bench_folder, run_folder, p, episodes, first)
                                        for p in POLICIES if p != policy and p not in policies) if r]
        twin = next((r for r in scored if same_acting_arrays(path, os.path.join(run_folder, r["policy"]))), None)
        if twin is None:
            returns, lengths = score_policy(env_id, pol, seeds)
        else:
            returns, lengths = np.array(twin["returns"]), np.array(twin["lengths"])
        scores = [normalized_score(r, lo, hi) for r in returns]
        own = summary.get("best_normalized_score" if policy == BEST_POLICY else "final_normalized_score")
        record = {"run": portable_path(run_folder), "policy": policy, "policy_sha256": file_sha256(path),
                  "env": env_id, "seed": int(summary["seed"]), "first_seed": first, "episodes": episodes,
                  "returns": [float(r) for r in returns], "lengths": [int(n) for n in lengths],
                  "normalized_scores": [float(x) for x in scores],
                  "mean_return": float(returns.mean()), "std_return": float(returns.std()),
                  "normalized_score": normalized_score(float(returns.mean()), lo, hi),
                  "fail_below": FAIL_BELOW, "failure_rate": float(np.mean(np.asarray(scores) < FAIL_BELOW)),
                  "own_normalized_score": own, "random_return": lo, "expert_return": hi,
                  "same_episodes_as": None if twin is None else twin["policy"],
                  "seconds": time.perf_counter() - t0}
        out = record_path(bench_folder, run_folder, policy)
        os.makedirs(os.path.dirname(out), exist_ok=True)
        write_json(out, record)
        records.append(record)
    return records


def _job(args):
    return reevaluate_run(*args)


def reevaluate(bench_folder: str, run_folders: list[str], jobs: int = 1, episodes: int = EPISODES,
               first: int = FRESH_SEED, log=print, policies=POLICIES) -> list[dict]:
    """Score every policy of ``policies`` of ``run_folders`` that has no current record, ``jobs`` at a
    time (worker processes), logging each as it finishes; returns the records written. Every run's
    final policy comes first (the claims read those), then the best ones."""
    jobs = check_int("--jobs", jobs)
    have = [(f, p) for p in policies for f in run_folders if os.path.exists(os.path.join(f, p))]
    todo = [(bench_folder, f, (p,), episodes, first) for f, p in have
            if current_record(bench_folder, f, p, episodes, first) is None]
    n_todo, total = len(todo), len(have)
    log(f"re-evaluation: {n_todo} of {total} policies to score over {episodes} episodes "
        f"(seeds {first}..{first + episodes - 1}), {min(jobs, max(len(todo), 1))} at a time, the final policies first")
    done: list[dict] = []
    t0 = time.perf_counter()

    def report(records):
        done.extend(records)
        left = (time.perf_counter() - t0) / len(done) * (n_todo - len(done))
        for r in records:
            log(f"[{done.index(r) + 1}/{n_todo}] {r['run']} {r['policy']}: {r['normalized_score']:.3f} over "
                f"{r['episodes']} episodes (the run's own {_num(r['own_normalized_score'])}), failures "
                f"{r['failure_rate']:.0%}, {r['seconds']:.0f} s" + (f" (the episodes of {r['same_episodes_as']})"
                                                                    if r["same_episodes_as"] else "")
                + f"; about {left / 60:.0f} min left")

    if jobs == 1 or len(todo) <= 1:
        for t in todo:
            report(_job(t))
        return done
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"))
    try:
        for fut in as_completed([pool.submit(_job, t) for t in todo]):
            report(fut.result())
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return done


def _num(x) -> str:
    return "–" if x is None else f"{x:.3f}"
