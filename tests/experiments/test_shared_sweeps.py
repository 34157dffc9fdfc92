"""Two sweeps sharing one folder (the sweep's docstring promises it): every cell runs once, no cell
is reported failed because the other sweep had it, and every record is whole (``sweep_commands.json``
keeps both entries, each ``train.log`` holds one run's output)."""
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from wdail_np.experiments import locks
from wdail_np.experiments.sweep import CLAIM, record_command, RECORD

ROOT = Path(__file__).resolve().parents[2]
ENV = "InvertedPendulum-v5"


def child_env():
    return {**os.environ, "PYTHONUNBUFFERED": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
            "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


@pytest.mark.slow
def test_two_sweeps_at_once_run_every_cell_once_and_keep_every_record_whole(tmp_path):
    out = tmp_path / "sweep"
    seeds = ["0", "1", "2"]
    argv = [sys.executable, "-m", "wdail_np", "sweep", "--envs", ENV, "--algos", "wdail", "--seeds", *seeds,
            "--steps", "2048", "--jobs", "1", "--out", str(out)]
    procs = [subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=child_env(),
                              cwd=ROOT) for _ in range(2)]
    try:
        results = [p.communicate(timeout=600) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    for p, (o, e) in zip(procs, results):
        assert p.returncode == 0 and "FAILED" not in o, (o, e)
        assert "Traceback" not in e, e
    said = "".join(o for o, _ in results)
    for seed in seeds:
        cell = out / ENV / f"wdail-exp-n4-s{seed}"
        assert (cell / "summary.json").is_file()
        assert said.count(f"started {cell}\n") == 1, said  # run by exactly one of the two
        log = (cell / "train.log").read_text()
        assert log.count("\ndone: ") + log.startswith("done: ") == 1, log  # one run's output, not two
        assert sum(ln.startswith("wdail on ") for ln in log.splitlines()) == 1, log
        assert not (cell / CLAIM).exists() and not (cell / ".wdail_np.lock").exists()
    history = json.loads((out / RECORD).read_text())
    assert len(history) == 2 and all(h["command"].startswith("python -m wdail_np sweep") for h in history)
    assert all(len(h["runs"]) == 3 for h in history)
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == []


def test_records_appended_at_once_by_many_processes_are_all_kept(tmp_path):
    """Eight processes append five entries each to one sweep_commands.json at the same time."""
    code = ("import sys; from wdail_np.experiments.sweep import record_command\n"
            "for i in range(5):\n"
            "    record_command(sys.argv[1], {'writer': int(sys.argv[2]), 'i': i})\n")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(tmp_path), str(w)], env=child_env(), cwd=ROOT,
                              stderr=subprocess.PIPE, text=True) for w in range(8)]
    errs = [p.communicate(timeout=120)[1] for p in procs]
    assert all(p.returncode == 0 for p in procs), errs
    history = json.loads((tmp_path / RECORD).read_text())
    assert sorted((h["writer"], h["i"]) for h in history) == [(w, i) for w in range(8) for i in range(5)]
    assert sorted(os.listdir(tmp_path)) == [RECORD]  # no lock or temporary left


def test_a_record_that_is_not_a_list_is_refused_unchanged(tmp_path):
    (tmp_path / RECORD).write_text('{"not": "a list"}')
    with pytest.raises(ValueError, match="not a list"):
        record_command(str(tmp_path), {"x": 1})
    assert (tmp_path / RECORD).read_text() == '{"not": "a list"}'
    assert sorted(os.listdir(tmp_path)) == [RECORD]


def test_a_lock_of_a_live_process_holds_and_a_dead_ones_is_taken_over(tmp_path):
    path = str(tmp_path / "x.lock")
    parent = {"pid": os.getppid(), "host": socket.gethostname(), "start": locks.process_start(os.getppid()),
              "started": "then"}
    Path(path).write_text(json.dumps(parent))
    assert locks.try_lock(path) == parent  # the test runner's parent runs: not taken
    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead = {**parent, "pid": int(done.stdout)}  # a process that has ended
    Path(path).write_text(json.dumps(dead))
    notes = []
    assert locks.try_lock(path, notes.append) is None
    assert json.loads(Path(path).read_text())["pid"] == os.getpid() and "no longer runs" in notes[0]
    locks.release(path)
    assert not os.path.exists(path) and not os.path.exists(path + ".takeover")


def test_whether_a_process_runs_is_asked_without_signalling_it():
    assert locks.pid_running(os.getpid())
    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    assert not locks.pid_running(int(done.stdout))


def test_processes_racing_for_a_dead_holders_lock_give_it_to_one(tmp_path):
    """Six processes find the same dead holder's lock at once: exactly one takes it over."""
    path = tmp_path / "cell.lock"
    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    path.write_text(json.dumps({"pid": int(done.stdout), "host": socket.gethostname(), "start": None,
                                "started": "then"}))
    code = ("import sys, time\nfrom wdail_np.experiments import locks\n"
            "got = locks.try_lock(sys.argv[1]) is None\nprint('took' if got else 'held')\nsys.stdout.flush()\n"
            "time.sleep(8)\nif got:\n    locks.release(sys.argv[1])\n")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE, text=True,
                              env=child_env(), cwd=ROOT) for _ in range(6)]
    said = [p.communicate(timeout=120)[0].strip() for p in procs]
    assert sorted(said) == ["held"] * 5 + ["took"], said
    assert not path.exists() and not (tmp_path / "cell.lock.takeover").exists()
