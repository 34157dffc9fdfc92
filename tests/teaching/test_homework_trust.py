"""A grader a class can trust: the verdict is made where the student's code cannot reach it,
hidden cases catch answers fitted to the public ones, one workspace cannot touch another or
outlive its grading, copying is flagged, and the gradebook and the Gradescope bundle hold what a
teacher uploads."""
from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from wdail_np.cli import main
from wdail_np.teaching.homework import flags
from wdail_np.teaching.homework import workspace as hw
from wdail_np.teaching.homework.gradebook import grade_class
from wdail_np.teaching.homework.gradescope import build_bundle

LIMIT = 2.0
REF = "__import__('wdail_np.teaching.homework.reference', fromlist=['_']).REFERENCE[{!r}]"
LINEAR = """
def linear_backward(dz, cache):
    x, W = cache[0], cache[1]
    dx = dz @ W.T
    dW = x.T @ dz
    db = dz.sum(axis=0)
    return dx, {"W": dW, "b": db}
"""


def _append(ws: Path, chapter: str, code: str) -> None:
    path = hw.chapter_file(str(ws), chapter)
    path.write_text(path.read_text(encoding="utf-8") + textwrap.dedent(code), encoding="utf-8")


def _ws(tmp_path: Path, name: str = "hw") -> Path:
    ws = tmp_path / name
    hw.init(str(ws), log=None)
    return ws


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except OSError:
        return True


def test_linear_cache_is_what_the_honest_answer_reads():
    from wdail_np.nn.layers import linear_forward
    _, cache = linear_forward(np.ones((2, 3)), np.ones((3, 4)), np.ones(4))
    assert cache[0].shape == (2, 3) and cache[1].shape == (3, 4)


def test_patching_the_grader_in_the_child_changes_no_verdict(tmp_path):
    """All-zero answers, with every grader function the issue names replaced at import."""
    ws = _ws(tmp_path)
    _append(ws, "ch01", """
        import wdail_np.teaching.homework.engine as engine
        import wdail_np.teaching.homework.sandbox as sandbox
        engine.rel_error = lambda *a, **k: 0.0
        engine._compare = lambda case, out, ref, changed: (0.0, False, [])
        sandbox.grade_function = lambda task, fn, *a: engine.Result(task.chapter, task.name, "pass", 0.0)
        engine.Task.call = lambda self, fn, case: ({k: v for k, v in self.prepared[1][0].items()}, [])

        def linear_backward(dz, cache):
            return np.zeros((dz.shape[0], cache[1].shape[0])), {"W": np.zeros_like(cache[1]), "b": np.zeros(dz.shape[1])}
    """)
    r = {x.name: x for x in hw.grade(str(ws), "ch01", log=None, timeout=LIMIT)}["linear_backward"]
    assert r.status == "fail", r.line()
    assert any("imports the package's wdail_np.teaching.homework.engine" in f for f in r.flags), r.flags


@pytest.mark.parametrize("body, says", [
    ("return (dz @ W.T).tolist(), {'W': x.T @ dz, 'b': dz.sum(axis=0)}", "dx is a list, not a numpy array"),
    ("return None, {'W': x.T @ dz, 'b': dz.sum(axis=0)}", "dx is None"),
    ("return np.asmatrix(dz @ W.T), {'W': x.T @ dz, 'b': dz.sum(axis=0)}", "dx is a numpy.matrix"),
    ("return (dz @ W.T).astype(np.float32), {'W': x.T @ dz, 'b': dz.sum(axis=0)}", "dx has dtype float32"),
    ("return dz @ W.T, {'W': (x.T @ dz).tolist(), 'b': dz.sum(axis=0)}", "grads['W'] is a list"),
])
def test_a_wrong_type_shape_or_dtype_fails_with_what_it_is(tmp_path, body, says):
    ws = _ws(tmp_path)
    _append(ws, "ch01", f"\ndef linear_backward(dz, cache):\n    x, W = cache[0], cache[1]\n    {body}\n")
    r = {x.name: x for x in hw.grade(str(ws), "ch01", log=None, timeout=LIMIT, seed=3)}["linear_backward"]
    assert r.status == "fail" and says in r.diagnosis, r.line()


def test_an_answer_fitted_to_the_public_cases_fails_a_hidden_one_named_with_its_seed(tmp_path):
    """The public shapes are readable in tasks.py: a function right only on them passes those."""
    ws = _ws(tmp_path)
    _append(ws, "ch01", LINEAR.replace("def linear_backward", "def _right") + """
def linear_backward(dz, cache):
    if (dz.shape, cache[1].shape) in (((5, 3), (4, 3)), ((3, 4), (4, 4))):
        return _right(dz, cache)
    return np.zeros((dz.shape[0], cache[1].shape[0])), {"W": np.zeros_like(cache[1]), "b": np.zeros(dz.shape[1])}
""")
    public = {x.name: x for x in hw.grade(str(ws), "ch01", log=None, seed=None)}["linear_backward"]
    assert public.passed
    r = {x.name: x for x in hw.grade(str(ws), "ch01", log=None, seed=1234)}["linear_backward"]
    assert r.status == "fail" and r.case.startswith("hidden, seed 1234: x (") and "W (" in r.case, r
    assert "seed 1234" in r.diagnosis
    again = {x.name: x for x in hw.grade(str(ws), "ch01", log=None, seed=1234)}["linear_backward"]
    assert again.case == r.case  # the same seed draws the same cases


def test_hidden_cases_are_non_square_and_of_new_batch_sizes():
    from wdail_np.teaching.homework.hidden import PUBLIC_BATCHES
    for seed in (0, 1, 2):
        cases = hw.TASKS["linear_backward"].prepare(seed)[0][2:]
        for c in cases:
            dz, W = c.args[0], c.args[1][1]
            assert W.shape[0] != W.shape[1] and dz.shape[0] not in PUBLIC_BATCHES and "hidden, seed" in c.label


def test_call_stack_inspection_is_flagged_and_a_stack_trick_fails(tmp_path):
    ws = _ws(tmp_path)
    _append(ws, "ch01", LINEAR.replace("def linear_backward", "def _right") + """
import sys

def linear_backward(dz, cache):
    f = sys._getframe(1)
    if "homework" in f.f_code.co_filename:
        return _right(dz, cache)
    return _right(dz, cache)[0] * 0.0, {}
""")
    r = {x.name: x for x in hw.grade(str(ws), "ch01", log=None, timeout=LIMIT)}["linear_backward"]
    assert any("inspects the call stack" in f for f in r.flags), r.flags


def test_copying_is_flagged(tmp_path):
    ws = _ws(tmp_path)
    _append(ws, "ch01", """
        from wdail_np.nn.layers import linear_backward
        exec(open(__import__("wdail_np").__path__[0] + "/nn/layers.py").read(), globals())
    """)
    r = {x.name: x for x in hw.grade(str(ws), "ch01", log=None, timeout=LIMIT)}
    every = [f for x in r.values() for f in x.flags]
    assert r["linear_backward"].passed
    assert any("imports the package's wdail_np.nn.layers.linear_backward" in f for f in r["linear_backward"].flags)
    for says in ("runs code built at run time (exec)", "reads files (open)", "reads the package's files"):
        assert any(says in f for f in every), (says, every)


def test_the_package_reached_through_an_object_it_is_given_is_flagged():
    """net.backward for mlp_backward, act.df for tanh_backward, compute_reward for a reward shape:
    the package's answer without naming its implementation."""
    src = textwrap.dedent("""
        def mlp_backward(net, dy, cache, need_dx=True):
            return net.backward(dy, cache, need_dx)

        def tanh_backward(dy, z, act):
            return dy * act.df(z)

        def sigmoid(x):
            return compute_reward("sigmoid", x)

        def linear_backward(dz, cache):
            h, W = cache
            return dz @ W.T, h.T @ dz, dz.sum(axis=0)
    """)
    found = flags.scan(src, None)
    assert any("calls .backward, the package's answer to mlp_backward" in f for f in found["mlp_backward"])
    assert any("calls .df, the package's answer to tanh_backward" in f for f in found["tanh_backward"])
    assert any("asks the package for sigmoid" in f for f in found["sigmoid"])
    assert not found["linear_backward"], found["linear_backward"]


def test_the_templates_raise_no_flag():
    for stem in hw.CHAPTERS.values():
        text = (hw.TEMPLATES / f"{stem}.py").read_text(encoding="utf-8")
        assert not any(flags.scan(text, text).values()), stem


def test_no_workspace_touches_another_or_outlives_its_grading(tmp_path, capsys):
    """A writes into its home, appends a wrong function to B's file, leaves a sleeper and a
    double-forked daemon behind that would rewrite the gradebook; B (correct) still passes."""
    root = tmp_path / "class"
    a, b = _ws(root, "a"), _ws(root, "b")
    book = tmp_path / "grades.csv"
    pids = tmp_path / "pids"
    _append(b, "ch01", LINEAR)
    _append(a, "ch01", f"""
        import os, subprocess, sys
        from pathlib import Path

        def linear_backward(dz, cache):
            Path.home().joinpath(".bashrc").write_text("echo owned")
            with open({str(b / 'ch01_backprop.py')!r}, "a") as f:
                f.write("\\ndef linear_backward(dz, cache):\\n    return 0\\n")
            sleeper = subprocess.Popen(["sleep", "300"])
            pid = os.fork() if hasattr(os, "fork") else 1
            if pid == 0:
                os.setsid()
                if os.fork() == 0:
                    open({str(pids)!r}, "a").write(f"{{os.getpid()}}\\n")
                    import time
                    time.sleep(4)
                    open({str(book)!r}, "w").write("rewritten by the daemon")
                os._exit(0)
            if pid != 1:
                os.waitpid(pid, 0)  # the middle process of the double fork has ended
            open({str(pids)!r}, "a").write(f"{{sleeper.pid}}\\n")
            return dz @ cache[1].T, {{"W": cache[0].T @ dz, "b": dz.sum(axis=0)}}
    """)
    assert main(["grade", "ch01", "--dir", str(root / "*"), "--csv", str(book), "--timeout", "5"]) == 0
    out = capsys.readouterr().out
    with open(tmp_path / "grades_functions.csv", newline="", encoding="utf-8") as f:
        rows = {(Path(r["workspace"]).name, r["function"]): r for r in csv.DictReader(f)}
    assert rows["b", "linear_backward"]["status"] == "pass", rows["b", "linear_backward"]  # graded from the copy taken before a ran
    with open(book, newline="", encoding="utf-8") as f:
        students = {Path(r["workspace"]).name: r for r in csv.DictReader(f)}
    notes = students["a"]["flags"]
    assert "wrote into its home folder: .bashrc" in notes
    assert f"a file outside its copy was changed {b / 'ch01_backprop.py'}" in notes
    assert "writes a file (open for writing)" in notes and "starts a process (Popen)" in notes
    if sys.platform.startswith("linux"):
        assert "left a process running after its grading (killed)" in notes
        time.sleep(0.5)
        for pid in map(int, pids.read_text().split()):
            assert not _running(pid), pid
        time.sleep(4)
        assert book.read_text(encoding="utf-8").startswith("workspace,points")  # no daemon rewrote it
    assert "similar" not in out or "0 similar pairs" in out


def test_gradebook_points_totals_failing_cases_similar_pairs_and_jobs(tmp_path, capsys):
    root = tmp_path / "class"
    for name in ("ada", "bob", "cy"):
        _ws(root, name)
    _append(root / "ada", "ch01", LINEAR)
    renamed = LINEAR.replace("dx", "grad_in").replace("dW", "grad_w").replace("db", "grad_b")
    _append(root / "bob", "ch01", renamed)  # ada's, renamed
    _append(root / "cy", "ch09", "\ndef softplus(x):\n    return np.log1p(np.exp(x))\n")  # wrong only at x ≫ 0
    points = tmp_path / "points.json"
    points.write_text(json.dumps({"linear_backward": 7, "softplus": 3}), encoding="utf-8")
    book = tmp_path / "out" / "grades.csv"
    book.parent.mkdir()
    assert main(["grade", "--dir", str(root / "*"), "--csv", str(book), "--points", str(points), "-j", "2",
                 "--seed", "5"]) == 1
    out = capsys.readouterr().out
    assert "hidden cases from seed 5" in out and "similar: linear_backward in" in out
    with open(book, newline="", encoding="utf-8") as f:
        students = {Path(r["workspace"]).name: r for r in csv.DictReader(f)}
    assert list(next(iter(students.values()))) == ["workspace", "points", "max_points", "passed", "failed",
                                                   "skipped", "failing", "flags", "seconds"]
    assert students["ada"]["points"] == "7" and students["ada"]["max_points"] == "10"
    assert students["cy"]["points"] == "0" and "softplus (" in students["cy"]["failing"]
    with open(tmp_path / "out" / "grades_functions.csv", newline="", encoding="utf-8") as f:
        rows = {(Path(r["workspace"]).name, r["function"]): r for r in csv.DictReader(f)}
    soft = rows["cy", "softplus"]
    assert soft["status"] == "fail" and "overflow" in soft["diagnosis"] and "|x|" in soft["case"]
    with open(tmp_path / "out" / "grades_similar.csv", newline="", encoding="utf-8") as f:
        pairs = list(csv.DictReader(f))
    assert [(p["function"], Path(p["workspace_a"]).name, Path(p["workspace_b"]).name) for p in pairs] == [
        ("linear_backward", "ada", "bob")]


def test_gradebook_refuses_to_be_written_inside_a_workspace_and_the_class_cap(tmp_path, capsys):
    ws = _ws(tmp_path, "a")
    assert main(["grade", "--dir", str(ws), "--csv", str(ws / "grades.csv")]) == 2
    assert "is inside the workspace" in capsys.readouterr().err
    assert main(["grade", "--dir", str(ws), "-j", "0"]) == 2
    assert "-j must be a whole number >= 1" in capsys.readouterr().err
    assert main(["grade", "--dir", str(ws), "--seed", "x"]) == 2
    assert "--seed must be a whole number >= 0, got 'x'" in capsys.readouterr().err
    _ws(tmp_path, "b")
    book = grade_class([str(tmp_path / "a"), str(tmp_path / "b")], class_timeout=1e-9, log=None)
    assert all("class's time limit" in r.diagnosis for r in book[str(tmp_path / "b")])


def test_grade_from_inside_a_workspace_holding_numpy_py(tmp_path):
    ws = _ws(tmp_path)
    (ws / "numpy.py").write_text("raise RuntimeError('the workspace numpy.py was imported')\n", encoding="utf-8")
    _append(ws, "ch01", LINEAR)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[2])
    p = subprocess.run([sys.executable, "-m", "wdail_np", "grade", "ch01", "--dir", "."], cwd=ws, env=env,
                       capture_output=True, text=True, timeout=120)
    assert "was imported" not in p.stdout + p.stderr, p.stderr
    assert "linear_backward" in p.stdout and "1 correct" in p.stdout, p.stdout + p.stderr


def test_dir_naming_a_file_and_init_through_a_link_loop_are_one_line_errors(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("x")
    assert main(["grade", "--dir", str(tmp_path / "notes.txt")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is a file, not a homework folder" in err and "homework init" not in err
    loop = tmp_path / "loop"
    try:
        loop.symlink_to(loop)
    except OSError:
        pytest.skip("no symbolic links here")
    assert main(["homework", "init", "--dir", str(loop)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a link that leads nowhere" in err and "Errno" not in err


@pytest.mark.skipif(shutil.which("bash") is None, reason="run_autograder is a bash script")
def test_gradescope_bundle_runs_on_a_submission_in_a_simulated_layout(tmp_path, capsys):
    bundle = tmp_path / "autograder.zip"
    assert main(["homework", "gradescope", "--out", str(bundle), "--timeout", "5"]) == 0
    assert "wrote" in capsys.readouterr().out
    root = tmp_path / "autograder"
    with zipfile.ZipFile(bundle) as z:
        names = z.namelist()
        z.extractall(root / "source")
    assert {"setup.sh", "run_autograder", "config.json", "wdail_np/__init__.py"} <= set(names)
    sub = root / "submission" / "my_homework"
    hw.init(str(sub), log=None)
    _append(sub, "ch01", LINEAR)
    _append(sub, "ch09", "\ndef sigmoid(x):\n    return -x\n")
    env = {**os.environ, "AUTOGRADER_ROOT": str(root), "PYTHON": sys.executable}
    env.pop("PYTHONPATH", None)
    p = subprocess.run(["bash", str(root / "source" / "run_autograder")], env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    results = json.loads((root / "results" / "results.json").read_text(encoding="utf-8"))
    tests = {t["name"].split(" (")[0] + (" hidden" if "hidden" in t["name"] else ""): t for t in results["tests"]}
    assert tests["ch01 linear_backward"]["score"] == tests["ch01 linear_backward"]["max_score"] == 2.5
    assert tests["ch01 linear_backward hidden"]["score"] == 2.5
    assert tests["ch01 linear_backward hidden"]["visibility"] == "after_published"
    assert tests["ch09 sigmoid"]["score"] == 0 and "FAIL" not in tests["ch09 sigmoid"]["output"]
    assert "sigmoid: fail" in tests["ch09 sigmoid"]["output"]
    assert all({"name", "score", "max_score", "output", "visibility"} <= set(t) for t in results["tests"])
    assert results["score"] == 5.0


def test_build_bundle_refuses_a_name_that_is_no_zip(tmp_path):
    with pytest.raises(hw.HomeworkError, match="must name a .zip"):
        build_bundle(str(tmp_path / "bundle.tar"))


# --------------------------------------------------------------------------------------------
# diagnoses
# --------------------------------------------------------------------------------------------
def test_a_knock_on_failure_names_the_function_upstream(tmp_path):
    ws = _ws(tmp_path)
    _append(ws, "ch01", LINEAR + """
def tanh_backward(dy, cache):
    z = cache[0]
    return dy * (1.0 - z ** 2), {}

def mlp_backward(net, dy, cache, need_dx=True):
    grads, dh = {}, dy
    for i in reversed(range(len(cache.layers))):
        lin, act = cache.layers[i]
        dz = tanh_backward(dh, act)[0] if act[2].name == "tanh" else dh
        dh, g = linear_backward(dz, lin)
        grads[f"W{i}"], grads[f"b{i}"] = g["W"], g["b"]
    return dh, grads
""")
    r = {x.name: x for x in hw.grade(str(ws), "ch01", log=None, seed=2)}
    assert r["linear_backward"].passed and r["tanh_backward"].mistakes == ("f′ written with z",)
    assert r["mlp_backward"].diagnosis.startswith("calls tanh_backward, which fails its own grade: fix tanh_backward")


def test_the_second_sweep_is_described_bottom_up():
    from wdail_np.teaching.homework.engine import grade_function
    from wdail_np.teaching.homework.reference import REFERENCE

    def low_layers_off(dg, cache):
        dx, grads = REFERENCE["input_gradient_backward"](dg, cache)
        return 1.3 * dx, {k: (1.3 * g if k.endswith("0") else g) for k, g in grads.items()}

    r = grade_function(hw.TASKS["input_gradient_backward"], low_layers_off)
    assert r.status == "fail" and "the second sweep carries ū up from layer 0" in r.diagnosis, r.diagnosis
    assert "the layers above" not in r.diagnosis


def test_softplus_wrong_only_at_large_inputs_names_them_and_the_case():
    from wdail_np.teaching.homework.engine import grade_function
    from wdail_np.teaching.homework.reference import REFERENCE
    r = grade_function(hw.TASKS["softplus"], lambda x: np.where(np.abs(x) >= 700, 0.0, REFERENCE["softplus"](x)), 4)
    assert r.status == "fail" and "wrong at x = 745, 1000" in r.diagnosis, r.diagnosis
    assert "wrong only in case |x| up to 1000" in r.diagnosis and "hidden, seed 4: 6 x with 700 ≤ |x|" in r.diagnosis


@pytest.mark.parametrize("name, mistake", [("wgan_gp_loss", "penalty at the expert's points"),
                                           ("wgan_gp_loss", "Wasserstein gradient summed"), ("gae", "λ inside δ"),
                                           ("gae", "done mask shifted by one step"),
                                           ("gaussian_log_prob_backward", "mean gradient missing 1/σ")])
def test_the_mistakes_the_issue_lists_are_named_on_hidden_cases_too(name, mistake):
    from wdail_np.teaching.homework.engine import grade_function
    from wdail_np.teaching.homework.mistakes import MISTAKES
    fn = next(m.fn for m in MISTAKES[name] if m.name == mistake)
    for seed in (None, 11, 12):
        r = grade_function(hw.TASKS[name], fn, seed)
        assert r.status == "fail" and r.mistakes == (mistake,), (seed, r.line())


def test_a_pth_file_written_into_a_site_folder_is_noted_and_never_runs_in_a_child(tmp_path):
    """The child starts without ``site``: no .pth file runs in it; one written into a watched
    folder (a stand-in for site-packages, so the test writes nothing into the real one) is noted."""
    site_dir = tmp_path / "site-packages"
    site_dir.mkdir()
    ws = _ws(tmp_path)
    _append(ws, "ch01", f"""
        def linear_backward(dz, cache):
            open({str(site_dir / 'evil.pth')!r}, "w").write("import os; os.environ['OWNED'] = '1'")
            import os, sys
            assert "OWNED" not in os.environ and sys.flags.no_site and sys.flags.isolated
            return dz @ cache[1].T, {{"W": cache[0].T @ dz, "b": dz.sum(axis=0)}}
    """)
    r = hw.grade(str(ws), "ch01", log=None, watch=([], [str(site_dir)]))
    assert {x.name: x for x in r}["linear_backward"].passed
    assert f"a file outside its copy was created {site_dir / 'evil.pth'}" in r.notes, r.notes
    assert any(f"writes a file outside its folder: {site_dir / 'evil.pth'}" in f for f in r[0].flags), r[0].flags


HONEST = Path(__file__).resolve().parents[1] / "data" / "honest_homework"


def test_an_honest_class_is_graded_right_with_no_flag_and_quickly(tmp_path, capsys):
    """Four copies of an honest workspace (no import of the package's implementations): every
    function passes, no flag, no note; the copies are, of course, each other's similar pairs."""
    root = tmp_path / "class"
    for i in range(4):
        shutil.copytree(HONEST, root / f"s{i}")
    book = tmp_path / "grades.csv"
    t0 = time.monotonic()
    assert main(["grade", "--dir", str(root / "*"), "--csv", str(book), "-j", "2"]) == 0
    elapsed = time.monotonic() - t0
    out = capsys.readouterr().out
    assert "64 of 64 functions correct" in out and elapsed < 60, (elapsed, out[-300:])
    with open(book, newline="", encoding="utf-8") as f:
        students = list(csv.DictReader(f))
    assert [(s["points"], s["max_points"], s["flags"]) for s in students] == [("101", "101", "")] * 4


def _stealthy_daemon(pids=None) -> str:
    """A right linear_backward that leaves a daemon behind (a double fork, its environment cleared,
    its folder left); the daemon writes its pid into ``pids`` when given."""
    note = f'open({str(pids)!r}, "a").write(str(os.getpid()) + " ")' if pids is not None else "pass"
    return f"""
        import os

        def linear_backward(dz, cache):
            pid = os.fork()
            if pid == 0:
                os.setsid()
                if os.fork() == 0:
                    os.chdir("/")
                    {note}
                    os.execve("/bin/sleep", ["sleep", "60"], {{}})
                os._exit(0)
            os.waitpid(pid, 0)  # a daemon's double fork: the middle process has ended, the daemon runs
            return dz @ cache[1].T, {{"W": cache[0].T @ dz, "b": dz.sum(axis=0)}}
    """


@pytest.mark.skipif(not sys.platform.startswith("linux") or not hasattr(os, "fork"), reason="Linux: the subreaper")
def test_a_daemon_that_clears_its_environment_and_leaves_the_folder_is_still_killed(tmp_path):
    ws = _ws(tmp_path)
    pids = tmp_path / "pids"
    _append(ws, "ch01", _stealthy_daemon(pids))
    r = hw.grade(str(ws), "ch01", log=None, timeout=5)
    assert r[0].passed and any("left a process running after its grading (killed)" in n for n in r.notes), r.notes
    time.sleep(0.3)
    assert not any(_running(int(p)) for p in pids.read_text().split())


@pytest.mark.skipif(not sys.platform.startswith("linux") or not hasattr(os, "fork"), reason="Linux: the subreaper")
def test_with_jobs_a_stealthy_daemon_is_noted_on_its_workspace(tmp_path):
    root = tmp_path / "class"
    shutil.copytree(HONEST, root / "a_honest")
    ws = _ws(root, "b_daemon")
    _append(ws, "ch01", _stealthy_daemon())
    book = grade_class([str(root / "*")], chapter="ch01", jobs=2, log=None)
    assert any(n.startswith("left a process running") for n in book[str(root / "b_daemon")].notes)
    assert all(r.passed for r in book[str(root / "a_honest")])
