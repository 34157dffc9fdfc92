"""The default's benchmark (``experiments.benchmark``): it reads only finished runs made from the
shipped data, pools the tasks, writes its files and fills the README's marked blocks."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from wdail_np.experiments import benchmark as B
from wdail_np.imitation.config import DEFAULT_OBS_NORM, ImitationConfig
from wdail_np.io.files import read_csv, write_csv, write_json

from test_results_io import fake_run as _fake_run  # the results tests' fake run folders (same folder, on sys.path)


TODAY = {"reward_input": "standardized", "leave_out_weak": 0.5, "obs_norm": DEFAULT_OBS_NORM,
         "num_envs": ImitationConfig().num_envs}
# the candidates' runs: one rollout stream, recorded before num_envs existed (None: the field is left out)
FROZEN = {"obs_norm": "frozen", "num_envs": None}  # --obs-norm frozen, the default before (the candidates pin it)
LEGACY_FROZEN = {"obs_norm": None, "critic_norm_expert": False, "num_envs": None}  # the same, recorded before obs_norm


def fake_run(*args, settings=None, **kw):
    """A fake run made with today's defaults (the fake record names only a few settings, and a record
    without ``reward_input``, ``leave_out_weak`` or ``obs_norm`` is a run from before it existed),
    plus ``settings`` (None: the field is left out)."""
    settings = {**TODAY, **(settings or {})}
    return _fake_run(*args, settings={k: v for k, v in settings.items() if v is not None}, **kw)


@pytest.fixture
def root(tmp_path):
    r = str(tmp_path / "results")
    out = os.path.join(r, B.FOLDER)
    for seed, score in enumerate([0.99, 0.97, 0.95]):
        fake_run(out, "Hopper-v5", "wdail", "exp", 4, seed, [0.5, score])
    fake_run(out, "Hopper-v5", "wdail", "exp", 4, 3, [0.2], finished=False)                      # unfinished
    fake_run(out, "Hopper-v5", "wdail", "exp", 4, 4, [0.5, 0.1], demos_sha256="0" * 64)          # another demo file
    fake_run(out, "Walker2d-v5", "wdail", "exp", 1, 0, [0.3, 0.7])
    fake_run(out, "Walker2d-v5", "wdail", "exp", 1, 1, [0.9, 0.9], settings={"critic_epochs": 7})  # not the default
    demo = os.path.join(r, B.FOLDER, "demo_seeds", "seed-0")
    os.makedirs(demo)
    write_json(os.path.join(demo, "summary.json"), {"seed": 0, "final_normalized_score": 0.96, "best_normalized_score": 1.0,
                                                    "env_steps": 598016, "wall_seconds": 600.0, "steps_per_second": 996.0})
    return r


def test_only_finished_runs_on_the_shipped_data_with_the_defaults_count(root):
    left_out = []
    cells = B.benchmark_runs(root, left_out=left_out)
    assert sorted((os.path.basename(f), why) for f, why in left_out) == [
        ("wdail-exp-n1-s1", "critic_epochs 7 (want 5)"), ("wdail-exp-n4-s4", "made from another demo file")]
    assert sorted(r.seed for r in cells[("Hopper-v5", 4)]) == [0, 1, 2]
    assert [r.final_score for r in cells[("Walker2d-v5", 1)]] == [0.7]
    assert cells[("HalfCheetah-v5", 4)] == []
    table = B.benchmark_table(cells, reps=200)
    hop = next(c for c in table["cells"] if (c["env"], c["num_trajs"]) == ("Hopper-v5", 4))
    assert hop["scores"] == [0.99, 0.97, 0.95] and np.isclose(hop["mean"], 0.97) and hop["share_at_least_0.8"] == 1.0
    pooled = {p["num_trajs"]: p for p in table["pooled"]}
    assert pooled[4]["tasks"] == ["Hopper-v5"] and pooled[1]["share_at_least_0.8"] == 0.0


def test_benchmark_main_writes_its_files_and_fills_the_readme(root, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- benchmark_done:start -->\nold\n<!-- benchmark_done:end -->\n"
                      "<!-- benchmark:start -->\nold table\n<!-- benchmark:end -->\n"
                      "<!-- demo_seeds:start -->\n<!-- demo_seeds:end -->\nend\n", encoding="utf-8")
    lines = []
    assert B.benchmark_main(root, readme=str(readme), log=lines.append, reps=200) == 0
    out = os.path.join(root, B.FOLDER)
    saved = json.load(open(os.path.join(out, "benchmark.json")))
    assert saved["demo_seeds"][0]["final"] == 0.96 and os.path.getsize(os.path.join(out, "benchmark.png")) > 0
    text = readme.read_text(encoding="utf-8")
    assert "**4 of 30 runs are done.**" in text and "old table" not in text
    assert "| Hopper-v5 | 4 | 3 | 0.99, 0.97, 0.95 | 0.97 |" in text
    assert "| 0 | 0.96 | 1.00 | 10.0 | 996 |" in text and text.startswith("intro\n") and text.endswith("end\n")
    assert any(line.startswith("filled") for line in lines)
    assert any(line.startswith("left out") and "critic_epochs 7 (want 5)" in line for line in lines)
    assert f"4 of 30 runs finished; missing ones: {B.BENCHMARK['command']}" in lines
    md = open(os.path.join(out, "benchmark.md")).read()
    assert "Finished runs left out (2)" in md and "wdail-exp-n1-s1` (critic_epochs 7 (want 5))" in md


def test_a_finished_benchmark_names_no_missing_runs(tmp_path, monkeypatch):
    monkeypatch.setitem(B.BENCHMARK, "seeds", (0,))
    r = str(tmp_path / "results")
    for env in B.BENCHMARK["envs"]:
        for n in B.BENCHMARK["num_trajs"]:
            fake_run(os.path.join(r, B.FOLDER), env, "wdail", "exp", n, 0, [0.5, 0.9])
    lines = []
    assert B.benchmark_main(r, log=lines.append, reps=200) == 0
    assert "6 of 6 runs finished" in lines and not any("missing" in line for line in lines)


def test_a_readme_without_the_blocks_is_refused_and_left_alone(root, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("no blocks here\n", encoding="utf-8")
    with pytest.raises(ValueError, match="has none of the blocks benchmark"):
        B.benchmark_main(root, readme=str(readme), log=lambda *a: None, reps=200)
    assert readme.read_text(encoding="utf-8") == "no blocks here\n"


def test_a_candidate_is_read_from_its_own_folder_with_its_own_command(root):
    name = "robust_candidate_ce1"
    fake_run(os.path.join(root, name), "HalfCheetah-v5", "wdail", "exp", 4, 0, [0.4, 0.88],
             settings={"critic_epochs": 1, **FROZEN})
    fake_run(os.path.join(root, name), "HalfCheetah-v5", "wdail", "exp", 4, 1, [0.4, 0.5], settings=FROZEN)  # 5: left out
    fake_run(os.path.join(root, name), "HalfCheetah-v5", "wdail", "exp", 4, 2, [0.4, 0.6],
             settings={"critic_epochs": 1})  # today's statistics, not the frozen ones it was measured with: left out
    lines = []
    assert B.benchmark_main(root, log=lines.append, candidate=name, reps=200) == 0
    saved = json.load(open(os.path.join(root, name, "benchmark.json")))
    assert saved["command"].endswith("--out wdail_np/results/robust_candidate_ce1 --critic-epochs 1 --obs-norm frozen --num-envs 1")
    assert sorted(x["why"] for x in saved["left_out"]) == ["critic_epochs 5 (want 1)",
                                                               "num_envs 2 (want 1); obs_norm frozen_critic_expert (want frozen)"]
    hc = next(c for c in saved["cells"] if (c["env"], c["num_trajs"]) == ("HalfCheetah-v5", 4))
    assert hc["scores"] == [0.88] and saved["demo_seeds"] == []  # the demo seeds belong to the default
    md = open(os.path.join(root, name, "benchmark.md")).read()
    assert md.startswith("# The candidate's benchmark") and "--critic-epochs 1, --obs-norm frozen, --num-envs 1 (a candidate)" in md
    assert "read by `python -m wdail_np benchmark --candidate robust_candidate_ce1`" in md
    assert "every 20th expert pair (Walker2d every pair)" in md
    assert B.benchmark_main(root, log=lines.append, candidate="robust_candidate_sub1", reps=200) == 0
    md = open(os.path.join(root, "robust_candidate_sub1", "benchmark.md")).read()
    assert "--subsample 1, --obs-norm frozen, --num-envs 1 (a candidate)" in md and "every expert pair;" in md
    assert B.benchmark_command() == B.BENCHMARK["command"] and "--critic-epochs" not in B.BENCHMARK["command"]
    with pytest.raises(ValueError, match="not a candidate"):
        B.benchmark_main(root, log=lambda *a: None, candidate="robust_default_typo", reps=200)
    with pytest.raises(ValueError, match="does not fill the README"):
        B.benchmark_main(root, readme="README.md", log=lambda *a: None, candidate=name, reps=200)


def test_the_observation_statistics_candidate_counts_only_runs_with_running_statistics(root):
    name = "robust_candidate_obsnorm"
    running = {"ppo": {"freeze_obs_norm_after": None, "norm_reward": True}, **LEGACY_FROZEN}  # a record from before obs_norm
    fake_run(os.path.join(root, name), "HalfCheetah-v5", "wdail", "exp", 4, 0, [0.4, 0.93], settings=running)
    fake_run(os.path.join(root, name), "HalfCheetah-v5", "wdail", "exp", 4, 1, [0.4, 0.5], settings=LEGACY_FROZEN)  # frozen
    left_out = []
    cells = B.benchmark_runs(root, folder=name, left_out=left_out)
    assert [r.final_score for r in cells[("HalfCheetah-v5", 4)]] == [0.93]
    assert [why for _, why in left_out] == ["obs_norm frozen (want running)"]
    ce1 = B.candidate_config("robust_candidate_ce1")
    assert B.candidate_config(name)["obs_norm"] == "running" and ce1["critic_epochs"] == 1
    assert ce1["obs_norm"] == "frozen"
    assert B.benchmark_command(name).endswith("--out wdail_np/results/robust_candidate_obsnorm --obs-norm running --num-envs 1")
    assert B.off_default(os.path.join(root, B.FOLDER, "Hopper-v5", "wdail-exp-n4-s0")) == []  # today's default


def test_the_expert_statistics_candidate_counts_only_runs_that_took_in_the_expert(root):
    name = "robust_candidate_obsexpert"
    fake_run(os.path.join(root, name), "Hopper-v5", "wdail", "exp", 4, 0, [0.4, 0.99], settings={"obs_norm_expert": True, **LEGACY_FROZEN})
    fake_run(os.path.join(root, name), "Hopper-v5", "wdail", "exp", 4, 1, [0.4, 0.5], settings=LEGACY_FROZEN)  # no field: from before
    left_out = []
    cells = B.benchmark_runs(root, folder=name, left_out=left_out)
    assert [r.final_score for r in cells[("Hopper-v5", 4)]] == [0.99]
    assert [why for _, why in left_out] == ["obs_norm frozen (want frozen_expert)"]
    assert B.candidate_config(name)["obs_norm"] == "frozen_expert"
    assert B.benchmark_command(name).endswith("--out wdail_np/results/robust_candidate_obsexpert --obs-norm frozen_expert --num-envs 1")


def test_the_former_default_is_read_from_its_own_folder_and_leaves_the_default(root):
    """Today's default is ``frozen_critic_expert``: a run made with the frozen statistics (the default
    until 2026-12-21) is not a run of it, and counts in ``robust_frozen`` only."""
    assert DEFAULT_OBS_NORM == "frozen_critic_expert" and B.candidate_config(B.FOLDER) == {}
    old = fake_run(os.path.join(root, B.FOLDER), "HalfCheetah-v5", "wdail", "exp", 1, 0, [0.4, 0.9], settings=FROZEN)
    assert B.off_default(old) == ["num_envs 1 (want 2)", "obs_norm frozen (want frozen_critic_expert)"]
    fake_run(os.path.join(root, "robust_frozen"), "HalfCheetah-v5", "wdail", "exp", 1, 0, [0.4, 0.9], settings=FROZEN)
    fake_run(os.path.join(root, "robust_frozen"), "HalfCheetah-v5", "wdail", "exp", 1, 1, [0.4, 0.7])  # today's: out
    os.makedirs(os.path.join(root, "robust_frozen", "demo_seeds"))
    os.rename(os.path.join(root, B.FOLDER, "demo_seeds", "seed-0"), os.path.join(root, "robust_frozen", "demo_seeds", "seed-0"))
    assert B.benchmark_main(root, log=lambda *a: None, candidate="robust_frozen", reps=200) == 0
    saved = json.load(open(os.path.join(root, "robust_frozen", "benchmark.json")))
    hc = next(c for c in saved["cells"] if (c["env"], c["num_trajs"]) == ("HalfCheetah-v5", 1))
    assert hc["scores"] == [0.9] and [x["why"] for x in saved["left_out"]] == ["num_envs 2 (want 1); obs_norm frozen_critic_expert (want frozen)"]
    assert saved["command"].endswith("--out wdail_np/results/robust_frozen --obs-norm frozen --num-envs 1")
    assert saved["demo_seeds"][0]["final"] == 0.96  # its own demo seeds
    md = open(os.path.join(root, "robust_frozen", "benchmark.md")).read()
    assert md.startswith("# The benchmark of the default before that")


@pytest.mark.parametrize("picked, counts", [
    ([3700.0, 3710.0, 3690.0, 3720.0], True),    # no pick is weak: the rule could not have touched the run
    ([1000.0, 3710.0, 3690.0, 3720.0], False),   # today's default would have left the 1000 out
    (None, False),                               # a summary that names no picks: not known, so not counted
])
def test_a_run_from_before_leave_out_weak_counts_where_the_rule_keeps_the_same_picks(tmp_path, picked, counts):
    out = os.path.join(str(tmp_path / "results"), B.FOLDER)
    folder = _fake_run(out, "Hopper-v5", "wdail", "exp", 4, 0, [0.5, 0.9],
                       settings={"reward_input": "standardized", "critic_norm_expert": True,  # before obs_norm
                                 "num_envs": ImitationConfig().num_envs})
    if picked is not None:
        with open(os.path.join(folder, "summary.json")) as f:
            s = json.load(f)
        write_json(os.path.join(folder, "summary.json"), {**s, "picked_returns": picked, "random_return": 19.0})
    assert B.off_default(folder) == ([] if counts else ["leave_out_weak 0.0 (want 0.5)"])


def test_gails_benchmark_is_the_same_grid_with_gail_and_todays_defaults(root):
    """``benchmark --algo gail`` reads ``gail_default``: the default's grid with GAIL for WDAIL, no
    other option, so a GAIL run off today's defaults (or a WDAIL run in its folder) does not count."""
    name = B.ALGO_FOLDERS["gail"]
    out = os.path.join(root, name)
    gail = {"reward_shape": "gail"}  # what train records for GAIL
    for seed, score in enumerate([0.98, 0.91]):
        fake_run(out, "Hopper-v5", "gail", None, 4, seed, [0.4, score], settings=gail)
    fake_run(out, "Hopper-v5", "gail", None, 4, 2, [0.4, 0.3], settings={**gail, "critic_epochs": 7})  # off the default
    fake_run(out, "Hopper-v5", "gail", None, 4, 3, [0.4, 0.5], settings={**gail, **LEGACY_FROZEN})  # the old statistics
    fake_run(out, "Hopper-v5", "wdail", "exp", 4, 4, [0.4, 0.99])  # not a cell of GAIL's grid
    lines = []
    assert B.benchmark_main(root, log=lines.append, algo="gail", reps=200) == 0
    saved = json.load(open(os.path.join(out, "benchmark.json")))
    assert saved["command"] == B.BENCHMARK["command"].replace("--algos wdail", "--algos gail").replace(B.FOLDER, name)
    assert sorted(x["why"] for x in saved["left_out"]) == ["critic_epochs 7 (want 5)",
                                                               "num_envs 1 (want 2); obs_norm frozen (want frozen_critic_expert)"]
    hop = next(c for c in saved["cells"] if (c["env"], c["num_trajs"]) == ("Hopper-v5", 4))
    assert hop["scores"] == [0.98, 0.91] and saved["demo_seeds"] == []
    md = open(os.path.join(out, "benchmark.md")).read()
    assert md.startswith("# The benchmark of GAIL with today's defaults\n") and "\nGAIL, default settings (" in md
    assert md.count("WDAIL") == 1 and "read by `python -m wdail_np benchmark --algo gail`" in md
    assert f"WDAIL and GAIL side by side, with the paper's claims about them: `wdail_np/results/{B.FOLDER}/benchmark.md`" in md
    assert "2 of 30 runs finished" in lines[-1] and os.path.getsize(os.path.join(out, "benchmark.png")) > 0
    assert B.plot_title(name) == "GAIL default" and B.plot_title(B.FOLDER) == "WDAIL default"
    assert B.candidate_config(name) == {} and B.benchmark_runs(root)[("Hopper-v5", 4)] != []  # the default's own, untouched
    with pytest.raises(ValueError, match="leave --candidate out"):
        B.benchmark_main(root, log=lambda *a: None, algo="gail", candidate="robust_frozen", reps=200)
    with pytest.raises(ValueError, match="the methods benchmarked are"):
        B.benchmark_main(root, log=lambda *a: None, algo="bc", reps=200)


def with_walls(folder, seconds_per_eval=60.0):
    """The run's progress.csv with a wall time at every row (``seconds_per_eval`` per evaluation)."""
    path = os.path.join(folder, "progress.csv")
    rows = read_csv(path)
    for i, r in enumerate(rows):
        r["wall_seconds"] = seconds_per_eval * (i // 2 + 1)
    write_csv(path, rows)
    return folder


def test_the_time_to_expert_is_the_first_evaluation_at_09_and_never_counts_as_the_budget(root):
    out = os.path.join(root, B.FOLDER)
    for seed, scores in enumerate([[0.95], [0.5, 0.92], [0.5, 0.5, 0.91], [0.2, 0.3]]):
        with_walls(fake_run(out, "Hopper-v5", "wdail", "exp", 1, seed, scores))
    cells = B.benchmark_runs(root)
    t = B.benchmark_table(cells, reps=200)
    hop = next(c for c in t["cells"] if (c["env"], c["num_trajs"]) == ("Hopper-v5", 1))["time_to_expert"]
    assert hop["steps"] == [50_000, 100_000, 150_000, None] and hop["never"] == 1
    assert hop["steps_iqm"] == 125_000  # the middle two of 50k, 100k, 150k and the budget 1M
    assert hop["wall_seconds"] == [60.0, 120.0, 180.0, None] and hop["wall_seconds_iqm"] == 120.0  # never: its last, 120 s
    walker = next(c for c in t["cells"] if (c["env"], c["num_trajs"]) == ("Walker2d-v5", 1))["time_to_expert"]
    assert walker["steps"] == [None] and walker["wall_seconds_iqm"] is None  # no wall time recorded: no IQM of it
    assert B.benchmark_main(root, log=lambda *a: None, reps=200) == 0
    md = open(os.path.join(out, "benchmark.md")).read()
    assert "| Hopper-v5 | 1 | 4 | 50k, 100k, 150k, never | **125k** [" in md and "| 1 of 4 | 1, 2, 3, never | **2** [" in md
    assert "counts as its budget in the IQM" in md and os.path.getsize(os.path.join(out, "time_to_expert.png")) > 0


def fresh(root, folder, env, n, seed, score, failures=0.0, policy="policy.npz", sha=None):
    """A re-evaluation record of the run's ``policy`` (a placeholder policy file is written when it has none)."""
    from wdail_np.experiments import reevaluate as RV
    from wdail_np.experiments.provenance import file_sha256
    run = os.path.join(root, folder, env, f"{'wdail-exp' if folder == B.FOLDER else 'gail'}-n{n}-s{seed}")
    path = os.path.join(run, policy)
    if not os.path.exists(path):
        with open(path, "wb") as f:
            f.write(f"{policy} {seed}".encode())
    rec = {"policy": policy, "policy_sha256": sha or file_sha256(path), "episodes": RV.EPISODES,
           "first_seed": RV.FRESH_SEED, "normalized_score": score, "failure_rate": failures}
    os.makedirs(os.path.dirname(RV.record_path(os.path.join(root, folder), run, policy)), exist_ok=True)
    write_json(RV.record_path(os.path.join(root, folder), run, policy), rec)


def test_the_100_episode_scores_stand_beside_the_runs_own_and_make_the_robustness_statement(root):
    for seed, score, fails in [(0, 0.99, 0.0), (1, 0.98, 0.0), (2, 0.75, 0.2)]:
        fresh(root, B.FOLDER, "Hopper-v5", 4, seed, score, fails)
    fresh(root, B.FOLDER, "Hopper-v5", 4, 0, 0.97, policy="policy_best.npz")
    fresh(root, B.FOLDER, "Hopper-v5", 4, 1, 0.1, policy="policy_best.npz", sha="0" * 64)  # another file's: stale
    assert B.benchmark_main(root, log=lambda *a: None, reps=200) == 0
    saved = json.load(open(os.path.join(root, B.FOLDER, "benchmark.json")))
    hop = next(c for c in saved["cells"] if (c["env"], c["num_trajs"]) == ("Hopper-v5", 4))
    assert hop["scores"] == [0.99, 0.97, 0.95]  # the runs' own, as before
    assert hop["fresh"]["scores"] == [0.99, 0.98, 0.75] and hop["fresh"]["best_scores"] == [0.97, None, None]
    assert hop["fresh"]["share_at_least_0.8"] == 2 / 3 and saved["fresh_first_seed"] == 1_000_000
    md = open(os.path.join(root, B.FOLDER, "benchmark.md")).read()
    assert "| Hopper-v5 | 4 | 3 of 3 | 0.99 → 0.99 (0 %), 0.97 → 0.98 (0 %), 0.95 → 0.75 (20 %) | **" in md
    assert "| 2 of 3 | 0.97 (0 %), – (–), – (–) |" in md and "| Walker2d-v5 | 1 | 0 of 1 | not scored yet |" in md
    assert "| HalfCheetah-v5 | 4 | 0 of 0 | not run yet |" in md
    assert ("2 of 3 re-scored runs have a final policy scoring ≥ 0.8; below 0.8: Hopper-v5 4 traj seed 2 (0.75). "
            "Failure rate (episodes below 0.5 normalised): above 0 in 1 run(s), at most 20 % (Hopper-v5 4 traj seed 2). "
            "1 of the 4 runs are not re-scored yet.") in md


def test_wdail_and_gail_side_by_side_and_the_claims_read_from_the_table(root):
    gail = {"reward_shape": "gail"}
    out = os.path.join(root, B.GAIL_FOLDER)
    for seed, score in enumerate([0.6, 0.5, 0.55]):  # WDAIL's 0.99, 0.97, 0.95: WDAIL higher
        fake_run(out, "Hopper-v5", "gail", None, 4, seed, [0.4, score], settings=gail)
    for seed, score in enumerate([0.99, 0.98]):  # WDAIL's 0.7: GAIL higher
        fake_run(out, "Walker2d-v5", "gail", None, 1, seed, [0.95, score], settings=gail)
    assert B.benchmark_main(root, log=lambda *a: None, reps=200) == 0
    saved = json.load(open(os.path.join(root, B.FOLDER, "benchmark.json")))
    rows = {(r["env"], r["num_trajs"]): r for r in saved["comparison"]["cells"]}
    hop, walker = rows[("Hopper-v5", 4)], rows[("Walker2d-v5", 1)]
    assert hop["verdict"] == "WDAIL higher" and hop["score"] == "own 10 episodes" and hop["n_gail"] == 3
    assert np.isclose(hop["diff"], 0.97 - 0.55) and walker["verdict"] == "GAIL higher"
    assert walker["gail_time"]["steps"] == [50_000, 50_000] and walker["wdail_time"]["never"] == 1
    assert "score" not in rows[("HalfCheetah-v5", 4)] and saved["comparison"]["gail_runs"] == 5
    md = open(os.path.join(root, B.FOLDER, "benchmark.md")).read()
    assert "## WDAIL and GAIL side by side" in md and "GAIL 5 of 30" in md
    assert "| Hopper-v5 | 4 | 3 / 3 | own 10 episodes | **0.97** [" in md and "(WDAIL higher) |" in md
    assert "the data contradict it where GAIL's IQM is higher beyond the 95 % interval of the difference: Walker2d-v5 1" in md
    assert "(GAIL ahead by at most 0.285 of the expert's normalised score)" in md
    assert "GAIL's grid is partial (5 of 30 runs)" in md
    assert "WDAIL: 3 of 4 runs reach ≥ 0.9 within the budget (never: Walker2d-v5 1 traj seed 0)" in md
    assert "GAIL: 2 of 5 runs reach ≥ 0.9 within the budget (never: Hopper-v5 4 traj seed 0; " in md
    assert os.path.getsize(os.path.join(root, B.FOLDER, "comparison.png")) > 0
    for seed in range(3):  # every run of both methods in the cell scored on fresh episodes: the cell reads those
        fresh(root, B.FOLDER, "Hopper-v5", 4, seed, 0.5)
        fresh(root, B.GAIL_FOLDER, "Hopper-v5", 4, seed, 0.9)
    cells = {name: B.benchmark_runs(root, name) for name in (B.FOLDER, B.GAIL_FOLDER)}
    recs = {name: B.fresh_records(os.path.join(root, name), [r for rs in c.values() for r in rs]) for name, c in cells.items()}
    comp = B.compare(cells[B.FOLDER], recs[B.FOLDER], cells[B.GAIL_FOLDER], recs[B.GAIL_FOLDER], 30, reps=200)
    hop = next(r for r in comp["cells"] if (r["env"], r["num_trajs"]) == ("Hopper-v5", 4))
    assert hop["score"] == "100 episodes" and hop["verdict"] == "GAIL higher" and np.isclose(hop["diff"], -0.4)


def test_the_benchmark_command_passes_reevaluate_and_jobs(monkeypatch):
    from wdail_np import cli
    seen = {}
    monkeypatch.setattr(cli, "benchmark_main", lambda **kw: seen.update(kw) or 0)
    args = cli.build_parser().parse_args(["benchmark", "--algo", "gail", "--reevaluate", "--jobs", "2"])
    assert args.func(args) == 0
    assert seen == {"readme": None, "candidate": None, "algo": "gail", "reevaluate": True, "jobs": 2}
    args = cli.build_parser().parse_args(["benchmark"])
    assert args.func(args) == 0 and seen["reevaluate"] is False and seen["jobs"] == 1  # reads only: trains and scores nothing
