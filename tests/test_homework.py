"""The homework: (a) the student's workspace graded, one test per function, a report card;
(b) the graders themselves, always: a fresh workspace is all skipped, the package's own
implementations all pass, and every known-wrong variant fails *and* is named.

(a) reads the workspace in $WDAIL_HOMEWORK (default notebooks/homework/); without one, its
tests are skipped with the command that creates it. (b) builds its workspaces in tmp_path.
"""
from __future__ import annotations

import inspect
import os
import textwrap
from pathlib import Path

import pytest

from wdail_np.teaching.homework import templates
from wdail_np.teaching.homework import workspace as hw
from wdail_np.teaching.homework.mistakes import MISTAKES
from wdail_np.teaching.homework.reference import REFERENCE

ROOT = Path(__file__).resolve().parents[1]
WORKSPACE = Path(os.environ.get("WDAIL_HOMEWORK") or ROOT / hw.DEFAULT_WORKSPACE)


# --------------------------------------------------------------------------------------------
# (a) the report card of the student's workspace
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def report_card():
    if not WORKSPACE.is_dir():
        pytest.skip(f"no homework workspace at {WORKSPACE}: create it with 'python -m wdail_np homework init' "
                    "(or point WDAIL_HOMEWORK at yours)")
    return {r.name: r for r in hw.grade(str(WORKSPACE), log=None)}


@pytest.mark.parametrize("name", list(hw.TASKS), ids=[f"{t.chapter}-{t.name}" for t in hw.TASKS.values()])
def test_homework(report_card, name):
    r = report_card[name]
    if r.status == "skipped":
        pytest.skip(f"{name}: {r.diagnosis}")
    assert r.passed, r.line()


# --------------------------------------------------------------------------------------------
# (b) the graders, tested
# --------------------------------------------------------------------------------------------
def _fill(ws: Path, name: str, expression: str) -> None:
    """Make ``name`` in its workspace file the value of ``expression`` (the rest stays as it was)."""
    path = ws / f"{hw.CHAPTERS[hw.TASKS[name].chapter]}.py"
    path.write_text(path.read_text(encoding="utf-8") + f"\n{name} = {expression}\n", encoding="utf-8")


def _reference_workspace(tmp_path: Path) -> Path:
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    for name in hw.TASKS:
        _fill(ws, name, f"__import__('wdail_np.teaching.homework.reference', fromlist=['_']).REFERENCE[{name!r}]")
    return ws


def test_fresh_workspace_is_all_skipped_and_init_never_overwrites(tmp_path, capsys):
    ws = tmp_path / "notebooks" / "homework"
    done = hw.init(str(ws))
    assert sorted(done["created"]) == sorted(f"{s}.py" for s in hw.CHAPTERS.values()) and not done["kept"]
    results = hw.grade(str(ws))
    assert [r.name for r in results] == list(hw.TASKS)
    assert all(r.status == "skipped" and r.diagnosis == "not attempted yet" for r in results), results
    assert f"0 of {len(hw.TASKS)} attempted, 0 correct" in capsys.readouterr().out
    answer = ws / "ch01_backprop.py"
    answer.write_text("# my answer\n")
    (ws / "ch04_ppo.py").unlink()
    again = hw.init(str(ws), log=None)
    assert again["created"] == ["ch04_ppo.py"] and "ch01_backprop.py" in again["kept"]
    assert answer.read_text() == "# my answer\n"
    assert hw.load_workspace(str(ws)) == {}  # nothing implemented: nothing overrides the package


def test_reference_workspace_passes_everything(tmp_path, capsys):
    ws = _reference_workspace(tmp_path)
    results = hw.grade(str(ws))
    bad = [r.line() for r in results if not r.passed]
    assert not bad, bad
    assert all(r.rel_error <= 1e-6 for r in results)
    assert f"{len(hw.TASKS)} of {len(hw.TASKS)} attempted, {len(hw.TASKS)} correct" in capsys.readouterr().out
    loaded = hw.load_workspace(str(ws), hw.TRAINING_FUNCTIONS)
    assert set(loaded) == set(hw.TRAINING_FUNCTIONS)
    assert all(loaded[n] is REFERENCE[n] for n in loaded)
    assert [r.name for r in hw.grade(str(ws), "4", log=None)] == ["gae", "gaussian_log_prob_backward",
                                                                    "clipped_surrogate"]


CASES = [(name, m.name) for name, ms in MISTAKES.items() for m in ms]


@pytest.mark.parametrize("name, mistake", CASES, ids=[f"{n}: {m}" for n, m in CASES])
def test_known_wrong_variant_fails_and_is_named(tmp_path, name, mistake):
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    _fill(ws, name, "[m.fn for m in __import__('wdail_np.teaching.homework.mistakes', fromlist=['_'])"
                    f".MISTAKES[{name!r}] if m.name == {mistake!r}][0]")
    chapter = hw.TASKS[name].chapter
    r = {r.name: r for r in hw.grade(str(ws), chapter, log=None)}[name]
    assert r.status == "fail", f"the grader passes the known-wrong variant {mistake!r}: {r.line()}"
    assert r.mistakes == (mistake,), f"{mistake!r} is not named (alone): {r.line()}"
    assert mistake in r.diagnosis
    if name in hw.TRAINING_FUNCTIONS:  # a training run refuses it, naming the function
        with pytest.raises(hw.HomeworkError, match=rf"homework function {name} .*fails its grade"):
            hw.load_workspace(str(ws), hw.TRAINING_FUNCTIONS)


def test_every_task_has_known_wrong_variants():
    assert set(MISTAKES) == set(hw.TASKS) == set(REFERENCE)
    assert all(len(MISTAKES[n]) >= 1 for n in hw.TASKS)
    named = {m.name for ms in MISTAKES.values() for m in ms}
    for classic in ("missing f″ term", "transposed W", "bootstrapping after termination",
                    "not bootstrapping after truncation", "gradient mask on the wrong side", "max instead of min",
                    "sign of the Wasserstein term", "missing the 1/N", "log-std gradient wrong"):
        assert classic in named, classic


def _template_functions():
    for stem in hw.CHAPTERS.values():
        module = __import__(f"{templates.__name__}.{stem}", fromlist=["_"])
        for name, task in hw.TASKS.items():
            if hw.CHAPTERS[task.chapter] == stem:
                yield name, getattr(module, name)


@pytest.mark.parametrize("name, stub", list(_template_functions()), ids=list(hw.TASKS))
def test_template_has_the_reference_signature_and_a_hint(name, stub):
    """A workspace function can replace the package's: same parameters (a method's ``self`` is
    the network), the package's extra parameters all optional. The stub names its equation."""
    mine = list(inspect.signature(stub).parameters.values())
    ref = list(inspect.signature(REFERENCE[name]).parameters.values())
    assert [p.name for p in mine] == [("net" if p.name == "self" else p.name) for p in ref[:len(mine)]], name
    assert [p.default for p in mine] == [p.default for p in ref[:len(mine)]], name
    assert all(p.default is not inspect.Parameter.empty for p in ref[len(mine):]), name
    assert stub.__doc__ and len(stub.__doc__) > 40
    with pytest.raises(NotImplementedError, match=rf"^{name}: "):
        stub(*[None] * len([p for p in mine if p.default is inspect.Parameter.empty]))


def test_unloadable_file_fails_its_functions_with_the_error(tmp_path):
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    (ws / "ch04_ppo.py").write_text("import numpy as np\n\ndef gae(:\n    pass\n")
    (ws / "ch09_reward_shapes.py").unlink()
    results = {r.name: r for r in hw.grade(str(ws), log=None)}
    assert results["gae"].status == results["clipped_surrogate"].status == "fail"
    assert "ch04_ppo.py cannot be loaded: SyntaxError line 3" in results["gae"].diagnosis
    assert results["sigmoid"].status == "skipped" and "no ch09_reward_shapes.py" in results["sigmoid"].diagnosis
    with pytest.raises(hw.HomeworkError, match="gae .*cannot be loaded"):
        hw.load_workspace(str(ws), ["gae"])


def test_arguments_changed_in_place_fail(tmp_path):
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    path = ws / "ch01_backprop.py"
    path.write_text(path.read_text() + textwrap.dedent("""
        def linear_backward(dz, cache):
            x, W = cache
            dz *= 2.0  # changes the caller's array
            return dz @ W.T / 2.0, {"W": x.T @ dz / 2.0, "b": dz.sum(axis=0) / 2.0}
    """))
    r = hw.grade(str(ws), "ch01", log=None)[0]
    assert r.status == "fail" and "changes argument[0] in place" in r.diagnosis, r.line()


def test_other_errors_fail_and_a_stub_called_inside_is_named(tmp_path):
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    path = ws / "ch03_critic_loss.py"
    path.write_text(path.read_text() + textwrap.dedent("""
        def wgan_gp_loss(net, params, x_expert, x_policy, x_hat, lam=10.0, wd_loss="wd"):
            return gradient_penalty(x_hat, lam)  # the stub above still raises
    """))
    path = ws / "ch04_ppo.py"
    path.write_text(path.read_text() + "\ndef gae(*args):\n    return 1 / 0\n")
    r = {r.name: r for r in hw.grade(str(ws), log=None)}
    assert r["wgan_gp_loss"].status == "skipped" and "gradient_penalty" in r["wgan_gp_loss"].diagnosis
    assert r["gae"].status == "fail" and "raised ZeroDivisionError" in r["gae"].diagnosis


def test_check_grades_a_function_from_a_notebook_cell(capsys):
    import numpy as np
    assert hw.check("tanh_backward", lambda dy, cache: (dy * (1 - np.tanh(cache[0]) ** 2), {})).passed
    assert "tanh_backward: pass, relative error" in capsys.readouterr().out
    r = hw.check("tanh_backward", lambda dy, cache: (dy * (1 - cache[0] ** 2), {}))
    assert r.status == "fail" and r.mistakes == ("f′ written with z",)
    with pytest.raises(hw.HomeworkError, match="no homework function 'tanh'"):
        hw.check("tanh", None)


def test_missing_workspace_and_unknown_chapter_are_one_line_errors(tmp_path):
    with pytest.raises(hw.HomeworkError, match=r"does not exist; create it with 'python -m wdail_np homework init"):
        hw.grade(str(tmp_path / "nowhere"))
    with pytest.raises(hw.HomeworkError, match="no homework for chapter 'ch05'"):
        hw.grade(str(tmp_path), "ch05")
    assert [hw.chapter_id(c) for c in ("ch02", "2", "02", "ch02_double_backprop", "CH2")] == ["ch02"] * 5
