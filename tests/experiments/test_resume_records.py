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
