"""--obs-norm: whether the observation statistics follow the learner for the whole run ('running')
or only its first 10 iterations ('frozen', the authors' code), from the command line to the record."""
import json

import numpy as np
import pytest

from wdail_np.cli import main as cli_main
from wdail_np.experiments.grids import EXPERIMENTS
from wdail_np.experiments.resume import saved_setting
from wdail_np.experiments.sweep import command_line, grid, grid_settings, sweep_main
from wdail_np.experiments.train import train_main
from wdail_np.imitation.config import DEFAULT_OBS_NORM, imitation_ppo, ImitationConfig, obs_norm_name, OBS_NORMS
from wdail_np.rl.training import load_checkpoint


def test_each_name_is_a_freeze_count_and_reads_back_from_a_record():
    assert OBS_NORMS == {"running": None, "frozen": 10}
    for name, after in OBS_NORMS.items():
        assert imitation_ppo(name).freeze_obs_norm_after == after and obs_norm_name(after) == name
        assert saved_setting({"algo": "wdail", "ppo": {"freeze_obs_norm_after": after}}, "obs_norm") == name
    assert obs_norm_name(3) == "frozen after 3 iterations"  # a count no name stands for is not passed off as one
    assert saved_setting({"algo": "bc", "ppo": {"freeze_obs_norm_after": 10}}, "obs_norm") is None
    assert ImitationConfig().ppo.freeze_obs_norm_after == OBS_NORMS[DEFAULT_OBS_NORM]
    with pytest.raises(ValueError, match="--obs-norm"):
        imitation_ppo("sideways")


def test_a_grid_passes_obs_norm_to_the_adversarial_runs_only(tmp_path):
    runs = dict(grid(["Hopper-v5"], ["wdail", "gail", "bc"], ["exp"], [1], [0], 1000, str(tmp_path), obs_norm="running"))
    flags = {f.rsplit("/", 1)[1]: a for f, a in runs.items()}
    assert flags["wdail-exp-n1-s0"][-2:] == ["--obs-norm", "running"] and flags["gail-n1-s0"][-2:] == ["--obs-norm", "running"]
    assert "--obs-norm" not in flags["bc-n1-s0"]
    assert grid_settings(flags["wdail-exp-n1-s0"])["obs_norm"] == "running"
    assert command_line(["Hopper-v5"], ["wdail"], ["exp"], [1], [0], 1000, 2, "o", obs_norm="frozen").endswith(
        "--obs-norm frozen")


def test_the_experiments_grids_pin_the_statistics_they_were_run_with():
    for exp in EXPERIMENTS.values():
        assert all(g["obs_norm"] == "frozen" for g in exp["grids"])
        assert all(c.endswith("--obs-norm frozen") for c in exp["commands"])


@pytest.mark.parametrize("argv, message", [
    (["--algo", "wdail", "--obs-norm", "sideways"], "--obs-norm"),
    (["--algo", "bc", "--obs-norm", "running"], "bc has no --obs-norm"),
])
def test_bad_obs_norm_is_refused_before_anything_is_written(tmp_path, capsys, argv, message):
    out = tmp_path / "run"
    try:
        code = cli_main(["train", "--env", "InvertedPendulum-v5", "--steps", "2048", "--out", str(out), *argv])
    except SystemExit as e:  # argparse refuses a name that is not a choice
        code = e.code
    assert code != 0 and message in capsys.readouterr().err and not out.exists()
    with pytest.raises(ValueError, match="--obs-norm"):  # the same check from Python
        train_main("wdail", "InvertedPendulum-v5", str(out), steps=2048, obs_norm="sideways")
    assert not out.exists()


def test_a_sweep_refuses_a_finished_run_made_with_the_other_statistics(tmp_path):
    out = tmp_path / "grid"
    with pytest.raises(ValueError, match="--obs-norm"):  # a name that is none, before any run starts
        sweep_main(["InvertedPendulum-v5"], ["wdail"], ["exp"], [1], [0], 2048, 1, str(out), obs_norm="sideways")
    assert not out.exists()
    _, argv = grid(["InvertedPendulum-v5"], ["wdail"], ["exp"], [1], [0], 2048, str(out), obs_norm="running")[0]
    (out / "InvertedPendulum-v5" / "wdail-exp-n1-s0").mkdir(parents=True)
    cfg = ImitationConfig(env_id="InvertedPendulum-v5", num_trajs=1, steps=2048, ppo=imitation_ppo("frozen")).to_dict()
    cfg["subsample"] = int(grid_settings(argv)["subsample"])
    (out / "InvertedPendulum-v5" / "wdail-exp-n1-s0" / "config.json").write_text(json.dumps(cfg))
    (out / "InvertedPendulum-v5" / "wdail-exp-n1-s0" / "summary.json").write_text("{}")
    with pytest.raises(ValueError, match="--obs-norm frozen \\(the grid has running\\)"):
        sweep_main(["InvertedPendulum-v5"], ["wdail"], ["exp"], [1], [0], 2048, 1, str(out), obs_norm="running")


@pytest.mark.slow
@pytest.mark.parametrize("obs_norm, frozen, updates", [("running", False, 12), ("frozen", True, 10)])
def test_obs_norm_reaches_the_statistics_and_the_record(tmp_path, capsys, obs_norm, frozen, updates):
    out = tmp_path / "run"
    assert cli_main(["train", "--algo", "wdail", "--env", "InvertedPendulum-v5", "--steps", str(12 * 2048),
                     "--eval-every", str(12 * 2048), "--eval-episodes", "1", "--obs-norm", obs_norm,
                     "--out", str(out)]) == 0
    assert json.load(open(out / "config.json"))["ppo"]["freeze_obs_norm_after"] == OBS_NORMS[obs_norm]
    state, _, _ = load_checkpoint(str(out / "checkpoint.npz"))
    norm = {k.rsplit("/", 1)[1]: v for k, v in state.items() if "obs_norm/" in k}
    assert bool(norm["frozen"]) == frozen
    assert np.isclose(float(norm["count"]), updates * 2048, atol=1e-3)  # the rollouts the statistics took in
    capsys.readouterr()
    other = "frozen" if obs_norm == "running" else "running"
    assert cli_main(["train", "--resume", str(out), "--obs-norm", other]) != 0  # a resume cannot change it
    err = capsys.readouterr().err
    assert "--obs-norm" in err and other in err, err
