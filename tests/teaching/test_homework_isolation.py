"""No student code stops the grader: each workspace file is imported, and each function graded,
in a child process with a time limit; what the code does (loops, exits, crashes, prints) is
reported against the function or the file and line, and the rest is still graded, by
``grade``, by the gradebook of a class and by ``train --homework``."""
from __future__ import annotations

import csv
import os
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from wdail_np.cli import main
from wdail_np.teaching.homework import workspace as hw

ROOT = Path(__file__).resolve().parents[2]
LIMIT = 1.0  # seconds per function: short, so that a loop costs the test little


def _append(ws: Path, chapter: str, code: str) -> None:
    path = hw.chapter_file(str(ws), chapter)
    path.write_text(path.read_text(encoding="utf-8") + textwrap.dedent(code), encoding="utf-8")


def _line_of(ws: Path, chapter: str, text: str) -> int:
    lines = hw.chapter_file(str(ws), chapter).read_text(encoding="utf-8").splitlines()
    return [i for i, line in enumerate(lines, 1) if text in line][-1]  # the appended one


def _snapshot(ws: Path) -> dict:
    return {str(p.relative_to(ws)): (p.stat().st_mtime_ns, p.read_bytes() if p.is_file() else None)
            for p in sorted(ws.rglob("*"))}


def _running(pid: int) -> bool:
    """Whether ``pid`` is a live process (a zombie waiting for its reaper is not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")


def _hostile(tmp_path: Path) -> Path:
    """A workspace whose every chapter does something that would stop an unprotected grader."""
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    pidfile = tmp_path / "sleeper.pid"
    _append(ws, "ch01", f"""
        def linear_backward(dz, cache):
            import subprocess
            print("looking for dx")
            sleeper = subprocess.Popen(["sleep", "300"])  # a process of its own, left behind
            open({str(pidfile)!r}, "w").write(str(sleeper.pid))
            while True:
                pass

        def tanh_backward(dy, cache):
            print("tanh_backward was called")
            return dy * (1.0 - np.tanh(cache[0]) ** 2), {{}}
    """)
    _append(ws, "ch02", """
        def input_gradient(net, params, x):
            return None

        def input_gradient_backward(dg, cache):
            x = cache.hs[0] if hasattr(cache, "hs") else None
            return np.full((dg.shape[0], cache.params["W0"].shape[0]), np.nan), \\
                {k: np.full_like(v, np.nan) for k, v in cache.params.items()}
    """)
    _append(ws, "ch03", """
        import sys
        print("leaving now")
        sys.exit(0)  # the exit at import
    """)
    _append(ws, "ch04", """
        import os
        os._exit(0)  # the hard exit at import
    """)
    _append(ws, "ch06", """
        def bc_loss_and_grads(policy, obs_n, actions:
            return 0
    """)
    _append(ws, "ch09", """
        import os, signal

        def sigmoid(x):
            return np.zeros(len(x) - 1)  # the wrong shape

        def exp(x):
            raise ValueError("no idea")

        def softplus(x):
            os.kill(os.getpid(), signal.SIGKILL)  # the process dies

        def neg_exp(x):
            raise KeyboardInterrupt  # as if Ctrl-C

        def log_sigmoid(x):
            return float(input("x? "))  # waits for input that never comes
    """)
    return ws


def test_no_student_code_stops_the_grader(tmp_path, capsys):
    ws = _hostile(tmp_path)
    before = _snapshot(ws)
    t0 = time.monotonic()
    r = {x.name: x for x in hw.grade(str(ws), log=None, timeout=LIMIT)}
    elapsed = time.monotonic() - t0
    assert elapsed < 30, elapsed  # one time limit (the loop), the rest at once
    # the endless loop: its own FAIL, what it printed kept, the process it started killed with it
    assert r["linear_backward"].status == "fail"
    assert r["linear_backward"].diagnosis == "timed out after 1 s: does it loop forever?"
    assert "looking for dx" in r["linear_backward"].output
    sleeper = int((tmp_path / "sleeper.pid").read_text())
    deadline = time.monotonic() + 5
    while _running(sleeper) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _running(sleeper), "the process the student's code started outlived the grading"
    # the functions after it are graded by a fresh child
    assert r["tanh_backward"].passed and set(r["tanh_backward"].output.splitlines()) == {"tanh_backward was called"}
    assert r["mlp_backward"].status == "skipped"
    # None and NaN
    assert r["input_gradient"].status == "fail" and "got NoneType" in r["input_gradient"].diagnosis
    assert r["input_gradient_backward"].status == "fail"
    assert "is not finite (NaN or inf)" in r["input_gradient_backward"].diagnosis
    # sys.exit, os._exit and a syntax error at import: against the file and line
    exit_line = _line_of(ws, "ch03", "sys.exit(0)")
    for name in ("gradient_penalty", "wgan_gp_loss"):
        assert r[name].status == "fail"
        assert r[name].diagnosis.startswith(f"ch03_critic_loss.py cannot be loaded: sys.exit(0) at line {exit_line}")
    assert r["gradient_penalty"].output == "leaving now\n"
    hard_line = _line_of(ws, "ch04", "os._exit(0)")
    for name in ("gae", "gaussian_log_prob_backward", "clipped_surrogate"):
        assert r[name].diagnosis.startswith(f"ch04_ppo.py cannot be loaded: os._exit(0) at line {hard_line}"), r[name]
    syntax_line = _line_of(ws, "ch06", "def bc_loss_and_grads(policy")
    assert f"ch06_bc.py cannot be loaded: SyntaxError line {syntax_line}" in r["bc_loss_and_grads"].diagnosis
    # in a call: a wrong shape, an exception, a killed process, KeyboardInterrupt, input()
    assert "has shape (120,), expected (121,)" in r["sigmoid"].diagnosis
    assert f"raised ValueError at line {_line_of(ws, 'ch09', 'no idea')}: no idea" in r["exp"].diagnosis
    assert "killed by SIGKILL" in r["softplus"].diagnosis
    ki_line = _line_of(ws, "ch09", "raise KeyboardInterrupt")
    assert r["neg_exp"].diagnosis == f"stopped the grading: KeyboardInterrupt line {ki_line}"
    assert "raised EOFError" in r["log_sigmoid"].diagnosis
    assert all(x.status != "pass" for n, x in r.items() if n != "tanh_backward")
    # the grader wrote nothing into the workspace (no __pycache__ either)
    assert _snapshot(ws) == before
    # the command: exit code 1 and the report, not a silent 0
    assert main(["grade", "ch03", "--dir", str(ws), "--timeout", "1"]) == 1
    out = " ".join(capsys.readouterr().out.split())
    assert f"FAIL - ch03_critic_loss.py cannot be loaded: sys.exit(0) at line {exit_line}" in out
    assert "printed: | leaving now" in out and "0 correct" in out


def test_an_import_that_never_ends_fails_its_file_only(tmp_path):
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    _append(ws, "ch04", "\nimport time\nwhile True:\n    time.sleep(0.01)\n")
    _append(ws, "ch09", "\ndef sigmoid(x):\n    return 1.0 / (1.0 + np.exp(-np.clip(x, -500, 500)))\n")
    r = {x.name: x for x in hw.grade(str(ws), log=None, timeout=LIMIT)}
    assert r["gae"].diagnosis == ("ch04_ppo.py cannot be loaded: importing it timed out after 1 s: does it loop "
                                  "forever (or wait) at import?")
    assert r["clipped_surrogate"].status == "fail"
    assert r["sigmoid"].passed and r["linear_backward"].status == "skipped"
    with pytest.raises(hw.HomeworkError, match="homework function gae .*timed out after 1 s"):
        hw.load_workspace(str(ws), hw.TRAINING_FUNCTIONS, timeout=LIMIT)


def test_bad_timeout_and_missing_folders_are_one_line_errors(tmp_path, capsys):
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    assert main(["grade", "--dir", str(ws), "--timeout", "0"]) == 2
    assert "--timeout must be a number of seconds > 0, got 0.0" in capsys.readouterr().err
    assert main(["grade", "--dir", str(ws), str(tmp_path / "nobody"), str(tmp_path / "class*")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no homework folder" in err and "nobody" in err and "class*" in err
    assert main(["grade", "--dir", str(ws), str(ws), "ch04"]) == 2
    assert "a chapter (ch04) goes before --dir: grade ch04 --dir A B" in capsys.readouterr().err
    assert main(["grade", "--dir", str(tmp_path / "nobody")]) == 2  # one folder: how to make it
    assert "does not exist; create it with 'python -m wdail_np homework init" in capsys.readouterr().err
    for bad, what in (("/dev/null", "not a regular file"), (str(tmp_path), "a folder"), ("", "empty")):
        assert main(["grade", "--dir", str(ws), "--csv", bad]) == 2
        assert f"--csv {bad!r} is {what}" in capsys.readouterr().err
    assert main(["train", "--algo", "bc", "--env", ENV, "--out", str(tmp_path / "run"), "--homework-timeout", "5"]) == 2
    assert "--homework-timeout limits the functions of --homework DIR" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
    assert main(["train", "--algo", "bc", "--env", ENV, "--out", str(tmp_path / "run"), "--homework", str(ws),
                 "--homework-timeout", "nan"]) == 2
    assert "--homework-timeout must be a number of seconds > 0, got nan" in capsys.readouterr().err


# --------------------------------------------------------------------------------------------
# the gradebook
# --------------------------------------------------------------------------------------------
def _reference(name: str) -> str:
    return f"__import__('wdail_np.teaching.homework.reference', fromlist=['_']).REFERENCE[{name!r}]"


def _class(root: Path, n: int = 30) -> dict[str, str]:
    """``n`` workspaces under ``root``: what each is (fresh, correct, broken, exiting, hanging)."""
    kinds = {}
    for i in range(n):
        ws = root / f"student{i:02d}"
        hw.init(str(ws), log=None)
        kind = {0: "hanging", 1: "exits", 2: "syntax", 3: "syntax", 4: "wrong"}.get(i, "correct" if i % 3 else "fresh")
        if kind == "correct":
            for name in ("linear_backward", "gae", "sigmoid"):
                _append(ws, hw.TASKS[name].chapter, f"\n{name} = {_reference(name)}\n")
        elif kind == "hanging":
            _append(ws, "ch09", "\ndef sigmoid(x):\n    while True:\n        pass\n")
            _append(ws, "ch01", f"\nlinear_backward = {_reference('linear_backward')}\n")
        elif kind == "exits":
            _append(ws, "ch01", "\nimport os\nos._exit(3)\n")
        elif kind == "syntax":
            _append(ws, "ch04", "\ndef gae(:\n")
        elif kind == "wrong":
            _append(ws, "ch01", "\ndef linear_backward(dz, cache):\n    x, W = cache\n"
                                "    return -(dz @ W.T), {'W': x.T @ dz, 'b': dz.sum(axis=0)}\n")
        kinds[str(ws)] = kind
    return kinds


@pytest.mark.slow
def test_gradebook_of_a_class(tmp_path, capsys):
    """30 workspaces, some broken, one hanging, graded in one command; the CSV checked row by row."""
    kinds = _class(tmp_path / "class")
    book = tmp_path / "grades.csv"
    t0 = time.monotonic()
    code = main(["grade", "--dir", str(tmp_path / "class" / "student*"), "--csv", str(book), "--timeout", "1"])
    assert code == 1 and time.monotonic() - t0 < 120
    out = capsys.readouterr().out
    assert out.count("\n") == 32 and "[30/30]" in out and "30 workspaces graded, 5 with a failing function" in out
    assert out.startswith("hidden cases from seed ")
    assert f"[1/30] {tmp_path / 'class' / 'student00'}: 2 of 16 attempted, 1 correct; FAIL: sigmoid" in out
    with open(book, newline="", encoding="utf-8") as f:
        students = list(csv.DictReader(f))
    assert [r["workspace"] for r in students] == sorted(kinds)
    with open(tmp_path / "grades_functions.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["workspace", "chapter", "function", "status", "points", "max_points", "rel_error",
                             "seconds", "case", "diagnosis", "flags"]
    assert len(rows) == 30 * len(hw.TASKS)
    by = {(r["workspace"], r["function"]): r for r in rows}
    assert [r["workspace"] for r in rows[::len(hw.TASKS)]] == sorted(kinds)
    for ws, kind in kinds.items():
        statuses = {n: by[ws, n]["status"] for n in hw.TASKS}
        if kind == "fresh":
            assert set(statuses.values()) == {"skipped"}
        elif kind == "correct":
            assert {n for n, s in statuses.items() if s == "pass"} == {"linear_backward", "gae", "sigmoid"}
            assert all(0 <= float(by[ws, n]["rel_error"]) <= 1e-6 for n in ("linear_backward", "gae", "sigmoid"))
        elif kind == "hanging":
            assert by[ws, "sigmoid"]["diagnosis"] == "timed out after 1 s: does it loop forever?"
            assert float(by[ws, "sigmoid"]["seconds"]) >= 1.0
            assert statuses["linear_backward"] == "pass" and statuses["exp"] == "skipped"
        elif kind == "exits":
            assert {statuses[n] for n in ("linear_backward", "tanh_backward", "mlp_backward")} == {"fail"}
            assert "os._exit(3) at line" in by[ws, "tanh_backward"]["diagnosis"]
            assert statuses["gae"] == "skipped"
        elif kind == "syntax":
            assert "ch04_ppo.py cannot be loaded: SyntaxError line" in by[ws, "clipped_surrogate"]["diagnosis"]
        elif kind == "wrong":
            assert by[ws, "linear_backward"]["status"] == "fail"
            assert "dx is −1 × the truth: a sign?" in by[ws, "linear_backward"]["diagnosis"]
            assert by[ws, "linear_backward"]["rel_error"] == "1.000e+00"


def test_gradebook_of_a_few_and_one_with_its_card(tmp_path, capsys):
    kinds = _class(tmp_path / "class", 6)
    book = tmp_path / "grades.csv"
    folders = sorted(kinds)
    assert main(["grade", "ch01", "--dir", *folders[1:], "--csv", str(book)]) == 1  # 5 workspaces, no hanging one
    out = capsys.readouterr().out
    assert "[5/5]" in out and "homework in" not in out  # a line per workspace, no report cards
    with open(tmp_path / "grades_functions.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 5 * 3 and {r["chapter"] for r in rows} == {"ch01"}
    assert main(["grade", "ch01", "--dir", folders[5], "--csv", str(book)]) == 0
    out = capsys.readouterr().out
    assert "homework in" in out and "[1/1]" in out  # one workspace: its card, and the gradebook
    with open(tmp_path / "grades_functions.csv", newline="", encoding="utf-8") as f:
        assert [r["status"] for r in csv.DictReader(f)] == ["pass", "skipped", "skipped"]


@pytest.mark.slow
def test_pytest_route_fails_only_the_hanging_function(tmp_path):
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    _append(ws, "ch01", "\ndef linear_backward(dz, cache):\n    while True:\n        pass\n")
    _append(ws, "ch01", "\ndef tanh_backward(dy, cache):\n    return dy * (1.0 - np.tanh(cache[0]) ** 2), {}\n")
    env = {**os.environ, "WDAIL_HOMEWORK": str(ws), "WDAIL_HOMEWORK_TIMEOUT": "1", "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, "-m", "pytest", "-n", "0", "-p", "no:cacheprovider", "-q",
                          "tests/teaching/test_homework.py::test_homework"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 1, run.stdout[-2000:]
    assert "1 failed, 1 passed" in run.stdout and "timed out after 1 s: does it loop forever?" in run.stdout
    assert not list(ws.rglob("__pycache__"))


# --------------------------------------------------------------------------------------------
# train --homework
# --------------------------------------------------------------------------------------------
ENV = "InvertedPendulum-v5"
TRAIN = ["train", "--algo", "wdail", "--env", ENV, "--steps", "1024", "--eval-every", "1024", "--eval-episodes", "1"]


def test_train_refuses_a_workspace_whose_function_hangs_before_anything_is_written(tmp_path, capsys):
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    _append(ws, "ch04", "\ndef gae(rewards, values, next_values, terminated, truncated, gamma, lam):\n"
                        "    while True:\n        pass\n")
    run = tmp_path / "run"
    t0 = time.monotonic()
    assert main([*TRAIN, "--out", str(run), "--homework", str(ws), "--homework-timeout", "1"]) == 2
    assert time.monotonic() - t0 < 60 and not run.exists()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error: homework function gae (ch04_ppo.py) fails its grade" in err
    assert "timed out after 1 s" in err


@pytest.mark.slow
@pytest.mark.parametrize("trouble", ["hangs", "raises", "truncates"])
def test_train_ends_naming_a_function_that_hangs_or_raises_in_the_run(tmp_path, capsys, trouble):
    """The function passes its grade (its cases are short), then hangs, raises or returns too
    short arrays on a rollout: the run ends with a message naming it (or, where the package's
    code fails on what it returned, the homework functions in use), and the checkpoint written
    at the start is kept."""
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    act = {"hangs": "while True: pass", "raises": "raise RuntimeError('too long for me')",
           "truncates": "return tuple(a[:40] for a in _package_gae(rewards, values, next_values, terminated, "
                        "truncated, gamma, lam))"}[trouble]
    _append(ws, "ch04", f"""
        from wdail_np.rl.rollout import gae as _package_gae

        def gae(rewards, values, next_values, terminated, truncated, gamma, lam):
            if len(rewards) > 100:  # the grading's streams are 40 steps long at most
                {act}
            return _package_gae(rewards, values, next_values, terminated, truncated, gamma, lam)
    """)
    run = tmp_path / "run"
    t0 = time.monotonic()
    assert main([*TRAIN, "--out", str(run), "--homework", str(ws), "--homework-timeout", "2"]) == 2
    assert time.monotonic() - t0 < 120
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    if trouble == "truncates":
        assert "in a run with the homework functions gae: one of them may return something the package cannot use" in err
        assert f"the last checkpoint is kept in {run / 'checkpoint.npz'}" in err
    else:
        why = "did not return within 2 s during training" if trouble == "hangs" else "raised RuntimeError: too long for me"
        assert err.startswith(f"error: homework function gae ({hw.chapter_file(str(ws), 'ch04')}) {why}"), err
        assert f"its last checkpoint is kept in {run / 'checkpoint.npz'}" in err
        assert f"--resume {run} --homework {ws}" in err
    assert (run / "checkpoint.npz").is_file() and (run / "config.json").is_file()
    assert not (run / "summary.json").exists()


def test_check_in_a_notebook_cell_has_a_time_limit_too():
    def stuck(dy, cache):
        while True:
            try:
                pass
            except BaseException:  # not even this keeps it going
                pass
    t0 = time.monotonic()
    r = hw.check("tanh_backward", stuck, log=None, timeout=LIMIT)
    assert r.status == "fail" and r.diagnosis == "timed out after 1 s: does it loop forever?"
    assert time.monotonic() - t0 < 15
    assert hw.check("tanh_backward", lambda dy, cache: (dy * (1 - __import__("numpy").tanh(cache[0]) ** 2), {}),
                    log=None, timeout=LIMIT).passed
    for stop, says in ((lambda dy, cache: os._exit(0), "os._exit(0) at line"), (lambda dy, cache: sys.exit(2),
                                                                                 "sys.exit(2) at line")):
        r = hw.check("tanh_backward", stop, log=None, timeout=LIMIT)  # the kernel (this process) lives on
        assert r.status == "fail" and says in r.diagnosis, r.line()


def test_guarded_functions_end_a_run_naming_themselves():
    import signal
    from wdail_np.experiments.overrides import HomeworkFunctionError, guarded

    def loops(x):
        while True:
            pass

    def exits(x):
        os._exit(0)  # would end the training process

    def raises(x):
        return 1 / 0

    handler = signal.getsignal(signal.SIGALRM)
    g = guarded({"gae": loops, "sigmoid": exits, "exp": raises, "softplus": lambda x: 2 * x}, LIMIT,
                {"gae": "hw/ch04_ppo.py"}, "hw")
    for name, says in (("gae", "homework function gae (hw/ch04_ppo.py) did not return within 1 s during training"),
                       ("sigmoid", "homework function sigmoid called os._exit(0) during training"),
                       ("exp", "homework function exp raised ZeroDivisionError: division by zero during training")):
        with pytest.raises(HomeworkFunctionError, match=re.escape(says)) as e:
            g[name](1.0)
        assert e.value.name == name and e.value.workspace == "hw"
    assert g["softplus"](2.0) == 4.0 and g["softplus"].__wrapped__(1.0) == 2.0
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0) and signal.getsignal(signal.SIGALRM) is handler
    assert guarded(None, LIMIT) is None and guarded({}, LIMIT) == {}
