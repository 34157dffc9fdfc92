"""A hand-edited run record on --resume is a one-line refusal (found by the fuzz test)."""
import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.mark.slow
@pytest.mark.parametrize("value", [-1, None, ["x"]])
def test_bc_resume_with_a_retyped_demos_field_is_refused(tmp_path, value):
    out = str(tmp_path / "bc")
    run = lambda *a: subprocess.run([sys.executable, "-m", "wdail_np", *a], capture_output=True, text=True, cwd=ROOT)
    assert run("train", "--algo", "bc", "--env", "InvertedPendulum-v5", "--steps", "20", "--out", out).returncode == 0
    os.remove(os.path.join(out, "summary.json"))  # an unfinished BC run
    cfg = json.load(open(os.path.join(out, "config.json")))
    cfg["demos"] = value
    json.dump(cfg, open(os.path.join(out, "config.json"), "w"))
    before = {f: open(os.path.join(out, f), "rb").read() for f in os.listdir(out)}
    r = run("train", "--resume", out)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith("error: --resume")
    assert {f: open(os.path.join(out, f), "rb").read() for f in os.listdir(out)} == before


@pytest.mark.parametrize("algo", ["bc", "wdail"])
def test_resume_with_a_negative_seed_in_the_record_names_the_file_and_the_field(tmp_path, capsys, algo):
    """Found by the fuzz test: seed -1 is an int, so the type check passed it, and the Generator's
    'expected non-negative integer' named neither the file nor the field."""
    from wdail_np.cli import main as cli_main
    out = tmp_path / algo
    steps = ["--steps", "20"] if algo == "bc" else ["--steps", "2048", "--eval-every", "2048"]
    assert cli_main(["train", "--algo", algo, "--env", "InvertedPendulum-v5", *steps, "--eval-episodes", "1",
                     "--out", str(out)]) == 0
    (out / "summary.json").unlink()  # an unfinished run
    cfg = json.loads((out / "config.json").read_text())
    (out / "config.json").write_text(json.dumps({**cfg, "seed": -1}))
    before = {f: (out / f).read_bytes() for f in os.listdir(out)}
    capsys.readouterr()
    assert cli_main(["train", "--resume", str(out)]) == 2
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert "config.json" in line and "seed must be a whole number from 0" in line and "got -1" in line, line
    assert {f: (out / f).read_bytes() for f in os.listdir(out)} == before


@pytest.mark.parametrize("edit, words", [
    (("subsample", 0), "subsample must be a positive integer; got 0"),
    (("num_trajs", -3), "num_trajs must be a positive integer; got -3"),
    (("bc", "lr", 0), "BCConfig.lr must be a positive finite number; got 0"),
    (("bc", "val_fraction", 1e300), "BCConfig.val_fraction must be in [0, 1)"),
    (("bc", "activation", "x"), "BCConfig.activation must be one of"),
    (("bc", None, {}), "a bc run's record needs bc.hidden, bc.activation, bc.lr"),
])
def test_bc_resume_with_an_out_of_range_setting_names_the_file(tmp_path, capsys, edit, words):
    """Found by the fuzz test: values of the right type but out of range reached the demos or
    BCConfig, whose refusal named neither the file nor the folder."""
    from wdail_np.cli import main as cli_main
    out = tmp_path / "bc"
    assert cli_main(["train", "--algo", "bc", "--env", "InvertedPendulum-v5", "--steps", "20", "--eval-episodes", "1",
                     "--out", str(out)]) == 0
    (out / "summary.json").unlink()  # an unfinished run
    cfg = json.loads((out / "config.json").read_text())
    if edit[1] is None:
        cfg["bc"] = edit[2]
    elif edit[0] == "bc":
        cfg["bc"][edit[1]] = edit[2]
    else:
        cfg[edit[0]] = edit[1]
    (out / "config.json").write_text(json.dumps(cfg))
    before = {f: (out / f).read_bytes() for f in os.listdir(out)}
    capsys.readouterr()
    assert cli_main(["train", "--resume", str(out)]) == 2
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert "config.json" in line and words in line, line
    assert {f: (out / f).read_bytes() for f in os.listdir(out)} == before
