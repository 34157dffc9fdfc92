"""Same numbers: does a short default run still write the numbers it wrote before?

Two short Hopper runs of ``train`` (WDAIL and GAIL, two PPO iterations each, so the WDAIL run covers
the critic's warm-up, a PPO update on the shaped reward and an evaluation) are read back as arrays:
every column of ``progress.csv`` but the wall clock, and every array of ``policy.npz``. Two readings
are compared by :func:`spread`, the largest difference of any array relative to that array's
largest magnitude.

The runs use the default settings but one, ``CHECKED``: the critic computes in float64, not float32.
PPO's 320 Adam steps per iteration amplify a difference in the rewards about a thousandfold, so a
critic that rounds to float32 (relative 1e-7) makes another machine's run differ by 1e-4 after one
iteration and by O(1) after two, as much as a real change does. With the critic in float64 another
processor, BLAS kernel or numpy build moves the numbers by about 1e-10, and a real change (one
setting moved by 0.1 %) by more than 0.1: the tolerance ``RTOL`` sits between them with orders of
magnitude to spare on both sides (``machines`` measures both).

Three uses:

- the test suite (``tests/test_same_numbers.py``) compares a run with ``tests/data/same_numbers.npz``
  within ``RTOL``;
- a developer's bit-for-bit guard while refactoring, on one machine::

      python -m wdail_np.experiments.same_numbers record   # before the change
      python -m wdail_np.experiments.same_numbers check    # after: exit 0 only if bit for bit

  (the reading goes to ``.same_numbers.npz`` at the repository's top, which git ignores: it holds
  one machine's last bits and means nothing on another);
- ``machines``: the short runs under every OpenBLAS kernel and numpy CPU-dispatch level this
  processor can stand in for, next to runs with one setting changed, to choose ``RTOL`` and to
  see what pinning the kernels would buy (the results book's "What reproduces where").
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

from ..io.files import read_csv, read_npz, save_npz_atomic
from ..rl.training import WALL_CLOCK_COLUMNS
from .train import train_main

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
COMMITTED = os.path.join(ROOT, "tests", "data", "same_numbers.npz")
LOCAL = os.path.join(ROOT, ".same_numbers.npz")
RUNS = {
    # name: train_main's arguments (every other setting is the default, but the critic's precision:
    # see the module's docstring)
    "wdail": dict(algo="wdail", env_id="Hopper-v5", steps=4096, eval_every=4096, eval_episodes=2, seed=3),
    "gail": dict(algo="gail", env_id="Hopper-v5", steps=4096, eval_every=4096, eval_episodes=1, seed=1),
}
CHECKED = dict(critic_dtype="float64")
# Largest relative difference (see spread) two readings of the same code may show on different
# machines: about 1000 times what the emulated machines show (7e-11), and a millionth of what a
# 0.1 % change of one setting shows (0.7).
RTOL = 1e-7
# Stand-ins for other x86-64 machines on this one: OpenBLAS's kernel for another processor, and
# numpy's SIMD loops limited to older instruction sets (these need the processor to have the
# newer ones, so on an older processor some are the same as the default).
MACHINES = {
    "openblas Sandybridge": {"OPENBLAS_CORETYPE": "Sandybridge"},
    "openblas SkylakeX": {"OPENBLAS_CORETYPE": "SkylakeX"},
    "openblas Zen": {"OPENBLAS_CORETYPE": "Zen"},
    "openblas Prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "numpy x86-64-v2": {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL"},
    "both older": {"OPENBLAS_CORETYPE": "Prescott", "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL"},
}
# Real changes of behaviour, each of which a same-numbers check must catch.
CHANGES = {
    "critic lr +0.1 %": dict(critic_lr=0.001001),
    "policy lr +0.1 %": dict(lr=0.0003003),
    "another seed": dict(seed=4),
}


def run_arrays(name: str, out: str, extra=None, env_vars=None) -> dict[str, np.ndarray]:
    """Run ``train`` with RUNS[name] (and ``extra`` settings) into ``out``, in a fresh interpreter
    (with ``env_vars`` set); its numbers as named arrays."""
    env = {**os.environ, **(env_vars or {}),
           "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
    settings = {**RUNS[name], **CHECKED, **(extra or {})}
    r = subprocess.run([sys.executable, "-m", "wdail_np.experiments.same_numbers", "run", json.dumps(settings), out],
                       capture_output=True, text=True, cwd=ROOT, env=env, timeout=900)
    if r.returncode != 0:
        raise RuntimeError(f"train with {settings} failed:\n{r.stderr}")
    rows = read_csv(os.path.join(out, "progress.csv"))
    arrays = {}
    for col in rows[0]:
        if col not in WALL_CLOCK_COLUMNS:
            arrays[f"{name}/progress/{col}"] = np.array(
                [np.nan if row[col] in ("", None) else float(row[col]) for row in rows])
    for k, v in read_npz(os.path.join(out, "policy.npz"), "policy").items():
        if k != "meta":  # the metadata names the code's commit, which changes with every commit
            arrays[f"{name}/policy/{k}"] = v
    return arrays


def all_runs(extra=None, env_vars=None) -> dict[str, np.ndarray]:
    with tempfile.TemporaryDirectory() as tmp:
        out = {}
        for name in RUNS:
            out.update(run_arrays(name, os.path.join(tmp, name), extra, env_vars))
        return out


def differences(got: dict, want: dict) -> dict[str, float]:
    """Per array: max |got − want| / max |want| (NaN where both are NaN counts as equal)."""
    if sorted(got) != sorted(want):
        raise ValueError(f"other columns or arrays: {sorted(set(got) ^ set(want))}")
    out = {}
    for k in sorted(want):
        a, b = np.asarray(got[k], float), np.asarray(want[k], float)
        if a.shape != b.shape:
            out[k] = np.inf
            continue
        both_nan = np.isnan(a) & np.isnan(b)
        if np.any(np.isnan(a) != np.isnan(b)):
            out[k] = np.inf
            continue
        d = np.abs(np.where(both_nan, 0.0, a - b))
        scale = np.max(np.abs(np.where(both_nan, 0.0, b)), initial=0.0)
        worst = float(np.max(d, initial=0.0))
        out[k] = worst / scale if scale > 0 else (np.inf if worst > 0 else 0.0)
    return out


def spread(got: dict, want: dict) -> tuple[float, str]:
    """The largest relative difference of any array, and that array's name."""
    d = differences(got, want)
    worst = max(d, key=d.get)
    return d[worst], worst


def bit_for_bit(got: dict, want: dict) -> list[str]:
    """Names of the arrays that are not identical (NaN equal to NaN)."""
    return [k for k in sorted(want) if k not in got or not np.array_equal(got[k], want[k], equal_nan=True)]


def machines() -> int:
    base = all_runs()
    print(f"{'run':28s} {'largest relative difference':>28s}  (array)")
    for name, env_vars in MACHINES.items():
        s, where = spread(all_runs(env_vars=env_vars), base)
        print(f"{name:28s} {s:28.2e}  ({where})")
    for name, extra in CHANGES.items():
        s, where = spread(all_runs(extra=extra), base)
        print(f"{name:28s} {s:28.2e}  ({where})")
    print(f"RTOL = {RTOL:.0e}")
    return 0


def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] == ["run"]:  # one run, in this interpreter (run_arrays' child)
        settings = json.loads(argv[1])
        train_main(settings.pop("algo"), settings.pop("env_id"), argv[2], log=lambda *_: None, **settings)
        return 0
    p = argparse.ArgumentParser(prog="python -m wdail_np.experiments.same_numbers", description=__doc__.split("\n")[0])
    p.add_argument("what", choices=["record", "check", "machines", "record-committed"],
                   help="record / check: the bit-for-bit guard on this machine (.same_numbers.npz); "
                        "machines: the spread across emulated machines and real changes; "
                        "record-committed: write tests/data/same_numbers.npz (the test suite's reading)")
    a = p.parse_args(argv)
    if a.what == "machines":
        return machines()
    if a.what in ("record", "record-committed"):
        path = LOCAL if a.what == "record" else COMMITTED
        save_npz_atomic(path, all_runs())
        print(f"recorded the short runs' numbers in {os.path.relpath(path, ROOT)}")
        return 0
    if not os.path.exists(LOCAL):
        print(f"error: check: no reading at {os.path.relpath(LOCAL, ROOT)}; run 'record' first", file=sys.stderr)
        return 2
    want, got = read_npz(LOCAL, "same-numbers reading"), all_runs()
    differ = bit_for_bit(got, want)
    if differ:
        d = differences(got, want)
        for k in differ[:8]:
            print(f"differs: {k} (relative {d[k]:.2e})")
        print(f"{len(differ)} of {len(want)} arrays differ: not bit for bit")
        return 1
    print(f"all {len(want)} arrays bit for bit")
    return 0


if __name__ == "__main__":
    sys.exit(main())
