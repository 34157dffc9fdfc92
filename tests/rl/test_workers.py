"""``--workers N``: the rollout streams stepped in worker processes (``wdail_np.rl.workers``).

Tiny WDAIL runs on InvertedPendulum-v5 (512-step rollouts, 4 iterations, a one-epoch critic
warm-up): for a given ``num_envs`` any number of workers gives the same run (execution only);
with 2 workers a run resumes exactly after Ctrl-C and after a worker died, and leaves no process
behind; another ``num_envs`` is another run.
"""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from wdail_np.experiments.resume import resume_run
from wdail_np.experiments.run_files import CHECKPOINT
from wdail_np.experiments.train import train_main
from wdail_np.imitation import wdail as wdail_module
from wdail_np.io.files import read_csv
from wdail_np.rl.config import PPOConfig
from wdail_np.rl.training import TrainingInterrupted, WALL_CLOCK_COLUMNS
from wdail_np.io.checkpoint import load_checkpoint
from wdail_np.rl.rollout import stream_lengths
from wdail_np.rl.workers import worker_blocks, WorkerError

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("test_workers")]

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ENV = "InvertedPendulum-v5"
T, ITERS = 512, 4
SMALL = dict(steps=T * ITERS, warmup_iters=1, warmup_epochs=1, critic_epochs=1, eval_every=2 * T, eval_episodes=1)
SMALL_PPO = dict(rollout_steps=T, norm_reward=True)


def small_run(out, log=lambda line: None, **kw):
    return train_main("wdail", ENV, str(out), seed=0, log=log, checkpoint_every=2, ppo=PPOConfig(**SMALL_PPO),
                      **{**SMALL, **kw})


def numbers(folder):
    """progress.csv without the wall clock, policy.npz, and the final checkpoint's arrays (all but timing)."""
    rows = [{k: v for k, v in r.items() if k not in WALL_CLOCK_COLUMNS} for r in read_csv(os.path.join(folder, "progress.csv"))]
    with np.load(os.path.join(folder, "policy.npz"), allow_pickle=False) as z:
        policy = {k: z[k] for k in z.files if k != "meta"}
    state, _, _ = load_checkpoint(os.path.join(folder, CHECKPOINT))
    state = {k: v for k, v in state.items() if k not in ("checkpoint/meta", "checkpoint/rows", "trainer/timing")}
    return json.dumps(rows), policy, state


def assert_same(a, b):
    (ra, pa, sa), (rb, pb, sb) = numbers(a), numbers(b)
    assert ra == rb
    assert sorted(pa) == sorted(pb) and sorted(sa) == sorted(sb)
    for k in pa:
        np.testing.assert_array_equal(pa[k], pb[k], err_msg=f"policy.npz {k}")
    for k in sa:
        np.testing.assert_array_equal(sa[k], sb[k], err_msg=f"checkpoint {k}")


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie is gone but for its parent's wait
        return f.read().rsplit(")", 1)[1].split()[0] != "Z"


def children(pid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                        out.append(int(d))
            except (OSError, ValueError, IndexError):
                pass
    return out


@pytest.fixture
def runners(monkeypatch):
    """Every rollout collector the runs of a test make (to find their worker processes)."""
    made = []

    def recording(*args, **kw):
        made.append(make(*args, **kw))
        return made[-1]

    make = wdail_module.make_streams
    monkeypatch.setattr(wdail_module, "make_streams", recording)
    return made


@pytest.fixture(scope="module")
def two_workers(tmp_path_factory):
    out = tmp_path_factory.mktemp("workers") / "two"
    small_run(out, workers=2)
    return out


def test_stream_lengths_cover_the_rollout_and_workers_take_whole_streams():
    assert stream_lengths(2048, 2) == [1024, 1024]
    assert stream_lengths(10, 3) == [4, 3, 3]
    with pytest.raises(ValueError, match="num_envs must be from 1 to the rollout length 10; got 11"):
        stream_lengths(10, 11)
    assert worker_blocks(2, 2) == [[0], [1]] and worker_blocks(5, 2) == [[0, 1, 2], [3, 4]]
    assert worker_blocks(3, 1) == [[0, 1, 2]]


def test_workers_never_change_the_numbers(tmp_path, two_workers, runners):
    """For num_envs = 2 (the default): one worker process, two, or none (the main process) give the
    same run; the processes are gone at the end."""
    small_run(tmp_path / "one", workers=1)
    small_run(tmp_path / "none")
    assert_same(two_workers, tmp_path / "one")
    assert_same(tmp_path / "one", tmp_path / "none")
    assert not hasattr(runners[0], "pids") and not hasattr(runners[1], "pids")  # no worker process at all
    small_run(tmp_path / "again", workers=2)
    assert len(runners) == 3 and len(runners[2].pids) == 2
    assert not any(alive(p) for p in runners[2].pids)  # closed at the end of the run
    recorded = json.loads((tmp_path / "again" / "config.json").read_text())
    assert recorded["workers"] == 2 and recorded["num_envs"] == 2


def test_another_num_envs_is_another_run(tmp_path, two_workers):
    small_run(tmp_path / "single", num_envs=1)
    assert numbers(tmp_path / "single")[0] != numbers(two_workers)[0]
    small_run(tmp_path / "three", num_envs=3, workers=2)  # 3 streams over 2 processes
    small_run(tmp_path / "three_here", num_envs=3)
    assert_same(tmp_path / "three", tmp_path / "three_here")
    with pytest.raises(ValueError, match="--workers 3 is more than the 2 rollout streams"):
        small_run(tmp_path / "refused", workers=3)


def test_ctrl_c_then_resume_with_two_workers_is_exact(tmp_path, two_workers, runners):
    out = tmp_path / "interrupted"
    old = signal.signal(signal.SIGINT, signal.default_int_handler)

    def log(line):
        if line.startswith("it 3 "):
            signal.raise_signal(signal.SIGINT)

    try:
        with pytest.raises(TrainingInterrupted, match="interrupted after iteration 3/4"):
            small_run(out, log=log, workers=2)
    finally:
        signal.signal(signal.SIGINT, old)
    assert not any(alive(p) for p in runners[0].pids)
    assert load_checkpoint(str(out / CHECKPOINT))[1]["iteration"] == 3
    resume_run(str(out), log=lambda line: None)
    assert_same(two_workers, out)


def test_a_dead_worker_ends_the_run_clearly_and_its_checkpoint_resumes(tmp_path, two_workers, runners):
    out = tmp_path / "killed"

    def log(line):
        if line.startswith("it 3 "):
            os.kill(runners[0].pids[1], signal.SIGKILL)

    with pytest.raises(WorkerError) as e:
        small_run(out, log=log, workers=2)
    msg = str(e.value)
    assert msg.startswith("rollout worker 1 of 2 (pid ") and "died while collecting a rollout (exit code -9)" in msg
    assert msg.endswith(f"the run stops: the last checkpoint (iteration 2) is {out / CHECKPOINT}; "
                        f"resume with: python -m wdail_np train --resume {out}")
    assert not any(alive(p) for p in runners[0].pids)
    assert not os.path.exists(f"/dev/shm/{runners[0]._shm.name.lstrip('/')}")  # the shared memory is freed
    resume_run(str(out), log=lambda line: None)
    assert_same(two_workers, out)


def test_ctrl_c_on_the_command_line_leaves_no_process(tmp_path):
    """As in a terminal: SIGINT to the whole process group (the workers ignore it); the run saves a
    checkpoint, exits with 130, and its worker processes are gone."""
    out = str(tmp_path / "cli")
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
    p = subprocess.Popen([sys.executable, "-m", "wdail_np", "train", "--algo", "wdail", "--env", ENV, "--steps", "100000",
                          "--eval-every", "1000000", "--checkpoint-every", "0", "--workers", "2", "--out", out],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT,
                         start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        workers, t_end = [], time.time() + 120
        while len(workers) < 2 and time.time() < t_end:
            time.sleep(0.5)
            workers = [c for c in children(p.pid) if "spawn_main" in open(f"/proc/{c}/cmdline").read()]
        assert len(workers) == 2, "the two workers did not start"
        for ln in p.stdout:
            if ln.startswith("it 1 "):
                break
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err
    assert "checkpoint saved to" in err and "Traceback" not in err, err
    assert not any(alive(w) for w in workers)
    assert load_checkpoint(os.path.join(out, CHECKPOINT))[1]["iteration"] >= 1
