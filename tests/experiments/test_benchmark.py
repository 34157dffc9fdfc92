"""The default's benchmark (``experiments.benchmark``): it reads only finished runs made from the
shipped data, pools the tasks, writes its files and fills the README's marked blocks."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from wdail_np.experiments import benchmark as B
from wdail_np.imitation.config import DEFAULT_OBS_NORM
from wdail_np.rl.files import write_json

from test_results_io import fake_run as _fake_run  # the results tests' fake run folders (same folder, on sys.path)


TODAY = {"reward_input": "standardized", "leave_out_weak": 0.5, "obs_norm": DEFAULT_OBS_NORM}
FROZEN = {"obs_norm": "frozen"}  # --obs-norm frozen, the previous default (the candidates pin it)
LEGACY_FROZEN = {"obs_norm": None, "critic_norm_expert": False}  # the same, recorded before obs_norm existed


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
    demo = os.path.join(r, "demo_seeds", "seed-0")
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
    assert B.benchmark_main(root, readme=str(readme), log=lines.append) == 0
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
    assert B.benchmark_main(r, log=lines.append) == 0
    assert "6 of 6 runs finished" in lines and not any("missing" in line for line in lines)


def test_a_readme_without_the_blocks_is_refused_and_left_alone(root, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("no blocks here\n", encoding="utf-8")
    with pytest.raises(ValueError, match="has none of the blocks benchmark"):
        B.benchmark_main(root, readme=str(readme), log=lambda *a: None)
    assert readme.read_text(encoding="utf-8") == "no blocks here\n"


def test_a_candidate_is_read_from_its_own_folder_with_its_own_command(root):
    name = "robust_candidate_ce1"
    fake_run(os.path.join(root, name), "HalfCheetah-v5", "wdail", "exp", 4, 0, [0.4, 0.88],
             settings={"critic_epochs": 1, **FROZEN})
    fake_run(os.path.join(root, name), "HalfCheetah-v5", "wdail", "exp", 4, 1, [0.4, 0.5], settings=FROZEN)  # 5: left out
    fake_run(os.path.join(root, name), "HalfCheetah-v5", "wdail", "exp", 4, 2, [0.4, 0.6],
             settings={"critic_epochs": 1})  # today's statistics, not the frozen ones it was measured with: left out
    lines = []
    assert B.benchmark_main(root, log=lines.append, candidate=name) == 0
    saved = json.load(open(os.path.join(root, name, "benchmark.json")))
    assert saved["command"].endswith("--out wdail_np/results/robust_candidate_ce1 --critic-epochs 1 --obs-norm frozen")
    assert sorted(x["why"] for x in saved["left_out"]) == ["critic_epochs 5 (want 1)", "obs_norm frozen_critic_expert (want frozen)"]
    hc = next(c for c in saved["cells"] if (c["env"], c["num_trajs"]) == ("HalfCheetah-v5", 4))
    assert hc["scores"] == [0.88] and saved["demo_seeds"] == []  # the demo seeds belong to the default
    md = open(os.path.join(root, name, "benchmark.md")).read()
    assert md.startswith("# The candidate's benchmark") and "--critic-epochs 1, --obs-norm frozen (a candidate)" in md
    assert "read by `python -m wdail_np benchmark --candidate robust_candidate_ce1`" in md
    assert "every 20th expert pair (Walker2d every pair)" in md
    assert B.benchmark_main(root, log=lines.append, candidate="robust_candidate_sub1") == 0
    md = open(os.path.join(root, "robust_candidate_sub1", "benchmark.md")).read()
    assert "--subsample 1, --obs-norm frozen (a candidate)" in md and "every expert pair;" in md
    assert B.benchmark_command() == B.BENCHMARK["command"] and "--critic-epochs" not in B.BENCHMARK["command"]
    with pytest.raises(ValueError, match="not a candidate"):
        B.benchmark_main(root, log=lambda *a: None, candidate="robust_default_typo")
    with pytest.raises(ValueError, match="does not fill the README"):
        B.benchmark_main(root, readme="README.md", log=lambda *a: None, candidate=name)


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
    assert B.benchmark_command(name).endswith("--out wdail_np/results/robust_candidate_obsnorm --obs-norm running")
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
    assert B.benchmark_command(name).endswith("--out wdail_np/results/robust_candidate_obsexpert --obs-norm frozen_expert")
    assert B.benchmark_command(name).endswith("--obs-norm frozen_expert")


def test_the_former_default_is_read_from_its_own_folder_and_leaves_the_default(root):
    """Today's default is ``frozen_critic_expert``: a run made with the frozen statistics (the default
    until 2026-12-21) is not a run of it, and counts in ``robust_frozen`` only."""
    assert DEFAULT_OBS_NORM == "frozen_critic_expert" and B.candidate_config(B.FOLDER) == {}
    old = fake_run(os.path.join(root, B.FOLDER), "HalfCheetah-v5", "wdail", "exp", 1, 0, [0.4, 0.9], settings=FROZEN)
    assert B.off_default(old) == ["obs_norm frozen (want frozen_critic_expert)"]
    fake_run(os.path.join(root, "robust_frozen"), "HalfCheetah-v5", "wdail", "exp", 1, 0, [0.4, 0.9], settings=FROZEN)
    fake_run(os.path.join(root, "robust_frozen"), "HalfCheetah-v5", "wdail", "exp", 1, 1, [0.4, 0.7])  # today's: out
    os.makedirs(os.path.join(root, "robust_frozen", "demo_seeds"))
    os.rename(os.path.join(root, "demo_seeds", "seed-0"), os.path.join(root, "robust_frozen", "demo_seeds", "seed-0"))
    assert B.benchmark_main(root, log=lambda *a: None, candidate="robust_frozen") == 0
    saved = json.load(open(os.path.join(root, "robust_frozen", "benchmark.json")))
    hc = next(c for c in saved["cells"] if (c["env"], c["num_trajs"]) == ("HalfCheetah-v5", 1))
    assert hc["scores"] == [0.9] and [x["why"] for x in saved["left_out"]] == ["obs_norm frozen_critic_expert (want frozen)"]
    assert saved["command"].endswith("--out wdail_np/results/robust_frozen --obs-norm frozen")
    assert saved["demo_seeds"][0]["final"] == 0.96  # its own demo seeds
    md = open(os.path.join(root, "robust_frozen", "benchmark.md")).read()
    assert md.startswith("# The benchmark of the previous default")


@pytest.mark.parametrize("picked, counts", [
    ([3700.0, 3710.0, 3690.0, 3720.0], True),    # no pick is weak: the rule could not have touched the run
    ([1000.0, 3710.0, 3690.0, 3720.0], False),   # today's default would have left the 1000 out
    (None, False),                               # a summary that names no picks: not known, so not counted
])
def test_a_run_from_before_leave_out_weak_counts_where_the_rule_keeps_the_same_picks(tmp_path, picked, counts):
    out = os.path.join(str(tmp_path / "results"), B.FOLDER)
    folder = _fake_run(out, "Hopper-v5", "wdail", "exp", 4, 0, [0.5, 0.9],
                       settings={"reward_input": "standardized", "critic_norm_expert": True})  # before obs_norm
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
    assert B.benchmark_main(root, log=lines.append, algo="gail") == 0
    saved = json.load(open(os.path.join(out, "benchmark.json")))
    assert saved["command"] == B.BENCHMARK["command"].replace("--algos wdail", "--algos gail").replace(B.FOLDER, name)
    assert sorted(x["why"] for x in saved["left_out"]) == ["critic_epochs 7 (want 5)", "obs_norm frozen (want frozen_critic_expert)"]
    hop = next(c for c in saved["cells"] if (c["env"], c["num_trajs"]) == ("Hopper-v5", 4))
    assert hop["scores"] == [0.98, 0.91] and saved["demo_seeds"] == []
    md = open(os.path.join(out, "benchmark.md")).read()
    assert md.startswith("# The benchmark of GAIL with today's defaults\n") and "\nGAIL, default settings (" in md
    assert "WDAIL" not in md and "read by `python -m wdail_np benchmark --algo gail`" in md
    assert "2 of 30 runs finished" in lines[-1] and os.path.getsize(os.path.join(out, "benchmark.png")) > 0
    assert B.plot_title(name) == "GAIL default" and B.plot_title(B.FOLDER) == "WDAIL default"
    assert B.candidate_config(name) == {} and B.benchmark_runs(root)[("Hopper-v5", 4)] != []  # the default's own, untouched
    with pytest.raises(ValueError, match="leave --candidate out"):
        B.benchmark_main(root, log=lambda *a: None, algo="gail", candidate="robust_frozen")
    with pytest.raises(ValueError, match="the methods benchmarked are"):
        B.benchmark_main(root, log=lambda *a: None, algo="bc")
