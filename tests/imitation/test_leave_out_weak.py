"""Imitate the majority: a picked trajectory far weaker than the others is left out
(``demos.leave_out_weak``), said at the start of the run, recorded in the summary and the
checkpoint, and switched off with ``--leave-out-weak 0``."""
import json

import numpy as np
import pytest

from wdail_np import cli
from wdail_np.experiments.train import train_main
from wdail_np.experiments.weak_pick import baselines_arrays, shipped_episodes
from wdail_np.experiments.records import config_from_record, LEGACY
from wdail_np.imitation.config import ImitationConfig
from wdail_np.imitation.demos import (Demos, LEAVE_OUT_WEAK, leave_out_weak, load_demos, read_demo_file,
                                      shipped_demos_path, spread_warning, weak_picks, with_random_return)
from wdail_np.imitation.wdail import AdversarialImitation
from wdail_np.imitation.demos import demos_from_state


@pytest.mark.parametrize("returns, random, ratio, weak", [
    ([1046, 3704, 3709, 3712], 19, 0.5, [0]),          # a standing Hopper among hopping ones
    ([2608, 6239, 6136, 6301], -273, 0.5, [0]),        # 0.45 of the median above random
    ([3704, 1046, 3709, 3712], 19, 0.0, []),           # 0 keeps every pick
    ([3000, 2000, 3100, 3050], 0, 0.5, []),            # 0.66 of the median: kept
    ([100, 120, 3700, 3710], 0, 0.5, []),              # two of four is not a minority
    ([100, 120, 3700, 3710, 3720], 0, 0.5, [0, 1]),    # two of five is
    ([100, 3700], 0, 0.5, []),                         # with two picks there is no majority
    ([-300, -280, -290], -250, 0.5, []),               # no better than random: nothing to tell apart
    ([1046, 3704, 3709, 3712], None, 0.5, []),         # no random-policy return
    ([np.nan, 3704, 3709, 3712], 19, 0.5, []),
])
def test_weak_picks_rule(returns, random, ratio, weak):
    assert weak_picks(np.array(returns, float), random, ratio) == weak


def _demos(returns, pairs=(3, 4, 5, 6)):
    ids = np.concatenate([np.full(n, j) for j, n in enumerate(pairs)])
    obs = np.arange(ids.size, dtype=float)[:, None] * np.ones((1, 2))
    return Demos(obs=obs, actions=-obs[:, :1], traj_ids=ids, num_trajs=len(pairs), env_id="Hopper-v5",
                 expert_return=float(np.mean(returns)), random_return=0.0, picked=np.array([2, 5, 7, 9]),
                 picked_returns=np.array(returns, float))


def test_leave_out_weak_removes_exactly_the_weak_pairs_and_renumbers():
    d = _demos([3700.0, 1000.0, 3710.0, 3690.0])
    out = leave_out_weak(d)
    assert out.left_out == (1,) and out.left_out_returns == [1000.0] and out.num_trajs == 3
    keep = d.traj_ids != 1
    np.testing.assert_array_equal(out.obs, d.obs[keep])
    np.testing.assert_array_equal(out.actions, d.actions[keep])
    assert out.traj_ids.tolist() == [0] * 3 + [1] * 5 + [2] * 6
    np.testing.assert_array_equal(out.picked, d.picked)  # every pick is still named, with its return
    np.testing.assert_array_equal(out.picked_returns, d.picked_returns)
    assert leave_out_weak(d, 0.0) is d and leave_out_weak(_demos([3700.0, 3600.0, 3710.0, 3690.0])).left_out == ()
    assert LEAVE_OUT_WEAK == 0.5


def test_the_note_names_what_was_left_out():
    line = spread_warning(leave_out_weak(_demos([3700.0, 1000.0, 3710.0, 3690.0])))
    assert line.startswith("note: 1 of the 4 picked expert trajectories left out") and "1000" in line
    assert "3700, 3710, 3690" in line and "--leave-out-weak 0" in line
    kept = spread_warning(leave_out_weak(_demos([3700.0, 1000.0, 3710.0, 3690.0]), 0.0))
    assert kept.startswith("note: the 4 picked expert trajectories differ a lot") and "shown all of them" in kept


def test_config_default_legacy_and_range():
    assert ImitationConfig().leave_out_weak == 0.5
    old = ImitationConfig().to_dict()
    del old["leave_out_weak"]  # a run recorded before the rule kept every pick
    assert LEGACY["leave_out_weak"] == 0.0 and config_from_record(old).leave_out_weak == 0.0
    for bad in (-0.1, 1.5, float("nan"), "half", True):
        with pytest.raises(ValueError, match="leave_out_weak must be a finite number from 0 to 1"):
            ImitationConfig(leave_out_weak=bad)


@pytest.mark.parametrize("algo", ["wdail", "bc"])
def test_cli_names_a_bad_leave_out_weak(tmp_path, capsys, algo):
    code = cli.main(["train", "--algo", algo, "--env", "Hopper-v5", "--leave-out-weak", "2",
                     "--out", str(tmp_path / "run")])
    assert code != 0 and "--leave-out-weak must be a finite number from 0 to 1; got 2" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def _weak_file(path, weak_at=1):
    """Four shipped InvertedPendulum episodes (return 1000) in the baselines layout, one of them
    with its rewards cut to a tenth (the loader reads ``ep_rets``; the pairs stay the expert's)."""
    eps, _ = shipped_episodes("InvertedPendulum-v5", 4)
    eps[weak_at] = dict(eps[weak_at], rewards=eps[weak_at]["rewards"] * 0.1)
    np.savez(path, **baselines_arrays(eps))
    return str(path)


def test_the_trainer_and_its_checkpoint_keep_what_was_left_out(tmp_path):
    path = _weak_file(tmp_path / "weak.npz")
    cfg = ImitationConfig(env_id="InvertedPendulum-v5", demos=path, num_trajs=4, subsample=20, steps=2048)
    t = AdversarialImitation(cfg)
    t.close()
    assert t.demos.left_out == (1,) and t.demos.num_trajs == 3 and set(t.demos.traj_ids) == {0, 1, 2}
    back = demos_from_state(t.state_dict())
    assert back.left_out == (1,) and back.left_out_returns == pytest.approx([100.0])
    np.testing.assert_array_equal(back.obs, t.demos.obs)
    t0 = AdversarialImitation(ImitationConfig(env_id="InvertedPendulum-v5", demos=path, num_trajs=4, subsample=20,
                                              steps=2048, leave_out_weak=0.0))
    t0.close()
    assert t0.demos.left_out == () and len(t0.demos) > len(t.demos)
    # the same picks and offsets: the kept pairs are the full run's pairs without trajectory 1's
    np.testing.assert_array_equal(t.demos.obs, t0.demos.obs[t0.demos.traj_ids != 1])


@pytest.mark.parametrize("algo", ["bc", "wdail"])
def test_a_run_says_and_records_what_it_left_out(tmp_path, algo):
    path = _weak_file(tmp_path / "weak.npz", weak_at=2)
    lines = []
    kw = dict(steps=20) if algo == "bc" else dict(steps=2048, warmup_iters=1, eval_episodes=1)
    s = train_main(algo, "InvertedPendulum-v5", str(tmp_path / "run"), seed=0, demos=path, log=lines.append, **kw)
    assert any(l.startswith("note: 1 of the 4 picked expert trajectories left out") for l in lines)
    assert s["left_out_returns"] == pytest.approx([100.0])
    assert sorted(s["picked_returns"]) == pytest.approx([100.0, 1000.0, 1000.0, 1000.0])
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert cfg["leave_out_weak"] == 0.5
    assert cfg["num_expert_pairs"] == len(leave_out_weak(with_random_return(
        load_demos(path, 4, 20, np.random.default_rng(0)), "InvertedPendulum-v5")))


@pytest.mark.parametrize("env_id", ["HalfCheetah-v5", "Walker2d-v5", "Hopper-v5", "InvertedPendulum-v5"])
def test_no_pick_from_a_shipped_file_is_ever_left_out(env_id):
    """Every shipped run is the run it was before the rule: in no subset of a shipped file is a pick
    below half the median, since even the file's worst episode is above half its best (above random)."""
    a = read_demo_file(shipped_demos_path(env_id))
    r, rnd = a["ep_returns"], float(a["random_return_mean"])
    assert r.min() - rnd >= LEAVE_OUT_WEAK * (r.max() - rnd)
    assert weak_picks(r, rnd, LEAVE_OUT_WEAK) == []
