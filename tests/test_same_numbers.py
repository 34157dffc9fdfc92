"""The default runs' numbers, kept: short Hopper runs of ``train`` (WDAIL and GAIL, default settings)
must write the very ``progress.csv`` rows and ``policy.npz`` arrays recorded in
``tests/data/same_numbers.npz``, bit for bit.

This is what lets the learning core be rewritten for speed or for reading (one Adam step over a flat
vector, a loop in one function) without changing a result: the committed benchmark stays valid only
while this test passes. The WDAIL run is 13 iterations, so it covers the critic's warm-up (10
iterations of 100 epochs), the observation statistics frozen after 10 iterations, an evaluation,
and three iterations of the regular critic schedule.

The file was recorded on this project's machines (x86_64, numpy's OpenBLAS, one BLAS thread). Another
BLAS or processor may round a matrix product differently in the last bit; to record the numbers of a
trusted checkout on such a machine, run this file with ``WDAIL_RECORD_SAME_NUMBERS=1`` and ``-n 0`` (it then
writes the file and fails, so a recording is never mistaken for a pass).
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from wdail_np.rl.files import read_csv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GOLDEN = os.path.join(ROOT, "tests", "data", "same_numbers.npz")
WALL_CLOCK = {"wall_seconds", "steps_per_second"}
RUNS = {
    # name: train's flags (every other setting is the default)
    "wdail": ["--algo", "wdail", "--env", "Hopper-v5", "--steps", str(13 * 2048), "--eval-every", str(12 * 2048),
              "--eval-episodes", "2", "--seed", "3"],
    "gail": ["--algo", "gail", "--env", "Hopper-v5", "--steps", str(3 * 2048), "--eval-every", str(3 * 2048),
             "--eval-episodes", "1", "--seed", "1"],
}


def run_arrays(name, out):
    """The run's numbers as arrays: progress.csv's columns (but the wall clock), policy.npz's arrays."""
    env = {**os.environ, "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
    r = subprocess.run([sys.executable, "-m", "wdail_np", "train", *RUNS[name], "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT, env=env, timeout=900)
    assert r.returncode == 0, r.stderr
    rows = read_csv(os.path.join(out, "progress.csv"))
    arrays = {}
    for col in rows[0]:
        if col in WALL_CLOCK:
            continue
        arrays[f"{name}/progress/{col}"] = np.array([np.nan if r[col] in ("", None) else float(r[col]) for r in rows])
    with np.load(os.path.join(out, "policy.npz"), allow_pickle=False) as z:
        for k in z.files:
            if k != "meta":  # the metadata names the code's commit, which changes with every commit
                arrays[f"{name}/policy/{k}"] = z[k]
    return arrays


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(RUNS))
def test_the_default_run_writes_the_recorded_numbers(name, tmp_path):
    got = run_arrays(name, tmp_path / name)
    if os.environ.get("WDAIL_RECORD_SAME_NUMBERS") == "1":
        old = {}
        if os.path.exists(GOLDEN):
            with np.load(GOLDEN, allow_pickle=False) as z:
                old = {k: z[k] for k in z.files if not k.startswith(f"{name}/")}
        os.makedirs(os.path.dirname(GOLDEN), exist_ok=True)
        tmp = GOLDEN + ".tmp.npz"
        np.savez(tmp, **old, **got)
        os.replace(tmp, GOLDEN)
        pytest.fail(f"recorded {name}'s numbers in {GOLDEN} (WDAIL_RECORD_SAME_NUMBERS=1): not a pass")
    with np.load(GOLDEN, allow_pickle=False) as z:
        want = {k: z[k] for k in z.files if k.startswith(f"{name}/")}
    assert want, f"{GOLDEN} holds no numbers for {name}"
    assert sorted(got) == sorted(want), f"other columns or arrays: {sorted(set(got) ^ set(want))}"
    differ = [k for k in sorted(want) if not np.array_equal(got[k], want[k], equal_nan=True)]
    assert not differ, ("the run's numbers changed, not bit for bit: " +
                        "; ".join(f"{k}: first difference at {int(np.argmax(~np.isclose(got[k], want[k], rtol=0, atol=0, equal_nan=True).ravel()))}"
                                  f", max |diff| {np.nanmax(np.abs(np.asarray(got[k], float) - np.asarray(want[k], float))):.3g}"
                                  for k in differ[:6]))


def test_the_recording_is_complete_and_finite():
    """The recorded file holds both runs, every number finite where a column is filled."""
    with np.load(GOLDEN, allow_pickle=False) as z:
        for name in RUNS:
            keys = [k for k in z.files if k.startswith(f"{name}/")]
            assert any("/policy/pi/W0" in k for k in keys) and any("/progress/iteration" in k for k in keys), name
            for k in keys:
                if "/policy/" in k:
                    assert np.all(np.isfinite(z[k])), k
            assert json.dumps(int(z[f"{name}/progress/iteration"][-1])) == str(13 if name == "wdail" else 3)
