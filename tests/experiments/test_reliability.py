"""Reliability: checkpoints and exact resume after SIGKILL and Ctrl-C, determinism, bad
input refused before anything in the output folder is touched, the demo loader under random
malformed files, and divergence stopping with a message while the last good checkpoint stays.

Runs use InvertedPendulum-v5 and its shipped demos with tiny budgets (512-step rollouts, one
critic epoch), so the whole file takes well under two minutes on two shared cores.
"""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from child_process import snapshot, start_reading, wait_for_line
from wdail_np import cli
from wdail_np.imitation.bc import BCConfig
from wdail_np.imitation.demos import DATA_DIR, DemoError, Demos, load_demos, read_demo_file
from wdail_np.rl.envs import make_env
from wdail_np.rl.ppo import PPO
from wdail_np.rl.config import PPOConfig
from wdail_np.imitation.rewards import SHAPES
from wdail_np.io.files import read_csv
from wdail_np.experiments.resume import resume_run
from wdail_np.experiments.run_files import CHECKPOINT
from wdail_np.experiments.train import train_main
from wdail_np.rl.training import WALL_CLOCK_COLUMNS, TrainingInterrupted
from wdail_np.io.checkpoint import load_checkpoint, save_checkpoint
from wdail_np.imitation.config import ImitationConfig
from wdail_np.imitation.wdail import AdversarialImitation, train
from wdail_np.rl.training import Hooks

# one pytest-xdist worker runs this whole file, so its module-scoped runs are made once
pytestmark = pytest.mark.xdist_group("test_reliability")

ENV = "InvertedPendulum-v5"
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHIPPED = os.path.join(DATA_DIR, f"{ENV}.npz")
T = 512
ITERS = 8
# a tiny run: 8 iterations of 512 steps, critic warm-up of one epoch, an evaluation every 2 iterations
SMALL = dict(steps=T * ITERS, warmup_iters=1, warmup_epochs=1, critic_epochs=1, eval_every=2 * T, eval_episodes=1)
SMALL_PPO = dict(rollout_steps=T, norm_reward=True)
quiet = dict(log=lambda s: None)
TIMING_KEYS = ("time_rollout", "time_critic", "time_ppo", "time_eval")


def small_run(out, seed=0, log=quiet["log"], checkpoint_every=2, **kw):
    return train_main("wdail", ENV, str(out), seed=seed, log=log, checkpoint_every=checkpoint_every,
                      ppo=PPOConfig(**SMALL_PPO), **{**SMALL, **kw})


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """One uninterrupted small run (seed 0), shared by the comparisons below."""
    out = tmp_path_factory.mktemp("reference") / "run"
    small_run(out)
    return out


# --------------------------------------------------------------------------------------------
# comparing runs
# --------------------------------------------------------------------------------------------
def progress_without_wall_clock(folder):
    return [{k: v for k, v in r.items() if k not in WALL_CLOCK_COLUMNS} for r in read_csv(os.path.join(folder, "progress.csv"))]


def assert_same_progress(a, b):
    ra, rb = progress_without_wall_clock(a), progress_without_wall_clock(b)
    assert len(ra) == len(rb) == ITERS
    for i, (x, y) in enumerate(zip(ra, rb)):
        assert json.dumps(x) == json.dumps(y), f"row {i} differs: {x} vs {y}"  # NaN == NaN here


def assert_same_final_state(a, b):
    """policy.npz identical; every array of the final checkpoint identical (all parameters,
    optimiser moments, normalisers, Generator, simulator state) except wall-clock timing."""
    pa, pb = (np.load(os.path.join(f, "policy.npz"), allow_pickle=False) for f in (a, b))
    assert sorted(pa.files) == sorted(pb.files)
    for k in pa.files:
        np.testing.assert_array_equal(pa[k], pb[k], err_msg=f"policy.npz {k}")
    sa, ma, rows_a = load_checkpoint(os.path.join(a, CHECKPOINT))
    sb, mb, rows_b = load_checkpoint(os.path.join(b, CHECKPOINT))
    assert ma["iteration"] == mb["iteration"] == ITERS and ma["config"] == mb["config"]
    skip = {"checkpoint/meta", "checkpoint/rows", "trainer/timing"}
    assert sorted(sa) == sorted(sb)
    for k in sorted(set(sa) - skip):
        np.testing.assert_array_equal(sa[k], sb[k], err_msg=f"checkpoint {k}")
    assert len(rows_a) == len(rows_b) == ITERS
    ja, jb = (json.loads(Path(f, "summary.json").read_text()) for f in (a, b))
    drop = set(WALL_CLOCK_COLUMNS) | set(TIMING_KEYS)
    assert {k: v for k, v in ja.items() if k not in drop} == {k: v for k, v in jb.items() if k not in drop}


# --------------------------------------------------------------------------------------------
# a training process to kill
# --------------------------------------------------------------------------------------------
DRIVER = """
import json, sys, time
from wdail_np.rl.ppo import PPO
from wdail_np.rl.config import PPOConfig
from wdail_np.experiments.train import train_main
out, small, ppo, stop_at = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3]), sys.argv[4]
def log(line):
    print(line, flush=True)
    if line.startswith(stop_at):
        time.sleep(120)  # hold still after this iteration: the test kills the process here
train_main("wdail", "InvertedPendulum-v5", out, seed=0, log=log, checkpoint_every=2, ppo=PPOConfig(**ppo), **small)
"""


@pytest.fixture
def sigint_as_in_a_terminal():
    """The in-process Ctrl-C tests raise SIGINT: give it Python's handler for the test, whatever the suite inherited."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def start(argv):
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return start_reading(argv, env=env, cwd=ROOT)


@pytest.mark.slow
def test_sigkill_then_resume_gives_the_uninterrupted_run(tmp_path, reference):
    """SIGKILL after iteration 3 (last checkpoint: iteration 2), then ``train --resume``: the
    final parameters, optimiser states, progress.csv and policy.npz are bit-for-bit those of an
    uninterrupted run of the same seed (that one ran in this process, the resumed one in two)."""
    out = str(tmp_path / "killed")
    p, lines = start([sys.executable, "-c", DRIVER, out, json.dumps(SMALL), json.dumps(SMALL_PPO), "it 3 "])
    try:
        wait_for_line(p, lines, "it 3 ")
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == -signal.SIGKILL
    _, meta, rows = load_checkpoint(os.path.join(out, CHECKPOINT))
    assert meta["iteration"] == 2 and len(rows) == 2
    assert len(read_csv(os.path.join(out, "progress.csv"))) == 3  # a row past the checkpoint, to be dropped
    assert not os.path.exists(os.path.join(out, "summary.json"))
    r = subprocess.run([sys.executable, "-m", "wdail_np", "train", "--resume", out], capture_output=True, text=True,
                       timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "resuming wdail on InvertedPendulum-v5" in r.stdout and "from iteration 2/8" in r.stdout
    assert_same_progress(reference, out)
    assert_same_final_state(reference, out)


@pytest.mark.slow
def test_sigint_saves_a_checkpoint_and_resume_is_exact(tmp_path, reference, sigint_as_in_a_terminal):
    """Ctrl-C after iteration 3 (not a checkpoint iteration): the loop saves a checkpoint at 3 and
    raises TrainingInterrupted with the resume command; resuming gives the uninterrupted run."""
    out = tmp_path / "interrupted"

    def log(line):
        if line.startswith("it 3 "):
            signal.raise_signal(signal.SIGINT)

    handler = signal.getsignal(signal.SIGINT)
    with pytest.raises(TrainingInterrupted) as e:
        small_run(out, log=log)
    assert signal.getsignal(signal.SIGINT) is handler  # our handler is gone again
    ckpt = out / CHECKPOINT
    assert str(e.value) == (f"interrupted after iteration 3/8 ({3 * T} env steps); checkpoint saved to {ckpt}; "
                            f"resume with: python -m wdail_np train --resume {out}")
    state, meta, rows = load_checkpoint(str(ckpt))  # loadable, complete, finite
    assert meta["iteration"] == 3 and len(rows) == 3
    assert all(np.all(np.isfinite(v)) for v in state.values() if v.dtype.kind == "f")
    assert not (out / "summary.json").exists()
    resume_run(str(out), **quiet)
    assert_same_progress(reference, out)
    assert_same_final_state(reference, out)


def test_second_ctrl_c_stops_at_once_and_keeps_the_last_checkpoint(tmp_path, sigint_as_in_a_terminal):
    out = tmp_path / "twice"

    def log(line):
        if line.startswith("it 3 "):
            signal.raise_signal(signal.SIGINT)
            signal.raise_signal(signal.SIGINT)

    with pytest.raises(TrainingInterrupted, match=r"stopped at once \(3 of 8 iterations done\); the last checkpoint "
                                                  r"\(iteration 2\) is .*; resume with: python -m wdail_np train --resume"):
        small_run(out, log=log)
    assert load_checkpoint(str(out / CHECKPOINT))[1]["iteration"] == 2


@pytest.mark.slow
def test_ctrl_c_on_the_command_line(tmp_path):
    """The real CLI: SIGINT -> exit code 130, one line on stderr with the resume command, and a
    checkpoint that loads. Default settings (so an iteration takes a few seconds)."""
    out = str(tmp_path / "cli")
    p, lines = start([sys.executable, "-m", "wdail_np", "train", "--algo", "wdail", "--env", ENV, "--steps", "100000",
                      "--eval-every", "1000000", "--checkpoint-every", "0", "--out", out])
    try:
        wait_for_line(p, lines, "it 1 ")
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err
    last = err.strip().splitlines()[-1]
    m = re.fullmatch(r"interrupted after iteration (\d+)/48 \(\d+ env steps\); checkpoint saved to (.*); "
                     r"resume with: python -m wdail_np train --resume (.*)", last)
    assert m and m.group(2) == os.path.join(out, CHECKPOINT) and m.group(3) == out, err
    assert "Traceback" not in err
    _, meta, rows = load_checkpoint(m.group(2))
    assert meta["iteration"] == int(m.group(1)) == len(rows)


@pytest.mark.slow
def test_same_seed_same_progress(tmp_path, reference):
    """Two runs of one command and seed: identical progress.csv apart from the wall-clock columns,
    identical policy.npz. A different seed differs (so the comparison can fail)."""
    small_run(tmp_path / "again", checkpoint_every=1)  # checkpointing more often changes nothing
    assert_same_progress(reference, tmp_path / "again")
    assert_same_final_state(reference, tmp_path / "again")
    small_run(tmp_path / "seed1", seed=1, steps=2 * T)
    assert progress_without_wall_clock(tmp_path / "seed1")[0] != progress_without_wall_clock(reference)[0]
    header = Path(reference, "progress.csv").read_text().splitlines()[0].split(",")
    assert [c for c in header if "wall" in c or "second" in c or c.startswith("time")] == list(WALL_CLOCK_COLUMNS)


# --------------------------------------------------------------------------------------------
# bad input: one line, non-zero exit, the existing run untouched
# --------------------------------------------------------------------------------------------
@pytest.fixture
def existing_run(tmp_path, reference):
    """A folder holding a finished run, and a snapshot of its files."""
    out = tmp_path / "existing"
    shutil.copytree(reference, out)
    return out, snapshot(out)


def run_cli(argv, capsys):
    code = cli.main([str(a) for a in argv])
    err = capsys.readouterr().err
    return code, err


def demo_variant(tmp_path, kind):
    """A bad demo file of the given kind (from the shipped one)."""
    path = tmp_path / f"{kind}.npz"
    if kind == "missing":
        return path
    if kind == "not_npz":
        path.write_text("obs,actions\n1,2\n")
        return path
    if kind == "pickled":
        np.savez(path, obs=np.array([{"a": 1}], dtype=object))
        return path
    a = read_demo_file(SHIPPED)
    if kind == "missing_key":
        del a["actions"]
    elif kind == "nan":
        a["obs"] = a["obs"].copy()
        a["obs"][7, 2] = np.nan
    elif kind == "inf":
        a["actions"] = a["actions"].copy()
        a["actions"][3, 0] = np.inf
    np.savez(path, **a)
    return path


DEMO_CASES = [
    ("missing", r"error: demo file '.*missing\.npz' does not exist"),
    ("not_npz", r"error: demo file '.*not_npz\.npz' is not a valid npz file \(it does not start like a zip archive\)"),
    ("pickled", r"error: demo file '.*pickled\.npz' contains pickled objects; refusing to load it"),
    ("missing_key", r"error: demo file '.*missing_key\.npz' is missing key\(s\) \['actions'\]"),
    ("nan", r"error: demo file '.*nan\.npz': 'obs' contains NaN or inf values"),
    ("inf", r"error: demo file '.*inf\.npz': 'actions' contains NaN or inf values"),
]


@pytest.mark.parametrize("algo", ["wdail", "bc"])
@pytest.mark.parametrize("kind, message", DEMO_CASES, ids=[c[0] for c in DEMO_CASES])
def test_bad_demo_file(tmp_path, capsys, existing_run, algo, kind, message):
    """Even with --overwrite, a bad demo file leaves the run in --out exactly as it was."""
    out, before = existing_run
    code, err = run_cli(["train", "--algo", algo, "--env", ENV, "--demos", demo_variant(tmp_path, kind), "--out", out,
                         "--overwrite", "--steps", "2048"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and re.fullmatch(message + ".*\n", err), err
    assert snapshot(out) == before


BAD_ARGS = [
    ("wrong_dims", ["--demos", os.path.join(DATA_DIR, "Hopper-v5.npz")],
     r"error: demo file '.*Hopper-v5\.npz' has obs_dim=11, act_dim=3 \(recorded on Hopper-v5\); "
     r"InvertedPendulum-v5 has obs_dim=4, act_dim=1"),
    ("too_few_trajectories", ["--num-trajs", "1000"],
     r"error: asked for 1000 trajectories but demo file '.*InvertedPendulum-v5\.npz' holds only \d+"),
    ("unknown_env", ["--env", "Hopper-v99"], r"error: unknown env id 'Hopper-v99'; MuJoCo v5 tasks: .*Hopper-v5.*"),
    ("unknown_shape", ["--reward-shape", "cubic"],
     r"error: unknown reward shape 'cubic'; valid: \['linear', 'sigmoid', 'exp', 'softplus', 'neg_exp', "
     r"'log_sigmoid', 'gail'\]"),
    ("zero_steps", ["--steps", "0"], r"error: --steps must be a positive integer; got 0"),
    ("negative_steps", ["--steps", "-5"], r"error: --steps must be a positive integer; got -5"),
    ("zero_trajectories", ["--num-trajs", "0"], r"error: --num-trajs must be a positive integer; got 0"),
    ("zero_subsample", ["--subsample", "0"], r"error: --subsample must be a positive integer; got 0"),
    ("zero_eval_every", ["--eval-every", "0"], r"error: --eval-every must be a positive integer; got 0"),
    ("zero_eval_episodes", ["--eval-episodes", "0"], r"error: --eval-episodes must be a positive integer; got 0"),
    ("nan_critic_lr", ["--critic-lr", "nan"], r"error: --critic-lr must be a positive finite number; got nan"),
    ("negative_gp_lambda", ["--gp-lambda", "-1"],
     r"error: --gp-lambda must be a finite number from 0 to 1e\+06; got -1.0"),
    ("negative_lr", ["--lr", "-1"], r"error: --lr must be a positive finite number; got -1.0"),
    ("negative_checkpoint_every", ["--checkpoint-every", "-1"],
     r"error: --checkpoint-every must be >= 0 \(0: only at the start, on Ctrl-C and at the end\); got -1"),
]


@pytest.mark.parametrize("extra, message", [c[1:] for c in BAD_ARGS], ids=[c[0] for c in BAD_ARGS])
def test_bad_arguments(capsys, existing_run, extra, message):
    out, before = existing_run
    argv = ["train", "--algo", "wdail", "--env", ENV, "--out", out, "--overwrite", "--steps", "2048"]
    if "--env" in extra:
        argv[4] = extra[extra.index("--env") + 1]
        extra = [x for i, x in enumerate(extra) if x != "--env" and (i == 0 or extra[i - 1] != "--env")]
    code, err = run_cli(argv + extra, capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and re.fullmatch(message + "\n", err), err
    assert snapshot(out) == before


@pytest.mark.parametrize("extra, message", [
    (["--steps", "0"], r"error: --steps must be a positive integer; got 0"),
    (["--num-trajs", "1000"], r"error: asked for 1000 trajectories but demo file .* holds only \d+"),
    (["--lr", "0"], r"error: --lr must be a positive finite number; got 0.0"),
    (["--critic-lr", "1e-3", "--gp-lambda", "0"],
     r"error: bc has no --critic-lr, --gp-lambda: those settings belong to wdail and gail"),
    (["--critic-loss", "tanh_wd"], r"error: bc has no --critic-loss: those settings belong to wdail and gail"),
    (["--checkpoint-every", "5"], r"error: bc has no --checkpoint-every: those settings belong to wdail and gail"),
    (["--eval-episodes", "0"], r"error: --eval-episodes must be a positive integer; got 0"),
])
def test_bad_arguments_bc(capsys, existing_run, extra, message):
    out, before = existing_run
    code, err = run_cli(["train", "--algo", "bc", "--env", ENV, "--out", out, "--overwrite"] + extra, capsys)
    assert code == 2 and re.fullmatch(message + "\n", err), err
    assert snapshot(out) == before


def test_unknown_algo_lists_the_valid_ones(capsys, existing_run):
    out, before = existing_run
    with pytest.raises(SystemExit) as e:
        cli.main(["train", "--algo", "dagger", "--env", ENV, "--out", str(out)])
    assert e.value.code == 2
    assert "argument --algo: invalid choice: 'dagger' (choose from 'wdail', 'gail', 'bc')" in capsys.readouterr().err
    assert snapshot(out) == before


@pytest.mark.parametrize("field, value, message", [
    ("critic_batch", 0, "critic_batch must be positive; got 0"),
    ("ppo", {"minibatch_size": 0}, "PPOConfig.minibatch_size must be positive; got 0"),
    ("ppo", {"rollout_steps": -1}, "PPOConfig.rollout_steps must be positive; got -1"),
])
def test_non_positive_batch_sizes(existing_run, field, value, message):
    out, before = existing_run
    with pytest.raises(ValueError, match=re.escape(message)):
        train_main("wdail", ENV, str(out), overwrite=True, steps=2048, **{field: value}, **quiet)
    with pytest.raises(ValueError, match=r"BCConfig.batch_size must be a positive integer; got 0"):
        BCConfig(batch_size=0)
    assert snapshot(out) == before


def test_folder_with_another_run_is_refused(capsys, existing_run):
    out, before = existing_run
    code, err = run_cli(["train", "--algo", "gail", "--env", ENV, "--steps", "2048", "--out", out], capsys)
    assert code == 2 and err == (f"error: output folder '{out}' already holds a finished run; pass --overwrite to "
                                 "replace it or choose another --out\n")
    assert snapshot(out) == before


def test_folder_with_an_unfinished_run_suggests_resume(tmp_path, capsys, existing_run):
    out, _ = existing_run
    os.remove(out / "summary.json")
    before = snapshot(out)
    code, err = run_cli(["train", "--algo", "wdail", "--env", ENV, "--steps", "2048", "--out", out], capsys)
    assert code == 2 and err == (f"error: output folder '{out}' already holds an unfinished run (checkpoint at "
                                 f"iteration 8); continue it with 'python -m wdail_np train --resume {out}'; pass "
                                 "--overwrite to replace it or choose another --out\n")
    assert snapshot(out) == before


def test_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("keep me")
    code, err = run_cli(["train", "--algo", "wdail", "--env", ENV, "--steps", "2048", "--out", f], capsys)
    assert code == 2 and err == f"error: --out '{f}' is a file, not a folder\n" and f.read_text() == "keep me"


@pytest.mark.parametrize("case", ["no_folder", "no_checkpoint", "contradiction", "finished", "with_overwrite",
                                  "other_out", "nothing"])
def test_resume_refusals(tmp_path, capsys, existing_run, case):
    out, _ = existing_run
    argv = ["train", "--resume", out]
    if case == "no_folder":
        argv = ["train", "--resume", tmp_path / "nowhere"]
        message = f"error: --resume '{tmp_path / 'nowhere'}': no such folder"
    elif case == "no_checkpoint":
        os.remove(out / "summary.json")
        os.remove(out / CHECKPOINT)
        message = (f"error: --resume '{out}': there is no checkpoint.npz to resume from (the run was made before "
                   "checkpoints existed, or was stopped before its first one); start it again with --overwrite")
    elif case == "contradiction":
        os.remove(out / "summary.json")
        argv += ["--steps", "8192", "--seed", "3", "--algo", "wdail", "--critic-lr", "0.01"]
        message = (f"error: --resume '{out}': these settings contradict the saved run: --steps 8192 (the run has "
                   "4096); --seed 3 (the run has 0); --critic-lr 0.01 (the run has 0.001); drop them to continue the "
                   "run as it was, or start a new run with another --out")
    elif case == "finished":
        message = f"error: the run in '{out}' is already finished (summary.json); nothing to resume"
    elif case == "with_overwrite":
        argv += ["--overwrite"]
        message = "error: --resume continues a run and --overwrite replaces it: pass one of them"
    elif case == "other_out":
        argv += ["--out", tmp_path / "elsewhere"]
        message = f"error: --out '{tmp_path / 'elsewhere'}' and --resume '{out}' name different folders"
    else:
        argv = ["train", "--env", ENV]
        message = "error: train needs --algo, --out (or --resume DIR to continue a run)"
    before = snapshot(out)
    code, err = run_cli(argv, capsys)
    assert code == 2 and err == message + "\n", err
    assert snapshot(out) == before


@pytest.mark.parametrize("damage, message", [
    ("truncated", r"error: checkpoint '.*checkpoint\.npz' is not a valid npz file .*"),
    ("missing_array", r"error: checkpoint '.*checkpoint\.npz' does not fit this run \('critic/params/W0' is missing\)"),
    ("no_meta", r"error: checkpoint '.*checkpoint\.npz' is not a wdail_np training checkpoint \('checkpoint/meta'\)"),
    ("beyond_float32", r"error: checkpoint '.*checkpoint\.npz' does not fit this run \('critic/adam/v/W0' holds "
                       r"values beyond the range of float32, e\.g\. 1e\+300\); the file is damaged, start the run again"),
])
def test_damaged_checkpoint_is_refused(capsys, existing_run, damage, message):
    out, _ = existing_run
    os.remove(out / "summary.json")
    ckpt = out / CHECKPOINT
    if damage == "truncated":
        ckpt.write_bytes(ckpt.read_bytes()[:1000])
    else:
        with np.load(ckpt, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        if damage == "beyond_float32":  # a float32 Adam moment saved as float64 beyond float32's range
            v = arrays["critic/adam/v/W0"].astype(np.float64)
            v.flat[0] = 1e300
            arrays["critic/adam/v/W0"] = v
        else:
            del arrays["critic/params/W0" if damage == "missing_array" else "checkpoint/meta"]
        np.savez(ckpt, **arrays)
    before = snapshot(out)
    code, err = run_cli(["train", "--resume", out], capsys)
    assert code == 2 and re.fullmatch(message + "\n", err), err
    assert snapshot(out) == before


# --------------------------------------------------------------------------------------------
# the demo loader under random malformed files (hypothesis)
# --------------------------------------------------------------------------------------------
BASE_KEYS = ["obs", "actions", "rewards", "terminated", "truncated", "episode_starts", "ep_returns", "ep_lengths",
             "expert_return_mean", "random_return_mean", "meta", "acs", "rews", "ep_rets", "ep_lens"]
DTYPES = [np.float64, np.float32, np.int64, np.int8, np.bool_, np.complex128, np.str_, np.uint8]


def native_file(rng_seed, n_eps, obs_dim, act_dim):
    rng = np.random.default_rng(rng_seed)
    lengths = rng.integers(1, 6, size=n_eps)
    S = int(lengths.sum())
    return {"obs": rng.standard_normal((S, obs_dim)), "actions": rng.standard_normal((S, act_dim)),
            "rewards": rng.standard_normal(S), "terminated": np.zeros(S, bool), "truncated": np.zeros(S, bool),
            "episode_starts": np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
            "ep_returns": rng.standard_normal(n_eps), "ep_lengths": lengths.astype(np.int64),
            "expert_return_mean": np.array(10.0), "random_return_mean": np.array(1.0),
            "meta": np.array(json.dumps({"env_id": ENV}))}


def baselines_file(rng_seed, n, t, obs_dim, act_dim):
    rng = np.random.default_rng(rng_seed)
    return {"obs": rng.standard_normal((n, t, obs_dim)), "acs": rng.standard_normal((n, t, act_dim)),
            "rews": rng.standard_normal((n, t)), "ep_rets": rng.standard_normal(n)}


@st.composite
def random_array(draw):
    dtype = draw(st.sampled_from(DTYPES))
    shape = tuple(draw(st.lists(st.integers(0, 4), min_size=0, max_size=3)))
    size = int(np.prod(shape)) if shape else 1
    if dtype is np.str_:
        return np.array(draw(st.lists(st.text(max_size=3), min_size=size, max_size=size)), dtype=np.str_).reshape(shape)
    vals = draw(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=size, max_size=size))
    with np.errstate(all="ignore"):
        return np.array(vals, dtype=np.float64).reshape(shape).astype(dtype)


@st.composite
def malformed_demo_file(draw):
    layout = draw(st.sampled_from(["native", "baselines"]))
    seed = draw(st.integers(0, 2**16))
    dims = (4, 1) if draw(st.booleans()) else (draw(st.integers(1, 5)), draw(st.integers(1, 3)))
    if layout == "native":
        a = native_file(seed, draw(st.integers(1, 4)), *dims)
    else:
        a = baselines_file(seed, draw(st.integers(1, 3)), draw(st.integers(1, 5)), *dims)
        if draw(st.booleans()):
            a["ep_lens"] = draw(random_array())
    for _ in range(draw(st.integers(0, 3))):
        key = draw(st.sampled_from(BASE_KEYS))
        action = draw(st.sampled_from(["delete", "replace", "nan", "transpose", "retype", "truncate"]))
        if action == "delete":
            a.pop(key, None)
        elif action == "replace":
            a[key] = draw(random_array())
        elif key in a and a[key].size and a[key].dtype.kind == "f" and action == "nan":
            v = a[key].copy()
            v.flat[draw(st.integers(0, v.size - 1))] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
            a[key] = v
        elif key in a and action == "transpose":
            a[key] = a[key].T
        elif key in a and action == "retype":
            try:
                with np.errstate(all="ignore"):
                    a[key] = a[key].astype(draw(st.sampled_from([np.float32, np.int64, np.bool_, np.str_])))
            except ValueError:  # a string that is not a number
                pass
        elif key in a and action == "truncate" and a[key].ndim:
            a[key] = a[key][:max(a[key].shape[0] - 1, 0)]
    num_trajs = draw(st.sampled_from([None, 1, 2, 5, 0, -1]))
    subsample = draw(st.sampled_from([1, 2, 7, 0]))
    return a, num_trajs, subsample, draw(st.booleans()), draw(st.booleans())


PENDULUM = make_env(ENV)


@settings(max_examples=300, deadline=None, database=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow])
@pytest.mark.slow
@given(malformed_demo_file())
def test_demo_loader_gives_demos_or_demo_error(tmp_path, case):
    """Random malformed files: load_demos returns valid Demos or raises DemoError, nothing else."""
    arrays, num_trajs, subsample, with_rng, with_env = case
    path = str(tmp_path / "random.npz")
    np.savez(path, **arrays)
    try:
        d = load_demos(path, num_trajs, subsample, np.random.default_rng(0) if with_rng else None,
                       env=PENDULUM if with_env else None)
    except DemoError as e:
        assert str(e) and "\n" not in str(e)
        return
    assert isinstance(d, Demos)
    assert d.obs.dtype == d.actions.dtype == np.float64 and d.obs.ndim == d.actions.ndim == 2
    assert len(d) >= 1 and d.obs.shape[0] == d.actions.shape[0] == d.traj_ids.shape[0]
    assert np.all(np.isfinite(d.obs)) and np.all(np.isfinite(d.actions))
    if with_env:
        assert (d.obs.shape[1], d.actions.shape[1]) == (4, 1)
    assert d.num_trajs == len(d.picked) >= 1
    for r in (d.expert_return, d.random_return):
        assert r is None or (isinstance(r, float) and np.isfinite(r))


# --------------------------------------------------------------------------------------------
# numerical safety
# --------------------------------------------------------------------------------------------
DIVERGED = (r"non-finite values in the (critic|policy|value) at iteration (\d+) \(env step \d+\); lower the learning "
            r"rate \((--critic-lr|--lr)\) or check the inputs; the last good checkpoint \(iteration (\d+)\) is kept in (.*)")


@pytest.mark.parametrize("kw, where", [(dict(critic_lr=1e38), "critic"), (dict(lr=1e6), "policy")])
def test_absurd_learning_rate_stops_with_the_message(tmp_path, kw, where):
    out = tmp_path / "diverged"
    with pytest.raises(FloatingPointError) as e:
        small_run(out, checkpoint_every=1, **kw)
    m = re.fullmatch(DIVERGED, str(e.value))
    assert m, str(e.value)
    assert m.group(1) == where and m.group(3) == ("--critic-lr" if where == "critic" else "--lr")
    it, kept = int(m.group(2)), int(m.group(4))
    assert kept == it - 1 and m.group(5) == str(out / CHECKPOINT)
    state, meta, rows = load_checkpoint(m.group(5))
    assert meta["iteration"] == kept == len(rows)
    assert all(np.all(np.isfinite(v)) for v in state.values() if v.dtype.kind == "f")
    assert not (out / "summary.json").exists()


def test_divergence_after_progress_keeps_the_last_good_checkpoint(tmp_path, monkeypatch):
    """Blow the policy up in iteration 4 (checkpoints every 2): the run stops naming the policy
    and iteration 4, checkpoint 2 survives intact, and resuming it runs cleanly again."""
    real = PPO.optimise

    def optimise(self, *args):
        metrics = real(self, *args)
        if self.iteration == 4:  # as if this PPO step had overflowed
            self.policy.params["W1"][0, 0] = np.inf
        return metrics

    monkeypatch.setattr(PPO, "optimise", optimise)
    out = tmp_path / "blown"
    with pytest.raises(FloatingPointError, match=r"non-finite values in the policy at iteration 4 .* the last good "
                                                 r"checkpoint \(iteration 2\) is kept"):
        small_run(out)
    state, meta, _ = load_checkpoint(str(out / CHECKPOINT))
    assert meta["iteration"] == 2 and np.all(np.isfinite(state["pi/W1"]))
    assert len(read_csv(str(out / "progress.csv"))) == 3  # rows 1-3; no row for the diverged iteration


def test_never_writes_a_non_finite_checkpoint(tmp_path):
    cfg = ImitationConfig(env_id=ENV, ppo=PPOConfig(**SMALL_PPO), **SMALL)
    tr = AdversarialImitation(cfg)
    tr.close()
    save_checkpoint(str(tmp_path / CHECKPOINT), tr, [], 0.0, tr.cfg.to_dict())
    before = snapshot(tmp_path)
    tr.agent.opt.m["pi/W0"][0, 0] = np.nan  # an optimiser moment, parameters still finite
    with pytest.raises(FloatingPointError, match=r"non-finite values in ppo_adam/m/pi/W0 at iteration 0; "
                                                 r"not writing a checkpoint"):
        save_checkpoint(str(tmp_path / CHECKPOINT), tr, [], 0.0, tr.cfg.to_dict())
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("shape", sorted(SHAPES))
@pytest.mark.parametrize("bias", [-1e6, 1e6])
def test_extreme_critic_outputs_give_finite_rewards_in_the_loop(shape, bias):
    """A critic whose outputs are huge but finite (|D| = 1e6): every reward shape, through the
    return normaliser, GAE and a PPO update, stays finite; the iteration completes."""
    cfg = ImitationConfig(env_id=ENV, reward_shape=shape, warmup_iters=0, critic_epochs=0, eval_every=10**9,
                          steps=T, eval_episodes=1, ppo=PPOConfig(**{**SMALL_PPO, "epochs": 1}))

    def started(tr):
        last = tr.adversary.net.num_layers - 1
        tr.adversary.params[f"W{last}"][...] = 0.0
        tr.adversary.params[f"b{last}"][...] = bias
        assert np.all(tr.adversary.values(tr.expert_inputs()) == bias)

    rows = []
    train(cfg, hooks=Hooks(started, lambda tr, row: rows.append(row)))  # check_finite would raise on a non-finite value
    row, = rows
    assert np.isfinite(row["reward_mean"]) and np.isfinite(row["policy_loss"]) and np.isfinite(row["value_loss"])
