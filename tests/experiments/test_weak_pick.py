"""The weak-pick file: demonstrations in the baselines layout with one much weaker episode."""
import json

import numpy as np
import pytest

from wdail_np.experiments.weak_pick import baselines_arrays, main, weak_pick_file
from wdail_np.imitation.demos import load_demos
from wdail_np.io.files import read_npz


def test_weak_pick_file_holds_three_expert_episodes_and_one_weak_one(tmp_path):
    out = str(tmp_path / "ip.npz")
    info = weak_pick_file("InvertedPendulum-v5", out, good=3, weak_frac=0.5, seed=1)
    rets = np.array(info["returns"])
    weak = info["weak_index"]
    assert len(rets) == 4 and rets[weak] <= 0.5 * np.delete(rets, weak).mean()
    assert np.all(np.delete(rets, weak) == 1000.0) and info["weak_sigma"] > 0
    a = read_npz(out)
    assert a["obs"].shape[:2] == a["acs"].shape[:2] == a["rews"].shape and "random_return_mean" not in a
    np.testing.assert_allclose(a["ep_rets"], rets)
    assert list(a["ep_lens"]) == info["lengths"]
    d = load_demos(out, num_trajs=4, env_id="InvertedPendulum-v5")
    assert d.num_trajs == 4 and len(d) == sum(info["lengths"]) and d.random_return is None
    np.testing.assert_allclose(np.sort(d.picked_returns), np.sort(rets))
    again = str(tmp_path / "again.npz")  # the same seed gives the same file
    assert weak_pick_file("InvertedPendulum-v5", again, good=3, weak_frac=0.5, seed=1) == {**info, "file": again}
    b = read_npz(again)
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_baselines_arrays_pad_shorter_episodes_and_record_their_lengths():
    eps = [{"obs": np.ones((L, 2)), "actions": np.ones((L, 1)), "rewards": np.arange(L, dtype=float)} for L in (3, 5)]
    a = baselines_arrays(eps)
    assert a["obs"].shape == (2, 5, 2) and list(a["ep_lens"]) == [3, 5]
    assert a["obs"][0, 3:].sum() == 0 and list(a["ep_rets"]) == [3.0, 10.0]


def test_weak_frac_outside_zero_one_is_refused(tmp_path):
    with pytest.raises(ValueError, match="--weak-frac"):
        weak_pick_file("InvertedPendulum-v5", str(tmp_path / "x.npz"), weak_frac=1.5)
    assert not (tmp_path / "x.npz").exists()


def test_command_prints_the_returns(tmp_path, capsys):
    assert main(["--env", "InvertedPendulum-v5", "--out", str(tmp_path / "w.npz"), "--good", "2"]) == 0
    assert '"returns"' in capsys.readouterr().out


def test_summarize_scores_against_the_file_and_against_its_good_episodes(tmp_path, capsys):
    run = tmp_path / "Hopper-v5" / "wdail-exp-n4-s0"
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"demos": "x.npz", "code_commit": "abc"}))
    (run / "summary.json").write_text(json.dumps({
        "env": "Hopper-v5", "seed": 0, "picked_returns": [3000.0, 1000.0, 3000.0, 3000.0], "random_return": 0.0,
        "final_eval_return": 2700.0, "best_eval_return": 3000.0, "final_normalized_score": 2700 / 2500,
        "best_normalized_score": 3000 / 2500}))
    assert main(["--summarize", str(tmp_path)]) == 0
    assert "| Hopper-v5 | 0 | 1000, 3000, 3000, 3000 | none | 0 | 1.08 | 1.20 | 0.90 | 1.00 |" in capsys.readouterr().out
    summary = json.loads((run / "summary.json").read_text())
    (run / "summary.json").write_text(json.dumps({**summary, "left_out_returns": [1000.0]}))  # made with the rule
    assert main(["--summarize", str(tmp_path)]) == 0
    assert "| Hopper-v5 | 0 | 1000, 3000, 3000, 3000 | 1000 | 0 | 1.08 |" in capsys.readouterr().out
    rows = json.load(open(tmp_path / "weak_pick.json"))["runs"]
    assert rows[0]["final_vs_good"] == pytest.approx(0.9) and rows[0]["weak_return"] == 1000.0
    assert (tmp_path / "weak_pick.md").read_text().startswith("# Demonstrations with one weak trajectory")
    with pytest.raises(ValueError, match="no finished run"):
        main(["--summarize", str(tmp_path / "empty")])
