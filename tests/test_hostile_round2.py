"""The command line driven by a careless or hostile user, round two: inputs the
first two hostile sets did not hold. Each test failed before the fix it names."""
from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from child_process import wait_for_line
from test_hostile import call_cli, ENV, child_env, ROOT, snapshot, start, stop
from troubleshooting_phrases import missing as missing_phrases

ROUND2_MESSAGES = (
    "must be a whole number from 1 to 1024 (the BLAS threads",
    "the runs it had started have stopped (wdail and gail ones with a checkpoint)",
    "lies inside the package's own folder",
    "holds the package itself",
    "the standard output cannot be written (",
    "which only a shell expands, and only unquoted",
    "is a run folder (it holds config.json), not a sweep's folder",
    "holds no finished run (no summary.json under it): nothing to",
)


def test_each_round2_message_is_in_troubleshooting_by_its_own_words():
    missing_code, missing_page = missing_phrases(ROUND2_MESSAGES)
    assert not missing_code and not missing_page, (missing_code, missing_page)


CLOSED = ("import os, runpy, sys\nfor fd, name in {fds}:\n    os.close(fd)\n    setattr(sys, name, None)\n"
          "sys.argv = ['wdail_np', *sys.argv[1:]]\nrunpy.run_module('wdail_np', run_name='__main__')\n")


@pytest.mark.parametrize("fds", ["((1, 'stdout'),)", "((0, 'stdin'), (1, 'stdout'))"], ids=["stdout", "stdin_stdout"])
def test_a_closed_stdout_is_not_a_traceback(tmp_path, fds):
    """``python -m wdail_np train ... >&-``: Python starts with sys.stdout None; the run finished, then
    ``sys.stdout.flush()`` at the exit raised AttributeError with a traceback (exit code 1). The run's files
    must be whole and no file of the run may have taken the closed stream's number."""
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-c", CLOSED.format(fds=fds), "train", "--algo", "bc", "--env", ENV,
                        "--steps", "50", "--out", str(out)], capture_output=True, text=True, timeout=300, cwd=ROOT,
                       env=child_env())
    assert p.returncode == 0 and p.stderr == "", (p.returncode, p.stderr)
    assert sorted(os.listdir(out)) == ["config.json", "policy.npz", "progress.csv", "summary.json"]
    assert "interrupted" not in (out / "summary.json").read_text() and (out / "config.json").read_text()[0] == "{"


def test_a_closed_stdout_with_a_refusal_still_says_it_on_stderr(tmp_path):
    p = subprocess.run([sys.executable, "-c", CLOSED.format(fds="((1, 'stdout'),)"), "train", "--algo", "bc",
                        "--env", "Nope-v5", "--out", str(tmp_path / "r")], capture_output=True, text=True,
                       timeout=120, cwd=ROOT, env=child_env())
    assert p.returncode == 2 and p.stderr.startswith("error: unknown env id 'Nope-v5'") and \
        len(p.stderr.splitlines()) == 1, p.stderr
    assert not (tmp_path / "r").exists()


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    try:  # a zombie (not yet reaped by anyone) has finished
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return True


@pytest.mark.skipif(os.name == "nt", reason="SIGTERM is TerminateProcess on Windows: no handler runs")
def test_a_sweep_sent_sigterm_stops_its_runs_and_the_next_sweep_continues_them(tmp_path):
    """``kill PID`` of a sweep: it died at once, its train runs went on orphaned (the same sweep run again
    said 'skipped ...: in use by process N' for every cell and exited 0 while they still ran). Now each
    run saves a checkpoint and stops, the sweep waits for them and says so in one line."""
    out = tmp_path / "sw"
    argv = ["sweep", "--envs", ENV, "--algos", "wdail", "--seeds", "0", "1", "--steps", "40960", "--jobs", "2",
            "--out", out]
    p, lines = start(argv)
    try:
        wait_for_line(p, lines, "  started", timeout=120)
        wait_for_line(p, lines, "  started", timeout=120)
        cells = sorted((out / ENV).iterdir())
        wait = [json.loads((c / ".wdail_np.lock").read_text())["pid"] for c in cells
                for _ in [wait_for_file(c / "checkpoint.npz")]]
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=240)
    finally:
        stop(p)
    assert p.returncode == 128 + signal.SIGTERM, err
    assert err.startswith("sweep stopped (SIGTERM): ") and len(err.splitlines()) == 1, err
    assert not any(alive(pid) for pid in wait)  # no run outlives its sweep
    for c in cells:
        assert (c / "checkpoint.npz").exists() and not (c / "summary.json").exists()
        assert not (c / ".wdail_np.sweep.lock").exists()


def wait_for_file(path: Path, timeout: float = 120):
    import time
    t_end = time.time() + timeout
    while not path.exists():
        assert time.time() < t_end, f"no {path} within {timeout} s"
        time.sleep(0.2)


PACKAGE = ROOT / "wdail_np"


@pytest.mark.parametrize("argv, flag", [
    (["train", "--algo", "bc", "--env", ENV, "--steps", "50", "--out", PACKAGE / "data"], "--out"),
    (["train", "--algo", "bc", "--env", ENV, "--steps", "50", "--out", PACKAGE / "nn" / "run"], "--out"),
    (["demo", "--steps", "2048", "--out", PACKAGE], "--out"),
    (["sweep", "--envs", ENV, "--algos", "bc", "--steps", "50", "--out", PACKAGE / "data" / "sw"], "--out"),
    (["bench", "--iterations", "1", "--json", PACKAGE / "cli.py"], "--json"),
    (["horizons", "--out", PACKAGE / "data" / f"{ENV}_curve.csv"], "--out"),
    (["plot", "RUN", "--out", PACKAGE / "io" / "curve.png"], "--out"),
], ids=["train_data", "train_code", "demo_package", "sweep_data", "bench_source", "horizons_data", "plot_code"])
def test_nothing_is_written_into_the_package(argv, flag, capsys, tmp_path):
    """``train --out wdail_np/data`` wrote config.json, policy.npz, progress.csv and summary.json beside the
    shipped demonstrations; ``bench --json wdail_np/cli.py`` would have replaced the package's own code."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "progress.csv").write_text("env_steps\n")
    before = snapshot(PACKAGE / "data"), (PACKAGE / "cli.py").read_bytes(), sorted(os.listdir(PACKAGE)), \
        sorted(os.listdir(PACKAGE / "nn")), sorted(os.listdir(PACKAGE / "io"))
    r = call_cli([str(run) if a == "RUN" else str(a) for a in argv], capsys)
    assert r.code == 2 and r.err.startswith(f"error: {flag} ") and "lies inside the package's own folder" in r.err \
        and len(r.err.splitlines()) == 1, r.err
    assert (snapshot(PACKAGE / "data"), (PACKAGE / "cli.py").read_bytes(), sorted(os.listdir(PACKAGE)),
            sorted(os.listdir(PACKAGE / "nn")), sorted(os.listdir(PACKAGE / "io"))) == before


@pytest.mark.parametrize("command", ["train", "sweep"])
def test_a_run_folder_that_holds_the_package_is_refused(command, capsys, tmp_path):
    """``train --out .`` in a clone's root: the run's files landed beside README.md and the package."""
    argv = (["train", "--algo", "bc", "--env", ENV, "--steps", "50"] if command == "train" else
            ["sweep", "--envs", ENV, "--algos", "bc", "--steps", "50", "--print-commands"])
    r = call_cli([*argv, "--out", str(ROOT)], capsys)
    assert r.code == 2 and "holds the package itself" in r.err and len(r.err.splitlines()) == 1, r.err
    assert not (ROOT / "config.json").exists() and not (ROOT / ENV).exists()


def test_the_package_still_writes_where_it_keeps_results(capsys):
    """``sweep --out wdail_np/results/...`` (the experiments' grids) and ``expert --out wdail_np/data/X.npz``
    (how the shipped demonstrations are recorded) pass the check."""
    from wdail_np.experiments.paths import check_not_the_package
    check_not_the_package("--out", str(PACKAGE / "results" / "exp9"), True, "the sweep's folder")
    check_not_the_package("--out", str(PACKAGE / "data" / "Ant-v5.npz"), False, "the demo file to write (FILE.npz)")
    with pytest.raises(ValueError, match="lies inside the package's own folder"):
        check_not_the_package("--out", str(PACKAGE / "data" / "Ant-v5.npz"), False, "the JSON file to write")


def test_a_folder_named_like_an_option_is_run_and_named_pastably(tmp_path, capsys, monkeypatch):
    """``sweep --out=-sw``: every run FAILED (each train read ``--out -sw/...`` as an option:
    'argument --out: expected one argument'), and the recorded command and the suggested resume
    command named ``-sw`` where no command line can take it."""
    monkeypatch.chdir(tmp_path)
    r = call_cli(["sweep", "--envs", ENV, "--algos", "bc", "--steps", "50", "--jobs", "1", "--out=-sw"], capsys)
    assert r.code == 0 and "FAILED" not in r.out, r
    assert (tmp_path / "-sw" / ENV / "bc-n4-s0" / "summary.json").exists()
    from wdail_np import cli
    recorded = json.loads((tmp_path / "-sw" / "sweep_commands.json").read_text())[0]["command"]
    assert cli.build_parser().parse_args(shlex.split(recorded)[3:]).out == "./-sw"
    from wdail_np.experiments.run_files import resume_command
    assert cli.build_parser().parse_args(shlex.split(resume_command("-run"))[3:]).resume == "./-run"


def cli_child(argv, env=None, **kw):
    return subprocess.run([sys.executable, "-m", "wdail_np", *map(str, argv)], capture_output=True, text=True,
                          timeout=300, cwd=ROOT, env={**child_env(), **(env or {})}, **kw)


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (a device that is always full)")
@pytest.mark.parametrize("argv", [["gradcheck"], ["train", "--algo", "bc", "--env", ENV, "--steps", "50", "--out", "RUN"]],
                         ids=["gradcheck", "train"])
def test_a_full_stdout_is_named_as_the_output(tmp_path, argv):
    """``... > /dev/full``: 'error: a file cannot be written: the disk is full', which names no file."""
    with open("/dev/full", "w") as full:
        p = subprocess.run([sys.executable, "-m", "wdail_np", *[str(tmp_path / "r") if a == "RUN" else a
                                                               for a in argv]],
                           stdout=full, stderr=subprocess.PIPE, text=True, timeout=300, cwd=ROOT, env=child_env())
    assert p.returncode == 2 and p.stderr.startswith("error: the standard output cannot be written (") \
        and len(p.stderr.splitlines()) == 1, p.stderr


@pytest.fixture(scope="module")
def bc_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bc") / "run"
    assert cli_child(["train", "--algo", "bc", "--env", ENV, "--steps", "200", "--out", out]).returncode == 0
    return out


@pytest.mark.parametrize("env", [{"MPLBACKEND": "bogus"}, {"MPLBACKEND": "qtagg"}, {"MPLCONFIGDIR": "FILE"},
                                 {"MPLCONFIGDIR": "MISSING/sub"}, {"HOME": "FILE", "XDG_CONFIG_HOME": "FILE/x",
                                                                   "XDG_CACHE_HOME": "FILE/y"}],
                         ids=["backend_typo", "backend_gui", "configdir_file", "configdir_missing", "home_a_file"])
def test_matplotlib_settings_for_other_sessions_do_not_disturb_plot(tmp_path, bc_run, env):
    """MPLBACKEND=bogus: 'error: Key backend: 'bogus' is not a valid value ...' naming no variable;
    MPLCONFIGDIR naming a file: matplotlib's warning with a raw '[Errno 17] File exists'; HOME a file:
    the same with '[Errno 20] Not a directory'."""
    (tmp_path / "f").write_text("x")
    env = {k: v.replace("FILE", str(tmp_path / "f")).replace("MISSING", str(tmp_path / "m")) for k, v in env.items()}
    p = cli_child(["plot", bc_run, "--out", tmp_path / "c.png"], env=env)
    assert p.returncode == 0 and p.stderr == "" and (tmp_path / "c.png").exists(), p.stderr


INTERRUPT_AT = ("import runpy, sys\nclass Hook:\n    def find_spec(self, name, path=None, target=None):\n"
                "        if name == {module!r}:\n            raise KeyboardInterrupt\n"
                "sys.meta_path.insert(0, Hook())\nsys.argv = ['-m', 'gradcheck']\n"
                "runpy.run_module('wdail_np', run_name='__main__', alter_sys=True)\n")


@pytest.mark.parametrize("module", ["numpy", "wdail_np.cli", "wdail_np.experiments.train"])
def test_ctrl_c_while_the_libraries_load_is_one_line(module):
    """Ctrl-C in the first second of a command (while numpy and the package load): a
    KeyboardInterrupt traceback through importlib. The Ctrl-C is made to land in that import here."""
    p = subprocess.run([sys.executable, "-c", INTERRUPT_AT.format(module=module)], capture_output=True, text=True,
                       timeout=120, cwd=ROOT, env=child_env())
    assert p.returncode == 130 and p.stderr == "error: interrupted\n", (p.returncode, p.stderr)


@pytest.mark.parametrize("argv, flag", [
    (["train", "--algo", "bc", "--env", ENV, "--steps", "50", "--out", "~/wdail_np_red_team_run"], "--out"),
    (["train", "--algo", "bc", "--env", ENV, "--steps", "50", "--out", "r", "--demos", "~/d.npz"], "--demos"),
    (["plot", "~nosuchuser_x/run", "--out", "c.png"], "plot"),
], ids=["out", "demos", "other_user"])
def test_a_tilde_no_shell_expanded_is_refused(tmp_path, capsys, monkeypatch, argv, flag):
    """``--out "~/runs"`` (quoted): a folder named '~' was made in the current folder and the run went there."""
    monkeypatch.chdir(tmp_path)
    r = call_cli(argv, capsys)
    assert r.code == 2 and r.err.startswith(f"error: {flag} '~") and "which only a shell expands" in r.err \
        and len(r.err.splitlines()) == 1, r.err
    assert os.listdir(tmp_path) == []


def test_a_folder_really_named_tilde_is_used(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "~").mkdir()
    r = call_cli(["train", "--algo", "bc", "--env", ENV, "--steps", "50", "--out", "~/run"], capsys)
    assert r.code == 0 and (tmp_path / "~" / "run" / "summary.json").exists(), r


@pytest.mark.parametrize("what", ["run_folder", "empty"])
def test_summarize_of_a_folder_without_a_sweep_writes_nothing(tmp_path, bc_run, capsys, what):
    """``sweep --summarize --out RUN`` (a run folder, perhaps one being trained) or an empty folder: an
    empty summary.csv was written into it, 'wrote .../summary.csv', exit code 0."""
    import shutil
    target = tmp_path / "t"
    if what == "run_folder":
        shutil.copytree(bc_run, target)
    else:
        target.mkdir()
    before = sorted(os.listdir(target))
    r = call_cli(["sweep", "--summarize", "--out", str(target)], capsys)
    assert r.code == 2 and len(r.err.splitlines()) == 1 and ("is a run folder" if what == "run_folder" else
                                                            "holds no finished run") in r.err, r.err
    assert sorted(os.listdir(target)) == before
