"""Hostile input: the command line driven as a careless or curious user would.

Every case is a black-box run of ``python -m wdail_np ...`` (in a subprocess where a hang, a
kill or a second process is involved, else ``cli.main(argv)`` in this process, which is faster)
and asserts what the user should see:

- a refusal is exit code 2 and ONE line on stderr, ``error: ...``, that names the flag or file
  (no traceback, no bare ``[Errno 21]``, no numpy words);
- a refusal happens before anything on disk is touched: the bytes and modification times of
  every file of the folder involved are unchanged, and a new ``--out`` is not created;
- what runs is what was asked for (or says so).

Classes: data loss, silently wrong results, tracebacks, hangs, unclear messages, litter. Runs
use InvertedPendulum-v5 with tiny budgets; three small runs are made once per module.
"""
import glob
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from child_process import snapshot, start_reading, wait_for_line
from wdail_np import cli
from troubleshooting_phrases import missing as missing_phrases

# one pytest-xdist worker runs this whole file, so its module-scoped runs are made once
pytestmark = pytest.mark.xdist_group("test_hostile")

ROOT = Path(__file__).resolve().parents[1]
ENV = "InvertedPendulum-v5"
TINY_WDAIL = ["--eval-every", "2048", "--eval-episodes", "1", "--checkpoint-every", "1"]
TINY_BC = ["--steps", "50", "--eval-episodes", "1"]
# words of numpy, the OS or Python that a user's message must not consist of
FORBIDDEN = ("Traceback", "[Errno", "ufunc", "broadcast", "object has no attribute", "is not iterable",
             "invalid literal for int()", "expected non-negative integer", "out of bounds for int64")

slow = pytest.mark.slow  # runs trainings, subprocesses or whole commands


def shipped(env: str) -> str:
    """The demo file shipped for ``env`` (wherever the package keeps its data)."""
    hits = sorted(glob.glob(str(ROOT / "wdail_np" / "**" / "data" / f"{env}.npz"), recursive=True))
    assert hits, f"no shipped demos for {env}"
    return hits[0]


# --------------------------------------------------------------------------------------------
# running the command line
# --------------------------------------------------------------------------------------------
class Result:
    def __init__(self, code, out, err):
        self.code, self.out, self.err = code, out, err

    def __repr__(self):
        return f"exit {self.code}\n--- stdout\n{self.out[-2000:]}\n--- stderr\n{self.err[-3000:]}"


def child_env():
    return {**os.environ, "PYTHONUNBUFFERED": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
            "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def run_cli(argv, cwd=None, timeout=60) -> Result:
    """``python -m wdail_np argv`` in a subprocess; a hang is a failure, not a frozen test."""
    try:
        p = subprocess.run([sys.executable, "-m", "wdail_np", *map(str, argv)], capture_output=True, text=True,
                           timeout=timeout, cwd=cwd or ROOT, env=child_env())
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"python -m wdail_np {' '.join(map(str, argv))} still running after {timeout} s (a hang?); "
                    f"stderr so far: {e.stderr!r}")
    return Result(p.returncode, p.stdout, p.stderr)


def call_cli(argv, capsys) -> Result:
    """``cli.main(argv)`` in this process (argparse's exit counts as a return code)."""
    capsys.readouterr()
    try:
        code = cli.main([str(a) for a in argv])
    except SystemExit as e:
        code = e.code
    c = capsys.readouterr()
    return Result(code, c.out, c.err)


def error_line(r: Result) -> str:
    lines = [ln for ln in r.err.splitlines() if ln.strip()]
    assert r.code == 2, r
    assert len(lines) == 1 and lines[0].startswith("error: "), r
    for bad in FORBIDDEN:
        assert bad not in lines[0], f"{bad!r} in {lines[0]!r}"
    return lines[0]


def assert_refused(r: Result, *names):
    """Exit 2, one line ``error: ...`` naming each of ``names`` (flags, paths)."""
    line = error_line(r)
    for n in names:
        assert str(n) in line, f"{n!r} not named in {line!r}"
    return line


def start(argv, cwd=None):
    """A long-running command; its stdout lines arrive on a queue."""
    return start_reading([sys.executable, "-m", "wdail_np", *map(str, argv)], env=child_env(), cwd=cwd or ROOT)


def stop(p):
    if p.poll() is None:
        p.kill()
    p.wait(timeout=30)


# --------------------------------------------------------------------------------------------
# three small runs, made once
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """'unfinished': WDAIL, 3 iterations of 2048 steps planned, stopped by Ctrl-C after its
    second (checkpoint there); 'finished': the same run resumed to its end; 'bc': a finished BC
    run of 50 updates."""
    base = tmp_path_factory.mktemp("hostile_runs")
    unfinished = base / "unfinished"
    p, lines = start(["train", "--algo", "wdail", "--env", ENV, "--steps", "6144", *TINY_WDAIL, "--out", unfinished])
    try:
        wait_for_line(p, lines, "it 1 ")
        p.send_signal(signal.SIGINT)
        p.wait(timeout=120)
    finally:
        stop(p)
    assert p.returncode == 130, p.stderr.read()
    assert (unfinished / "checkpoint.npz").exists() and not (unfinished / "summary.json").exists()
    finished = base / "finished"
    shutil.copytree(unfinished, finished)
    r = run_cli(["train", "--resume", finished], timeout=300)
    assert r.code == 0, r
    bc = base / "bc"
    r = run_cli(["train", "--algo", "bc", "--env", ENV, *TINY_BC, "--out", bc], timeout=120)
    assert r.code == 0, r
    return {"unfinished": unfinished, "finished": finished, "bc": bc}


@pytest.fixture
def run_copy(tmp_path, runs):
    """copy(kind) -> a private copy of one of the module's runs."""
    def copy(kind, name=None):
        dst = tmp_path / (name or kind)
        shutil.copytree(runs[kind], dst)
        return dst
    return copy


def demo_variant(tmp_path, name, **change):
    """A copy of the shipped InvertedPendulum demo file with some arrays replaced (callables get
    the old array)."""
    with np.load(shipped(ENV), allow_pickle=False) as z:
        a = {k: z[k] for k in z.files}
    for k, v in change.items():
        a[k] = v(a[k]) if callable(v) else v
    path = tmp_path / f"{name}.npz"
    np.savez(path, **a)
    return path


def with_meta(**fields):
    def edit(meta):
        m = json.loads(str(meta))
        m.update(fields)
        return np.array(json.dumps(m))
    return edit


def edit_npz(path, **change):
    """Rewrite an npz with some arrays replaced (callables get the old one; None deletes)."""
    with np.load(path, allow_pickle=False) as z:
        a = {k: z[k] for k in z.files}
    for k, v in change.items():
        if v is None:
            a.pop(k)
        else:
            a[k] = v(a[k]) if callable(v) else v
    np.savez(path, **a)


def edit_json(path, fn):
    d = json.loads(Path(path).read_text())
    fn(d)
    Path(path).write_text(json.dumps(d))


def nan_at_0(a):
    a = np.array(a, dtype=np.float64)
    a.flat[0] = np.nan
    return a


# ============================================================================================
# data loss
# ============================================================================================
@slow
def test_empty_out_with_overwrite_keeps_the_run_in_the_current_folder(tmp_path, runs, capsys, monkeypatch):
    """``train --out "$UNSET" --overwrite`` deleted the run files of the current folder."""
    cwd = tmp_path / "cwd"
    shutil.copytree(runs["bc"], cwd)
    before = snapshot(cwd)
    monkeypatch.chdir(cwd)
    r = call_cli(["train", "--algo", "bc", "--env", ENV, *TINY_BC, "--out", "", "--overwrite"], capsys)
    assert_refused(r, "--out", "empty")
    assert snapshot(cwd) == before


@slow
@pytest.mark.parametrize("argv", [
    ["train", "--algo", "bc", "--env", ENV, *TINY_BC, "--out", ""],
    ["demo", "--out", "", "--steps", "2048"],
    ["sweep", "--envs", ENV, "--algos", "bc", "--out", "", "--print-commands"],
    ["plot", "RUN", "--out", ""],
    ["expert", "--env", ENV, "--steps", "2048", "--seed", "0", "--out", "", "--episodes", "1"],
], ids=["train", "demo", "sweep", "plot", "expert"])
@slow
def test_empty_out_is_refused_before_anything(tmp_path, runs, capsys, monkeypatch, argv):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    r = call_cli([runs["finished"] if a == "RUN" else a for a in argv], capsys)
    assert_refused(r, "--out", "empty")
    assert sorted(os.listdir(cwd)) == []


@slow
def test_demo_does_not_replace_a_train_run(run_copy):
    """``demo --out DIR`` replaced any run in DIR, a train run included, without --overwrite."""
    out = run_copy("finished")
    before = snapshot(out)
    r = run_cli(["demo", "--out", out, "--steps", "2048"], timeout=30)
    assert_refused(r, str(out), "--overwrite")
    assert snapshot(out) == before


@slow
def test_overwrite_is_all_or_nothing(run_copy, capsys):
    """A run whose policy.npz cannot be removed like a file: --overwrite either replaces the whole
    run or refuses with the old run intact (it used to delete config.json and progress.csv, then
    fail, leaving a 'finished' run without its files)."""
    out = run_copy("bc")
    (out / "policy.npz").unlink()
    (out / "policy.npz").mkdir()
    (out / "policy.npz" / "keep.txt").write_text("x")
    before = snapshot(out)
    r = call_cli(["train", "--algo", "bc", "--env", ENV, *TINY_BC, "--seed", "1", "--out", out, "--overwrite"], capsys)
    if r.code == 0:
        assert (out / "policy.npz").is_file() and json.loads((out / "summary.json").read_text())["seed"] == 1
        assert json.loads((out / "config.json").read_text())["seed"] == 1
    else:
        assert_refused(r, str(out))
        assert snapshot(out) == before


@slow
@pytest.mark.parametrize("algo", ["wdail", "bc"])
@pytest.mark.parametrize("key", ["actions", "obs"])
def test_absurd_finite_demo_values_are_refused_before_overwrite(tmp_path, run_copy, capsys, algo, key):
    """Actions (or states) of 1e300 passed validation; --overwrite then deleted the finished run and
    training died blaming the learning rate."""
    demos = demo_variant(tmp_path, "absurd", **{key: lambda a: a.astype(np.float64) * 1e300})
    out = run_copy("finished")
    before = snapshot(out)
    steps = ["--steps", "2048"] if algo == "wdail" else ["--steps", "50"]
    r = call_cli(["train", "--algo", algo, "--env", ENV, *steps, "--demos", demos, "--out", out, "--overwrite"], capsys)
    assert_refused(r, str(demos), repr(key))
    assert snapshot(out) == before


# ============================================================================================
# silently wrong results
# ============================================================================================
def bc_with_demos(tmp_path, capsys, demos, env=ENV):
    out = tmp_path / "new_run"
    r = call_cli(["train", "--algo", "bc", "--env", env, *TINY_BC, "--demos", demos, "--out", out], capsys)
    return r, out


@pytest.mark.parametrize("case", ["expert_below_random", "actions_outside_bounds", "env_id_mismatch",
                                  "edited_expert_return"])
def test_demo_content_that_would_give_wrong_results(tmp_path, capsys, case):
    if case == "expert_below_random":  # a 'normalised score' of 1.97 for a return of 32
        demos = demo_variant(tmp_path, case, random_return_mean=np.array(2000.0))
    elif case == "actions_outside_bounds":  # InvertedPendulum's actions are within [-3, 3]
        demos = demo_variant(tmp_path, case, actions=lambda a: a * 10)
    elif case == "env_id_mismatch":  # same dimensions, another task
        demos = demo_variant(tmp_path, case, meta=with_meta(env_id="InvertedDoublePendulum-v5"))
    else:  # the stored mean no longer matches the recorded episodes
        demos = demo_variant(tmp_path, case, expert_return_mean=lambda v: v * 5)
    r, out = bc_with_demos(tmp_path, capsys, demos)
    assert_refused(r, str(demos))
    assert not out.exists()


def test_demo_file_of_another_task_with_the_same_dimensions(tmp_path, capsys):
    """Walker2d-v5 and HalfCheetah-v5 both have obs_dim 17, act_dim 6."""
    walker = shipped("Walker2d-v5")
    r, out = bc_with_demos(tmp_path, capsys, walker, env="HalfCheetah-v5")
    line = assert_refused(r, walker)
    assert "Walker2d-v5" in line and "HalfCheetah-v5" in line
    assert not out.exists()


def test_empty_demos_does_not_fall_back_to_the_shipped_file(tmp_path, capsys):
    r, out = bc_with_demos(tmp_path, capsys, "")
    assert_refused(r, "--demos")
    assert not out.exists()


@slow
def test_steps_not_a_multiple_of_the_rollout_is_said_and_recorded(tmp_path, capsys):
    """``--steps 1`` ran 2048 steps without a word. It is rounded to whole iterations (at least
    one): said once, and config.json records both the requested and the used number."""
    out = tmp_path / "one_step"
    r = call_cli(["train", "--algo", "wdail", "--env", ENV, "--steps", "1", *TINY_WDAIL, "--out", out], capsys)
    assert r.code == 0, r
    said = [ln for ln in (r.out + r.err).splitlines() if "--steps" in ln and "2048" in ln]
    assert len(said) == 1, r
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["steps"] == 1 and cfg["steps_used"] == 2048
    assert json.loads((out / "summary.json").read_text())["env_steps"] == 2048


@slow
@pytest.mark.parametrize("what", ["steps", "subsample"])
def test_sweep_does_not_count_a_finished_run_with_other_settings(tmp_path, runs, capsys, what):
    """A finished 6144-step run in the folder of a 12288-step grid was counted as done and put in
    summary.csv. It must be reported, and neither counted, nor run over, nor summarised."""
    sw = tmp_path / "sweep"
    folder = sw / ENV / "wdail-exp-n4-s0"
    shutil.copytree(runs["finished"], folder)
    before = snapshot(folder)
    grid = ["sweep", "--envs", ENV, "--out", sw]
    grid += ["--steps", "12288"] if what == "steps" else ["--steps", "6144", "--subsample", "10"]
    r = call_cli(grid + ["--print-commands"], capsys)
    line = assert_refused(r, str(folder))
    assert ("12288" if what == "steps" else "--subsample") in line
    r = call_cli(grid + ["--jobs", "1"], capsys)
    assert_refused(r, str(folder))
    assert snapshot(folder) == before and not (sw / "sweep_commands.json").exists()
    r = call_cli(grid + ["--summarize"], capsys)
    assert str(folder) in r.err
    if (sw / "summary.csv").exists():
        assert "wdail-exp-n4-s0" not in (sw / "summary.csv").read_text()
    assert snapshot(folder) == before


@slow
def test_sweep_counts_a_matching_finished_run(tmp_path, runs, capsys):
    sw = tmp_path / "sweep"
    shutil.copytree(runs["finished"], sw / ENV / "wdail-exp-n4-s0")
    r = call_cli(["sweep", "--envs", ENV, "--steps", "6144", "--out", sw, "--print-commands"], capsys)
    assert r.code == 0 and r.out == "", r
    r = call_cli(["sweep", "--envs", ENV, "--steps", "6144", "--out", sw, "--summarize"], capsys)
    assert r.code == 0 and "wdail-exp-n4-s0" in (sw / "summary.csv").read_text(), r


def test_sweep_summarize_does_not_create_a_missing_folder(tmp_path, capsys):
    missing = tmp_path / "no_such_sweep"
    r = call_cli(["sweep", "--out", missing, "--summarize"], capsys)
    assert_refused(r, str(missing))
    assert not missing.exists()


@slow
def test_plot_of_runs_without_evaluations_is_refused(run_copy, tmp_path, capsys):
    out = run_copy("finished")
    prog = out / "progress.csv"
    lines = prog.read_text().splitlines()
    cols = lines[0].split(",")
    blank = {cols.index("normalized_score"), cols.index("eval_return")}
    prog.write_text("\n".join([lines[0]] + [",".join("" if i in blank else v for i, v in enumerate(ln.split(",")))
                                            for ln in lines[1:]]) + "\n")
    fig = tmp_path / "fig.png"
    r = call_cli(["plot", out, "--out", fig], capsys)
    assert_refused(r, str(out))
    assert not fig.exists()


def policy_variant(tmp_path, runs, name, **change):
    path = tmp_path / f"{name}.npz"
    shutil.copy(runs["finished"] / "policy.npz", path)
    edit_npz(path, **change)
    return path


POLICY_CASES = {
    "nan_weight": {"pi/W0": nan_at_0},
    "inf_log_std": {"pi/log_std": lambda a: np.full_like(a, np.inf)},
    "negative_variance": {"obs_norm/var": lambda a: -np.abs(a) - 1},
    "nan_mean": {"obs_norm/mean": nan_at_0},
    "variance_shape": {"obs_norm/var": lambda a: a[:3]},
    "mean_shape": {"obs_norm/mean": lambda a: np.stack([a, a])},
    "nan_clip": {"obs_norm/clip": np.array(np.nan)},
    "count_shape": {"obs_norm/count": np.array([1.0, 2.0])},
    "weight_of_strings": {"pi/W1": lambda a: a.astype(str)},
    "absurd_layer_sizes": {"meta": with_meta(hidden=[10**12, 10**12])},
    "negative_obs_dim": {"meta": with_meta(obs_dim=-4)},
    "hidden_a_string": {"meta": with_meta(hidden="64")},
    "env_id_a_number": {"meta": with_meta(env_id=5)},
    "missing_weight": {"pi/b1": None},
}


@pytest.mark.parametrize("case", sorted(POLICY_CASES))
@slow
def test_evaluate_refuses_a_damaged_policy(tmp_path, runs, capsys, case):
    """NaN weights or a negative variance gave a return and exit 0; a wrong normaliser shape a
    broadcasting error; absurd layer sizes a MemoryError."""
    pol = policy_variant(tmp_path, runs, case, **POLICY_CASES[case])
    r = call_cli(["evaluate", "--policy", pol, "--episodes", "1"], capsys)
    assert_refused(r, str(pol))


# -- expert ----------------------------------------------------------------------------------
@slow
@pytest.mark.parametrize("kind", ["text", "policy"])
def test_expert_out_naming_an_unrelated_file(tmp_path, runs, capsys, kind):
    """``expert --out`` naming a file that is not these demonstrations said 'already trained'."""
    if kind == "text":
        target = tmp_path / "notes.txt"
        target.write_text("my notes")
    else:
        target = tmp_path / "policy.npz"
        shutil.copy(runs["finished"] / "policy.npz", target)
    before = snapshot(tmp_path)
    r = call_cli(["expert", "--env", ENV, "--steps", "2048", "--seed", "0", "--out", target, "--episodes", "1"], capsys)
    assert_refused(r, str(target))
    assert snapshot(tmp_path) == before


def test_expert_out_holding_demonstrations_of_other_settings(tmp_path, capsys):
    target = tmp_path / "pendulum.npz"
    shutil.copy(shipped(ENV), target)
    meta = json.loads(str(np.load(target, allow_pickle=False)["meta"]))
    same = ["expert", "--env", ENV, "--steps", meta["steps"], "--seed", meta["seed"], "--out", target]
    r = call_cli(same, capsys)
    assert r.code == 0 and "already" in r.out, r  # the same command: nothing to do
    before = snapshot(tmp_path)
    r = call_cli(["expert", "--env", ENV, "--steps", meta["steps"], "--seed", meta["seed"] + 1, "--out", target], capsys)
    assert_refused(r, str(target), "--seed")
    assert snapshot(tmp_path) == before


@slow
def test_expert_does_not_resume_a_checkpoint_made_with_other_settings(tmp_path):
    """A stale ``<out>.ckpt.npz`` (an expert stopped by Ctrl-C) was resumed by a command with other
    settings, whose settings were then recorded in the demo file."""
    out = tmp_path / "ex.npz"
    ckpt = tmp_path / "ex.ckpt.npz"
    p, lines = start(["expert", "--env", ENV, "--steps", "6144", "--seed", "0", "--out", out, "--episodes", "1"])
    try:
        wait_for_line(p, lines, "it 1 ")
        p.send_signal(signal.SIGINT)  # finishes the iteration, saves the checkpoint, exits 130
        p.wait(timeout=120)
    finally:
        stop(p)
    assert p.returncode == 130 and ckpt.exists() and not out.exists(), p.stderr.read()
    before = snapshot(tmp_path)
    r = run_cli(["expert", "--env", ENV, "--steps", "2048", "--seed", "1", "--out", out, "--episodes", "1"])
    assert_refused(r, str(ckpt))
    assert snapshot(tmp_path) == before
    r = run_cli(["expert", "--env", ENV, "--steps", "6144", "--seed", "0", "--out", out, "--episodes", "1"],
                timeout=300)
    assert r.code == 0 and "resuming" in r.out, r  # the same settings continue it
    meta = json.loads(str(np.load(out, allow_pickle=False)["meta"]))
    assert (meta["seed"], meta["steps"]) == (0, 6144) and not ckpt.exists()


# ============================================================================================
# tracebacks
# ============================================================================================
@slow
@pytest.mark.parametrize("argv, flag", [
    (["evaluate", "--policy", "POLICY", "--seed", "-1", "--episodes", "1"], "--seed"),
    (["train", "--algo", "bc", "--env", ENV, *TINY_BC, "--seed", "-1", "--out", "NEW"], "--seed"),
    (["expert", "--env", ENV, "--steps", "2048", "--seed", "-1", "--out", "NEW.npz"], "--seed"),
    (["gradcheck", "--seed", "-1"], "--seed"),
    (["sweep", "--envs", ENV, "--seeds", "-1", "--out", "NEW", "--print-commands"], "--seeds"),
    (["train", "--algo", "bc", "--env", ENV, *TINY_BC, "--subsample", str(2**70), "--out", "NEW"], "--subsample"),
    (["train", "--algo", "wdail", "--env", ENV, "--steps", "2048", "--gp-lambda", "1e300", "--out", "NEW"],
     "--gp-lambda"),
    (["train", "--algo", "wdail", "--env", ENV, "--steps", "2048", "--leave-out-weak", "nan", "--out", "NEW"],
     "--leave-out-weak"),
    (["train", "--algo", "wdail", "--env", ENV, "--steps", "2048", "--obs-norm", "sideways", "--out", "NEW"],
     "--obs-norm"),
    (["bench", "--iterations", "0"], "--iterations"),
    (["bench", "--iterations", "-1", "--json", "NEW.json"], "--iterations"),
    (["plot", "RUN", "--out", "NEW.txt"], "--out"),
    (["sweep", "--envs", ENV, "--num-trajs", "0", "--out", "NEW", "--print-commands"], "--num-trajs"),
    (["sweep", "--envs", ENV, "--subsample", "0", "--out", "NEW", "--print-commands"], "--subsample"),
    (["sweep", "--envs", ENV, "--seeds", "0", "0", "--out", "NEW", "--print-commands"], "--seeds"),
    (["train", "--algo", "gail", "--env", ENV, "--steps", "2048", "--reward-shape", "linear", "--out", "NEW"],
     "--reward-shape"),
    (["train", "--algo", "gail", "--env", ENV, "--steps", "2048", "--critic-loss", "tanh_wd", "--out", "NEW"],
     "--critic-loss"),
], ids=["evaluate_seed", "train_seed", "expert_seed", "gradcheck_seed", "sweep_seeds", "subsample_2e70",
        "gp_lambda_1e300", "leave_out_weak_nan", "obs_norm_sideways", "bench_zero", "bench_negative", "plot_txt", "sweep_num_trajs", "sweep_subsample",
        "sweep_duplicate_seeds", "gail_reward_shape", "gail_critic_loss"])
@slow
def test_flag_values_are_refused_in_the_flags_words(tmp_path, runs, capsys, argv, flag):
    new = tmp_path / "new"
    subst = {"POLICY": runs["finished"] / "policy.npz", "RUN": runs["finished"], "NEW": new,
             "NEW.npz": tmp_path / "new.npz", "NEW.json": tmp_path / "new.json", "NEW.txt": tmp_path / "new.txt"}
    before = snapshot(runs["finished"])
    r = call_cli([subst.get(a, a) for a in argv], capsys)
    assert_refused(r, flag)
    assert sorted(os.listdir(tmp_path)) == [] and snapshot(runs["finished"]) == before


@slow
@pytest.mark.parametrize("argv, flag", [
    (["train", "--algo", "bc", "--env", ENV, "--steps", str(10**30), "--out", "NEW"], "--steps"),
    (["train", "--algo", "wdail", "--env", ENV, "--steps", "2048", "--eval-episodes", str(10**9), "--out", "NEW"],
     "--eval-episodes"),
    (["evaluate", "--policy", "POLICY", "--episodes", str(10**12)], "--episodes"),
    (["expert", "--env", ENV, "--steps", "2048", "--seed", "0", "--out", "NEW.npz", "--episodes", str(10**12)],
     "--episodes"),
    (["train", "--algo", "wdail", "--env", ENV, "--steps", str(10**30), "--out", "NEW"], "--steps"),
], ids=["bc_steps_1e30", "eval_episodes_1e9", "evaluate_episodes_1e12", "expert_episodes_1e12", "steps_1e30"])
@slow
def test_absurd_budgets_are_refused_not_started(tmp_path, runs, argv, flag):
    subst = {"POLICY": runs["finished"] / "policy.npz", "NEW": tmp_path / "new", "NEW.npz": tmp_path / "new.npz"}
    r = run_cli([subst.get(a, a) for a in argv], timeout=30)
    assert_refused(r, flag)
    assert sorted(os.listdir(tmp_path)) == []


def edited_config(c, case):
    if case == "algo_bc":
        c["algo"] = "bc"
    elif case == "ppo_int":
        c["ppo"] = 3
    elif case == "ppo_lr_string":
        c["ppo"]["lr"] = "fast"
    elif case == "ppo_hidden_int":
        c["ppo"]["hidden"] = 64
    elif case == "critic_hidden_int":
        c["critic_hidden"] = 5
    elif case == "steps_string":
        c["steps"] = "many"
    elif case == "seed_float":
        c["seed"] = 0.5


CONFIG_CASES = ["algo_bc", "ppo_int", "ppo_lr_string", "ppo_hidden_int", "critic_hidden_int", "steps_string",
                "seed_float"]


@slow
@pytest.mark.parametrize("case", CONFIG_CASES)
def test_resume_with_an_edited_config(run_copy, capsys, case):
    out = run_copy("unfinished")
    edit_json(out / "config.json", lambda c: edited_config(c, case))
    before = snapshot(out)
    r = call_cli(["train", "--resume", out], capsys)
    assert_refused(r, str(out), "config.json")
    assert snapshot(out) == before


@slow
def test_resume_with_corrupt_config_json_names_it(run_copy, capsys):
    out = run_copy("unfinished")
    (out / "config.json").write_text("{not json")
    before = snapshot(out)
    assert_refused(call_cli(["train", "--resume", out], capsys), str(out), "config.json")
    assert snapshot(out) == before


CHECKPOINT_CASES = {
    "rows_numbers": {"checkpoint/rows": np.array("[1, 2]")},
    "rows_object": {"checkpoint/rows": np.array("{}")},
    "rows_without_columns": {"checkpoint/rows": np.array('[{"x": 1}, {"x": 2}]')},
    "iteration_string": {"checkpoint/meta": with_meta(iteration="two")},
    "nan_policy_weight": {"pi/W0": nan_at_0},
    "nan_critic_weight": {"critic/params/W0": nan_at_0},
    "normaliser_shape": {"obs_norm/var": lambda a: a[:3]},
    "negative_variance": {"obs_norm/var": lambda a: -np.abs(a) - 1},
    "negative_ppo_iteration": {"ppo/iteration": np.array(-5)},
    "rng_garbage": {"rng": np.array("garbage")},
}


@slow
@pytest.mark.parametrize("case", sorted(CHECKPOINT_CASES))
def test_resume_with_a_damaged_checkpoint(run_copy, capsys, case):
    """Malformed rows gave tracebacks; NaN weights were loaded and the later divergence called the
    NaN checkpoint 'the last good checkpoint'; a negative iteration ran 7 iterations."""
    out = run_copy("unfinished")
    with np.load(out / "checkpoint.npz", allow_pickle=False) as z:
        assert all(k in z.files for k in CHECKPOINT_CASES[case] if k.startswith(("pi/", "critic/", "obs_norm/", "rng")))
    edit_npz(out / "checkpoint.npz", **CHECKPOINT_CASES[case])
    before = snapshot(out)
    r = call_cli(["train", "--resume", out], capsys)
    line = assert_refused(r, "checkpoint.npz")
    assert "last good" not in line
    assert snapshot(out) == before


@slow
@pytest.mark.parametrize("case", ["no_env_steps", "garbled", "binary", "config_corrupt", "config_list"])
def test_plot_of_a_damaged_run_folder(run_copy, tmp_path, capsys, case):
    out = run_copy("finished")
    prog = out / "progress.csv"
    if case == "no_env_steps":
        rows = [ln.split(",") for ln in prog.read_text().splitlines()]
        k = rows[0].index("env_steps")
        prog.write_text("\n".join(",".join(v for i, v in enumerate(r) if i != k) for r in rows) + "\n")
        name = "progress.csv"
    elif case == "garbled":
        prog.write_text("env_steps,normalized_score\nabc,def\n1,2,3,4\n")
        name = "progress.csv"
    elif case == "binary":
        prog.write_bytes(bytes(range(256)))
        name = "progress.csv"
    elif case == "config_corrupt":
        (out / "config.json").write_text("{not json")
        name = "config.json"
    else:
        (out / "config.json").write_text("[1, 2]")
        name = "config.json"
    fig = tmp_path / "fig.png"
    r = call_cli(["plot", out, "--out", fig], capsys)
    assert_refused(r, str(out), name)
    assert not fig.exists()


# ============================================================================================
# hangs and special files
# ============================================================================================
@slow
@pytest.mark.parametrize("where", ["demos", "policy", "checkpoint", "config"])
def test_a_fifo_is_refused_not_read(tmp_path, run_copy, where):
    """``--demos`` naming a FIFO blocked forever (so did a FIFO in a run folder)."""
    if where in ("demos", "policy"):
        fifo = tmp_path / "pipe.npz"
        os.mkfifo(fifo)
        argv = (["train", "--algo", "bc", "--env", ENV, *TINY_BC, "--demos", fifo, "--out", tmp_path / "new"]
                if where == "demos" else ["evaluate", "--policy", fifo, "--episodes", "1"])
    else:
        out = run_copy("unfinished")
        fifo = out / ("checkpoint.npz" if where == "checkpoint" else "config.json")
        fifo.unlink()
        os.mkfifo(fifo)
        argv = ["train", "--resume", out]
    r = run_cli(argv, timeout=20)
    assert_refused(r, fifo.name)
    assert not (tmp_path / "new").exists()


@slow
@pytest.mark.parametrize("where", ["demos", "policy", "config"])
def test_a_folder_where_a_file_belongs(tmp_path, run_copy, capsys, where):
    """A folder as --demos gave '[Errno 21] Is a directory'."""
    if where == "demos":
        folder = run_copy("bc")
        argv = ["train", "--algo", "bc", "--env", ENV, *TINY_BC, "--demos", folder, "--out", tmp_path / "new"]
        named = str(folder)
    elif where == "policy":
        folder = run_copy("bc")
        argv = ["evaluate", "--policy", folder]
        named = str(folder)
    else:
        folder = run_copy("unfinished")
        (folder / "config.json").unlink()
        (folder / "config.json").mkdir()
        argv = ["train", "--resume", folder]
        named = "config.json"
    before = snapshot(folder)
    r = call_cli(argv, capsys)
    line = assert_refused(r, named)
    assert "folder" in line or "directory" in line
    assert snapshot(folder) == before and not (tmp_path / "new").exists()


@pytest.mark.parametrize("device", ["/dev/null", "/dev/zero"])
def test_a_device_as_demos(tmp_path, capsys, device):
    r, out = bc_with_demos(tmp_path, capsys, device)
    assert_refused(r, device)
    assert not out.exists()


# ============================================================================================
# unclear messages
# ============================================================================================
def test_unknown_env_in_sweep_is_refused_before_any_run(tmp_path, capsys):
    """The reason used to be only in the failed run's train.log."""
    sw = tmp_path / "sweep"
    r = call_cli(["sweep", "--envs", ENV, "Hopper-v99", "--algos", "bc", "--out", sw, "--jobs", "1"], capsys)
    assert_refused(r, "Hopper-v99")
    assert not sw.exists()


@slow
@pytest.mark.parametrize("name", ["sweep_commands.json", "summary.json"])
def test_corrupt_json_of_a_sweep_is_named(tmp_path, runs, capsys, name):
    sw = tmp_path / "sweep"
    run = sw / ENV / "bc-n4-s0"
    shutil.copytree(runs["bc"], run)
    bad = (sw / name) if name == "sweep_commands.json" else (run / name)
    bad.write_text("{not json")
    before = snapshot(sw)
    argv = ["sweep", "--envs", ENV, "--algos", "bc", "--out", sw]
    r = call_cli(argv + (["--jobs", "1"] if name == "sweep_commands.json" else ["--summarize"]), capsys)
    assert_refused(r, name)
    assert snapshot(sw) == before


# ============================================================================================
# litter and two writers
# ============================================================================================
@slow
@pytest.mark.parametrize("how", ["resume", "overwrite"])
def test_stale_temporaries_are_removed_on_the_next_start(run_copy, capsys, how):
    """``kill -9`` during a checkpoint write leaves ``tmp*.tmp.npz`` behind (atomic writes make a
    temporary, then rename it); the next start in that folder removes it."""
    out = run_copy("unfinished")
    (out / "tmpk2j3h4q1.tmp.npz").write_bytes(b"PK\x03\x04 half a checkpoint")
    (out / "tmpzz9x8c7v.tmp").write_text("half a progress.csv")
    argv = (["train", "--resume", out] if how == "resume"
            else ["train", "--algo", "bc", "--env", ENV, *TINY_BC, "--out", out, "--overwrite"])
    r = call_cli(argv, capsys)
    assert r.code == 0, r
    assert sorted(p.name for p in out.iterdir() if ".tmp" in p.name) == []


@slow
def test_a_second_writer_is_kept_out_of_a_run_folder(tmp_path):
    """While a run trains in DIR, a second ``--resume DIR`` or ``--overwrite`` is refused; after the
    first is killed (its lock stale), ``--resume`` takes over."""
    out = tmp_path / "busy"
    p, lines = start(["train", "--algo", "wdail", "--env", ENV, "--steps", "10240", *TINY_WDAIL, "--out", out])
    try:
        wait_for_line(p, lines, "it 1 ")
        r = run_cli(["train", "--resume", out], timeout=60)
        assert_refused(r, str(out))
        r = run_cli(["train", "--algo", "bc", "--env", ENV, *TINY_BC, "--out", out, "--overwrite"], timeout=60)
        assert_refused(r, str(out))
        assert p.poll() is None, "the first run should still be training"
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=30)
    finally:
        stop(p)
    r = run_cli(["train", "--resume", out], timeout=300)
    assert r.code == 0, r
    assert "no longer runs; taking the folder over" in r.out, r  # the dead process's lock
    assert json.loads((out / "summary.json").read_text())["env_steps"] == 10240
    assert not (out / ".wdail_np.lock").exists()


@slow
def test_overwrite_keeps_what_is_not_the_run(run_copy, capsys):
    """--overwrite replaces the run's files, not a sweep's train.log or the user's notes, and leaves
    no hidden setup folder behind."""
    out = run_copy("bc")
    (out / "train.log").write_text("the sweep's log")
    (out / "notes.txt").write_text("mine")
    r = call_cli(["train", "--algo", "bc", "--env", ENV, *TINY_BC, "--seed", "3", "--out", out, "--overwrite"], capsys)
    assert r.code == 0, r
    assert (out / "train.log").read_text() == "the sweep's log" and (out / "notes.txt").read_text() == "mine"
    assert json.loads((out / "config.json").read_text())["seed"] == 3
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == []


@slow
@pytest.mark.parametrize("cut", ["before_the_new_config", "after_the_new_config"])
def test_a_replacement_cut_short_is_repaired(run_copy, capsys, cut):
    """A process killed while --overwrite swapped the runs (old files set aside, new ones moving in):
    the next start puts the old run back if the new config.json had not arrived, else drops the
    old files."""
    out = run_copy("bc")
    old = snapshot(out)
    aside = out / ".wdail_np.old-k2j3h4q1"
    aside.mkdir()
    for f in list(out.iterdir()):
        if f.is_file():
            f.rename(aside / f.name)
    (out / "progress.csv").write_text("half of a new run")
    if cut == "after_the_new_config":
        (out / "config.json").write_text(json.dumps({"command": "train", "algo": "bc"}))
    r = call_cli(["train", "--resume", out], capsys)
    assert not aside.exists()
    if cut == "before_the_new_config":
        assert "restored the run" in r.out, r
        assert {k: v[0] for k, v in snapshot(out).items()} == {k: v[0] for k, v in old.items()}
    else:
        assert "being replaced" in r.out, r
        assert not (out / "summary.json").exists()


@pytest.mark.parametrize("earlier, replaced", [("demo", True), ("train", False)])
def test_demo_replaces_an_earlier_demo_and_refuses_a_train_run(tmp_path, earlier, replaced):
    """``demo`` follows train's rule for a folder holding another kind of run; an earlier demo it
    replaces (the README's main job, run again)."""
    from wdail_np.experiments.runfolder import new_run, RunExistsError
    out = tmp_path / "runs_demo"
    out.mkdir()
    (out / "config.json").write_text(json.dumps({"command": earlier}))
    (out / "summary.json").write_text("{}")
    before = snapshot(out)
    try:
        with new_run(str(out), ("config.json", "summary.json"), lambda o: f"output folder {o!r} already holds a run",
                     overwrite=False, kind="demo", log=lambda s: None) as setup:
            Path(setup.path("config.json")).write_text(json.dumps({"command": "demo", "new": True}))
            setup.commit()
    except RunExistsError as e:
        assert not replaced and "--overwrite" in str(e) and str(out) in str(e)
        assert snapshot(out) == before
        return
    assert replaced
    assert json.loads((out / "config.json").read_text())["new"] and not (out / "summary.json").exists()
    assert sorted(p.name for p in out.iterdir()) == ["config.json"]


# ============================================================================================
# the second set: odd environments, a run named twice, every new message documented
# ============================================================================================
NOISE = ("Exception ignored", "Traceback")


@slow
@pytest.mark.parametrize("gl", ["bogus", "disable", "osmesa", "egl on macOS"])
def test_a_rendering_backend_that_does_not_work_never_stops_training(tmp_path, gl):
    """``train`` never renders: a MUJOCO_GL MuJoCo refuses at import (a typo; 'egl' where the system
    has no EGL, emulated by a name MuJoCo does not know), 'disable', or 'osmesa' without its
    library, stopped it with MuJoCo's own line or printed "Exception ignored" at exit."""
    value = {"egl on macOS": "cgl-on-linux"}.get(gl, gl)
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "wdail_np", "train", "--algo", "bc", "--env", ENV, *TINY_BC,
                        "--out", str(out)], capture_output=True, text=True, timeout=300, cwd=ROOT,
                       env={**child_env(), "MUJOCO_GL": value})
    assert p.returncode == 0 and (out / "summary.json").exists(), p.stderr
    assert not any(n in p.stderr + p.stdout for n in NOISE), p.stderr


@slow
@pytest.mark.parametrize("gl", ["bogus", "disable"])
def test_demo_says_in_one_line_which_mujoco_gl_values_work(tmp_path, gl):
    out = tmp_path / "demo"
    p = subprocess.run([sys.executable, "-m", "wdail_np", "demo", "--steps", "2048", "--workers", "1", "--out",
                        str(out)], capture_output=True, text=True, timeout=600, cwd=ROOT,
                       env={**child_env(), "MUJOCO_GL": gl})
    assert p.returncode == 0, p.stderr
    said = [ln for ln in p.stdout.splitlines() if ln.startswith("(no GIF")]
    assert len(said) == 1 and f"MUJOCO_GL={gl}" in said[0], p.stdout
    assert "values that render here: " in said[0] or "renders here (" in said[0], said
    assert not any(n in p.stderr + p.stdout for n in NOISE), p.stderr
    assert (out / "summary.json").exists() and not (out / "policy.gif").exists()


def test_a_failed_render_is_one_line_and_frees_its_viewer_quietly(tmp_path):
    """gymnasium's half-made viewer raised AttributeError in ``__del__``: "Exception ignored ..."."""
    code = ("from wdail_np.experiments.render import RenderError, rollout_frames\n"
            "try:\n    rollout_frames('InvertedPendulum-v5', None, 0, seed=0, width=8, height=8)\n"
            "except RenderError as e:\n    print('refused:', e)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT,
                       env={**child_env(), "MUJOCO_GL": "disable"})
    assert p.returncode == 0 and p.stdout.startswith("refused: MUJOCO_GL=disable: "), (p.stdout, p.stderr)
    assert len(p.stdout.splitlines()) == 1 and p.stderr == "", p.stderr


def test_a_deleted_current_folder_is_one_clean_line(tmp_path):
    """threadpoolctl's search for the BLAS printed a traceback, on success and on refusal alike."""
    gone = tmp_path / "gone"
    gone.mkdir()
    code = ("import os, runpy, sys\nos.chdir(sys.argv[1])\ntry:\n    os.rmdir(sys.argv[1])\nexcept OSError:\n"
            "    sys.exit(99)\nsys.argv = ['wdail_np', 'gradcheck']\nrunpy.run_module('wdail_np', run_name='__main__')\n")
    p = subprocess.run([sys.executable, "-c", code, str(gone)], capture_output=True, text=True, timeout=120,
                       cwd=ROOT, env=child_env())
    if p.returncode == 99:
        pytest.skip("this system cannot delete a process's current folder")
    assert p.returncode == 2 and p.stdout == "", p
    assert p.stderr == ("error: the current folder no longer exists (deleted or moved away): cd into a folder "
                        "that exists and run the command again\n"), p.stderr


@slow
def test_the_same_run_named_twice_is_counted_once(runs, tmp_path, capsys):
    """``plot RUN RUN/`` drew one run as "2 seeds" without a word."""
    link = tmp_path / "link"
    try:
        os.symlink(runs["bc"], link, target_is_directory=True)
        names = [runs["bc"], f"{runs['bc']}{os.sep}", link]
    except OSError:  # Windows without the right to make links
        names = [runs["bc"], f"{runs['bc']}{os.sep}"]
    fig = tmp_path / "fig.png"
    r = call_cli(["plot", *names, "--out", fig], capsys)
    assert r.code == 0 and "(1 seed)" in r.out and "seeds" not in r.out, r
    notes = [ln for ln in r.err.splitlines() if ln.startswith("note: ")]
    assert len(notes) == len(names) - 1 and all("counted once" in n for n in notes), r


def test_runs_under_nested_roots_are_collected_once(runs):
    from wdail_np.experiments.results import load_runs
    base = runs["bc"].parent
    assert len(load_runs(str(base), str(runs["bc"]))) == len(load_runs(str(base)))


NEW_MESSAGES = (
    "no command or message could name that path in one line",
    "holds bytes that are not",
    "which Windows file names cannot hold",
    "holds a name of",
    "bytes long; this system allows",
    "is a symbolic link that leads nowhere",
    "this user cannot write in",
    "no folder of that path exists",
    "is not UTF-8 text: name a Markdown file",
    "exists already (a file where a folder belongs?)",
    "is not a value MuJoCo knows on this system",
    "turns rendering off",
    "values that render here",
    "the current folder no longer exists (deleted or moved away)",
    "another sweep (process",
    "another process took it meanwhile",
    "and was not released within",
    "again: counted once",
    "; create it with 'python -m wdail_np homework init --dir",
    "ends in a path separator, as a folder does",
    "writing would replace it",
    "for a device or drops its",
    "must be a whole number from 1 to 1024 (the BLAS threads",
)


def test_each_new_message_is_in_troubleshooting_by_its_own_words():
    """Found there by the message itself: each phrase is in the code that says it and in the page."""
    missing_code, missing_page = missing_phrases(NEW_MESSAGES)
    assert not missing_code and not missing_page, (missing_code, missing_page)


def test_a_terminal_that_cannot_show_a_character_does_not_stop_a_command():
    """gradcheck prints 'λ': with an ASCII-only stdout it stopped with the codec's error."""
    p = subprocess.run([sys.executable, "-m", "wdail_np", "gradcheck"], capture_output=True, timeout=300, cwd=ROOT,
                       env={**child_env(), "PYTHONIOENCODING": "ascii"})
    assert p.returncode == 0 and b"\\u03bb" in p.stdout and p.stderr == b"", p.stderr


@pytest.mark.parametrize("command", [["gradcheck"], ["sweep", "--envs", ENV, "--seeds", "0", "1", "--out", "NEW",
                                                  "--print-commands"]], ids=["gradcheck", "sweep_print_commands"])
@pytest.mark.skipif(os.name == "nt", reason="Windows reports a pipe without a reader as another error")
def test_a_reader_that_is_gone_ends_the_command_quietly(tmp_path, command):
    """``... | head -1``: a stdout whose reader has gone gave 'error: ... (Broken pipe)', or 'Exception
    ignored ... BrokenPipeError' from the exit's flush. Here the pipe has no reader from the start."""
    code = ("import os, runpy, sys\nr, w = os.pipe()\nos.close(r)\nos.dup2(w, 1)\n"
            "sys.argv = ['wdail_np', *sys.argv[1:]]\nrunpy.run_module('wdail_np', run_name='__main__')\n")
    argv = [str(tmp_path / "new") if a == "NEW" else a for a in command]
    p = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=300, cwd=ROOT,
                       env=child_env())
    assert p.returncode == 141 and p.stderr == "", (p.returncode, p.stderr)


@pytest.mark.parametrize("value", ["abc", "0", "-2", "", "1.5", "1025", "99999999999999999999"])
def test_a_thread_count_that_is_not_one_is_one_line(value):
    """WDAIL_BLAS_THREADS=abc stopped the package's import with a traceback."""
    p = subprocess.run([sys.executable, "-m", "wdail_np", "gradcheck"], capture_output=True, text=True, timeout=120,
                       cwd=ROOT, env={**child_env(), "WDAIL_BLAS_THREADS": value})
    assert p.returncode == 2 and p.stdout == "", p
    assert p.stderr == (f"error: WDAIL_BLAS_THREADS={value!r} must be a whole number from 1 to 1024 (the BLAS "
                        "threads of each process; default 1): set a number, or unset it\n"), p.stderr
    p = subprocess.run([sys.executable, "-c", "import wdail_np"], capture_output=True, text=True, timeout=120,
                       cwd=ROOT, env={**child_env(), "WDAIL_BLAS_THREADS": value})
    assert p.returncode == 0 and p.stderr == "", p.stderr  # a library's import never fails on it
