"""--critic-epochs: the number of critic passes per iteration, from the command line to the record."""
import csv
import json
import os

import pytest

from wdail_np.cli import main as cli_main
from wdail_np.experiments.resume import saved_setting
from wdail_np.experiments.sweep import command_line, grid, grid_settings, sweep_main


def test_a_grid_passes_critic_epochs_to_the_adversarial_runs_only(tmp_path):
    runs = dict(grid(["Hopper-v5"], ["wdail", "gail", "bc"], ["exp"], [1], [0], 1000, str(tmp_path), critic_epochs=1))
    flags = {os.path.basename(f): a for f, a in runs.items()}
    assert flags["wdail-exp-n1-s0"][-2:] == ["--critic-epochs", "1"] and flags["gail-n1-s0"][-2:] == ["--critic-epochs", "1"]
    assert "--critic-epochs" not in flags["bc-n1-s0"]
    assert grid_settings(flags["wdail-exp-n1-s0"])["critic_epochs"] == 1  # compared as a number with a saved run
    assert command_line(["Hopper-v5"], ["wdail"], ["exp"], [1], [0], 1000, 2, "o", critic_epochs=1).endswith(
        "--critic-epochs 1")
    assert saved_setting({"algo": "wdail"}, "critic_epochs") == 5  # a run that recorded none had the default


@pytest.mark.parametrize("argv, message", [
    (["--algo", "wdail", "--critic-epochs", "-1"], "--critic-epochs"),
    (["--algo", "bc", "--critic-epochs", "1"], "bc has no --critic-epochs"),
])
def test_bad_critic_epochs_are_refused_before_anything_is_written(tmp_path, capsys, argv, message):
    out = tmp_path / "run"
    code = cli_main(["train", "--env", "InvertedPendulum-v5", "--steps", "2048", "--out", str(out), *argv])
    assert code != 0 and message in capsys.readouterr().err and not out.exists()


def test_a_sweep_refuses_bad_critic_epochs_before_any_run_starts(tmp_path, capsys):
    out = tmp_path / "grid"
    assert cli_main(["sweep", "--envs", "InvertedPendulum-v5", "--algos", "wdail", "--steps", "2048",
                     "--critic-epochs", "-1", "--out", str(out)]) != 0
    assert "--critic-epochs" in capsys.readouterr().err and not out.exists()
    with pytest.raises(ValueError, match="--critic-epochs"):  # the same check from Python
        sweep_main(["InvertedPendulum-v5"], ["wdail"], ["exp"], [1], [0], 2048, 1, str(out), critic_epochs=-1)
    assert not out.exists()


@pytest.mark.slow
def test_critic_epochs_reach_the_loop_and_the_record(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli_main(["train", "--algo", "wdail", "--env", "InvertedPendulum-v5", "--steps", str(12 * 2048),
                     "--eval-every", str(12 * 2048), "--eval-episodes", "1", "--critic-epochs", "2",
                     "--out", str(out)]) == 0
    assert json.load(open(out / "config.json"))["critic_epochs"] == 2
    epochs = [int(r["critic_epochs"]) for r in csv.DictReader(open(out / "progress.csv"))]
    assert epochs == [100] * 10 + [2] * 2  # the warm-up's 100 passes, then the setting
    capsys.readouterr()
    assert cli_main(["train", "--resume", str(out), "--critic-epochs", "3"]) != 0  # a resume cannot change it
    err = capsys.readouterr().err
    assert "--critic-epochs" in err and "3" in err, err
