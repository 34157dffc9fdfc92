"""The sweep runs a grid, skips what is finished, and collects the summaries."""
import csv
import json
import os

import pytest

from wdail_np.experiments.provenance import shipped_sha256
from wdail_np.experiments import sweep as S
from wdail_np.experiments.sweep import grid, is_done, stale, sweep_main


def test_grid_names_and_arguments(tmp_path):
    runs = grid(["Hopper-v5"], ["wdail", "bc"], ["exp", "linear"], [1, 4], [0], 1000, str(tmp_path))
    names = sorted(os.path.relpath(f, tmp_path) for f, _ in runs)
    assert names == sorted(["Hopper-v5/wdail-exp-n1-s0", "Hopper-v5/wdail-linear-n1-s0", "Hopper-v5/bc-n1-s0",
                            "Hopper-v5/wdail-exp-n4-s0", "Hopper-v5/wdail-linear-n4-s0", "Hopper-v5/bc-n4-s0"])
    argv = dict(runs)[str(tmp_path / "Hopper-v5" / "wdail-exp-n4-s0")]
    assert argv[:3] == ["train", "--algo", "wdail"] and "--reward-shape" in argv and "--steps" in argv


@pytest.mark.slow
def test_sweep_runs_skips_finished_and_summarizes(tmp_path, capsys):
    out = str(tmp_path / "sw")
    args = (["InvertedPendulum-v5"], ["bc"], ["exp"], [1, 2], [0], 1000, 2, out)
    assert sweep_main(*args, log=lambda s: None) == 0
    rows = list(csv.DictReader(open(os.path.join(out, "summary.csv"))))
    assert sorted(r["run"] for r in rows) == ["InvertedPendulum-v5/bc-n1-s0", "InvertedPendulum-v5/bc-n2-s0"]
    stamp = os.path.getmtime(os.path.join(out, "InvertedPendulum-v5", "bc-n1-s0", "summary.json"))
    lines = []
    assert sweep_main(*args, log=lines.append) == 0  # everything is finished: nothing reruns
    assert "2 finished, 0 to go" in lines[0]
    assert os.path.getmtime(os.path.join(out, "InvertedPendulum-v5", "bc-n1-s0", "summary.json")) == stamp
    assert sweep_main(*args, print_commands=True) == 0
    assert capsys.readouterr().out == ""  # no pending commands
    history = json.load(open(os.path.join(out, "sweep_commands.json")))  # --print-commands records nothing
    assert len(history) == 2 and history[0]["command"].startswith("python -m wdail_np sweep --envs InvertedPendulum-v5")
    assert " --out sw" in history[0]["command"] and str(tmp_path) not in json.dumps(history)  # no machine path
    assert "code_commit" in history[0]
    # a run made from a demo file no longer shipped is run again, from scratch, by the same command
    cfg_path = os.path.join(out, "InvertedPendulum-v5", "bc-n2-s0", "config.json")
    cfg = json.load(open(cfg_path))
    assert cfg["demos_sha256"] == shipped_sha256("InvertedPendulum-v5")
    json.dump({**cfg, "demos_sha256": "0" * 64}, open(cfg_path, "w"))
    assert sweep_main(*args, print_commands=True) == 0
    pending = capsys.readouterr().out.splitlines()
    assert len(pending) == 1 and "bc-n2-s0" in pending[0] and pending[0].endswith("--overwrite")
    lines = []
    assert sweep_main(*args, log=lines.append) == 0
    assert "1 finished, 1 to go" in lines[0] and "another demo file" in lines[1] and "000000000000" in lines[1]
    assert json.load(open(cfg_path))["demos_sha256"] == shipped_sha256("InvertedPendulum-v5")


def test_a_run_finished_meanwhile_by_another_sweep_is_not_run_again(tmp_path, monkeypatch):
    """A run queued at the start but finished by the time its turn comes (two sweeps sharing one
    --out) is skipped: starting it would pass --overwrite and replace a finished run."""
    out = str(tmp_path / "sw")

    def finishes_both(argv):  # the first run finishes both: its own and (the other sweep's) the second
        for name in ("bc-n1-s0", "bc-n2-s0"):
            folder = os.path.join(out, "InvertedPendulum-v5", name)
            os.makedirs(folder, exist_ok=True)
            json.dump({"env": "InvertedPendulum-v5"}, open(os.path.join(folder, "summary.json"), "w"))

    started = _fake_sweep(monkeypatch, finishes_both)
    lines = []
    assert sweep_main(["InvertedPendulum-v5"], ["bc"], ["exp"], [1, 2], [0], 1000, 1, out, log=lines.append) == 0
    assert len(started) == 1 and "--overwrite" in started[0] and any("bc-n1-s0" in a for a in started[0])
    assert "0 finished, 2 to go" in lines[0]
    assert any(line.startswith("  skipped") and "bc-n2-s0" in line and "finished meanwhile" in line for line in lines)


def _fake_sweep(monkeypatch, on_start):
    """sweep_main's subprocesses replaced: each "run" calls ``on_start(argv)`` and finishes at once."""
    started = []

    class Run:
        returncode = 0

        def __init__(self, argv, **kw):
            started.append(argv)
            on_start(argv)

        def poll(self):
            return 0

    monkeypatch.setattr(S, "code_commit", lambda: None)
    monkeypatch.setattr(S.subprocess, "Popen", Run)
    monkeypatch.setattr(S.time, "sleep", lambda s: None)
    return started


def test_a_stale_run_made_again_meanwhile_by_another_sweep_is_not_run_over(tmp_path, monkeypatch):
    """Two sweeps share an --out whose runs were made from an old demo file: a cell the other
    sweep has re-made from the shipped file by the time its turn comes is skipped (the stale list
    made at the start no longer holds for it), not run again with --overwrite."""
    out = str(tmp_path / "sw")
    env = "InvertedPendulum-v5"
    folders = [os.path.join(out, env, name) for name in ("bc-n1-s0", "bc-n2-s0")]
    for f in folders:
        _finished(f, env_id=env, demos_sha256="0" * 64)

    def remakes_both(argv):  # this run, and (as the other sweep) the second, from the shipped file
        for f in folders:
            json.dump({"env_id": env, "demos_sha256": shipped_sha256(env)}, open(os.path.join(f, "config.json"), "w"))

    monkeypatch.setattr(S, "mismatched", lambda runs: [])  # the fake records hold no settings
    started = _fake_sweep(monkeypatch, remakes_both)
    lines = []
    assert sweep_main([env], ["bc"], ["exp"], [1, 2], [0], 1000, 1, out, log=lines.append) == 0
    assert len(started) == 1 and any("bc-n1-s0" in a for a in started[0])
    assert "2 of the 2 to go" in lines[1]
    assert any(line.startswith("  skipped") and "bc-n2-s0" in line and "finished meanwhile" in line for line in lines)


def test_a_run_another_process_holds_is_skipped_not_started(tmp_path, monkeypatch):
    """A cell whose folder a live process holds (its lock: another sweep runs it) is passed over
    with a note; the sweep goes on with the next cell. A lock left by a dead process is no hold."""
    from wdail_np.experiments.locks import process_start
    from wdail_np.experiments.runfolder import LOCK
    import socket
    out = str(tmp_path / "sw")
    env = "InvertedPendulum-v5"
    held, free, dead = (os.path.join(out, env, n) for n in ("bc-n1-s0", "bc-n2-s0", "bc-n3-s0"))
    me = {"pid": os.getpid(), "host": socket.gethostname(), "start": process_start(os.getpid()), "started": "now"}
    os.makedirs(held)
    json.dump(me, open(os.path.join(held, LOCK), "w"))
    os.makedirs(dead)
    json.dump({**me, "start": -1}, open(os.path.join(dead, LOCK), "w"))  # a reused PID: not the holder
    started = _fake_sweep(monkeypatch, lambda argv: None)
    lines = []
    sweep_main([env], ["bc"], ["exp"], [1, 2, 3], [0], 1000, 1, out, log=lines.append)
    ran = [next(a for a in argv if a.startswith(out)) for argv in started]
    assert ran == [free, dead]
    assert any(line.startswith("  skipped") and "bc-n1-s0" in line and f"process {os.getpid()}" in line
               for line in lines)


def _finished(folder, **cfg):
    os.makedirs(folder)
    json.dump(cfg, open(os.path.join(folder, "config.json"), "w"))
    json.dump({}, open(os.path.join(folder, "summary.json"), "w"))
    return str(folder)


def test_stale_names_a_finished_run_made_from_another_demo_file(tmp_path):
    now = shipped_sha256("Hopper-v5")
    assert stale(_finished(tmp_path / "a", env_id="Hopper-v5", demos_sha256=now)) is None
    assert is_done(str(tmp_path / "a"))
    old = _finished(tmp_path / "b", env_id="Hopper-v5", demos_sha256="ab" * 32)
    assert stale(old) == f"made from demo file sha256 {'ab' * 6}..., the file shipped now is {now[:12]}..."
    assert is_done(old)  # finished, but from another file: pending for a sweep
    assert "no demo file sha256" in stale(_finished(tmp_path / "c", env_id="Hopper-v5"))
    os.makedirs(tmp_path / "d")  # not finished: not stale, just pending
    assert stale(str(tmp_path / "d")) is None and not is_done(str(tmp_path / "d"))


def test_a_grid_writes_each_tasks_default_subsample_into_its_commands_unless_one_is_given(tmp_path):
    from wdail_np.experiments.benchmark import BENCHMARK
    from wdail_np.experiments.grids import EXPERIMENTS
    def sub(runs):
        return {os.path.dirname(os.path.relpath(f, tmp_path)): a[a.index("--subsample") + 1] for f, a in runs}
    envs = ["Hopper-v5", "Walker2d-v5"]
    assert sub(grid(envs, ["wdail"], ["exp"], [1], [0], 1000, str(tmp_path))) == {"Hopper-v5": "20", "Walker2d-v5": "1"}
    assert sub(grid(envs, ["bc"], ["exp"], [1], [0], 1000, str(tmp_path), 20)) == {"Hopper-v5": "20", "Walker2d-v5": "20"}
    assert "--subsample" not in BENCHMARK["command"]  # the benchmark measures the defaults
    for name in ("exp1_reward_shapes", "exp2_algorithms"):  # the paper's grids keep every 20th pair everywhere
        assert all("--subsample 20 " in c for c in EXPERIMENTS[name]["commands"])
