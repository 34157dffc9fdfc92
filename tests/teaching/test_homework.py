"""The homework: (a) the student's workspace graded, one test per function, a report card;
(b) the graders themselves, always: a fresh workspace is all skipped, the package's own
implementations all pass, and every known-wrong variant fails *and* is named.

(a) reads the workspace in $WDAIL_HOMEWORK (default notebooks/homework/); without one, its
tests are skipped with the command that creates it. It grades as ``grade`` does, each file in a
child process with a time limit per function ($WDAIL_HOMEWORK_TIMEOUT seconds, default 20): a
function that hangs fails its own test and the session goes on. (b) builds its workspaces in tmp_path.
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

ROOT = Path(__file__).resolve().parents[2]
WORKSPACE = Path(os.environ.get("WDAIL_HOMEWORK") or ROOT / hw.DEFAULT_WORKSPACE)


# --------------------------------------------------------------------------------------------
# (a) the report card of the student's workspace
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def report_card():
    if not WORKSPACE.is_dir():
        pytest.skip(f"no homework workspace at {WORKSPACE}: create it with 'python -m wdail_np homework init' "
                    "(or point WDAIL_HOMEWORK at yours)")
    try:
        timeout = hw.check_timeout(os.environ.get("WDAIL_HOMEWORK_TIMEOUT") or hw.DEFAULT_TIMEOUT,
                                   "WDAIL_HOMEWORK_TIMEOUT")
    except hw.HomeworkError as e:
        pytest.fail(str(e), pytrace=False)
    return {r.name: r for r in hw.grade(str(WORKSPACE), log=None, timeout=timeout)}


@pytest.mark.parametrize("name", list(hw.TASKS), ids=[f"{t.chapter}-{t.name}" for t in hw.TASKS.values()])
def test_homework(report_card, name):
    r = report_card[name]
    if r.status == "skipped":
        pytest.skip(f"{name}: {r.diagnosis}")
    if not r.passed:
        pytest.fail(r.line(), pytrace=False)  # the diagnosis, not a traceback of this test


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


# --------------------------------------------------------------------------------------------
# (c) the student's code in a real run: the command line and the training code's overrides
# --------------------------------------------------------------------------------------------
ENV = "InvertedPendulum-v5"
# a tiny run: 2 iterations of 512 steps, one critic epoch, one evaluation at the end
TINY = dict(steps=1024, warmup_iters=1, warmup_epochs=1, critic_epochs=1, eval_every=1024, eval_episodes=1)


def _tiny(out, algo="wdail", **kw):
    from wdail_np.rl.config import PPOConfig
    if algo == "bc":
        return train_main("bc", ENV, str(out), steps=300, eval_episodes=1, log=lambda s: None, **kw)
    return train_main(algo, ENV, str(out), log=lambda s: None, ppo=PPOConfig(rollout_steps=512), **TINY, **kw)


def _spies(names):
    """The package's functions under ``names``, each wrapped to count its calls."""
    calls = dict.fromkeys(names, 0)

    def spy(name):
        def wrapped(*args, **kw):
            calls[name] += 1
            return REFERENCE[name](*args, **kw)
        return wrapped
    return {n: spy(n) for n in names}, calls


def _rows(out):
    from wdail_np.io.files import read_csv
    from wdail_np.rl.training import WALL_CLOCK_COLUMNS
    return [{k: repr(v) for k, v in r.items() if k not in WALL_CLOCK_COLUMNS}  # repr: nan equals nan
            for r in read_csv(str(out / "progress.csv"))]


def _recorded(out):
    import json
    return [json.loads((out / f).read_text())["homework"] for f in ("config.json", "summary.json")]


from wdail_np.experiments.train import train_main  # noqa: E402  (the section's one import of the training code)


@pytest.mark.slow
def test_overrides_are_called_and_recorded_and_change_nothing_else(tmp_path):
    """Every function a WDAIL run can take is called in place of the package's; wrapping the
    package's own functions gives the very same run; config.json and summary.json list them."""
    plain = tmp_path / "plain"
    _tiny(plain)
    assert _recorded(plain) == [[], []]
    names = [n for n in hw.TRAINING_FUNCTIONS if n not in ("wgan_gp_loss", "bc_loss_and_grads")]
    overrides, calls = _spies(names)
    out = tmp_path / "homework"
    _tiny(out, overrides=overrides)
    assert all(calls[n] > 0 for n in names), calls
    assert _recorded(out) == [sorted(names)] * 2
    assert _rows(out) == _rows(plain)
    # a student's whole critic loss replaces the package's, and with it the package's double backprop
    overrides, calls = _spies(names + ["wgan_gp_loss"])
    out = tmp_path / "loss"
    _tiny(out, overrides=overrides)
    assert calls["wgan_gp_loss"] > 0 and calls["input_gradient"] == 0, calls
    assert _recorded(out) == [["clipped_surrogate", "gae", "gaussian_log_prob_backward", "wgan_gp_loss"]] * 2
    assert _rows(out) == _rows(plain)
    with pytest.raises(ValueError, match="implements the paper's Eq. 11"):
        _tiny(tmp_path / "tanh", overrides=overrides, critic_loss="tanh_wd")
    assert not (tmp_path / "tanh").exists()  # refused before the folder is touched


@pytest.mark.slow
def test_bc_and_gail_take_their_overrides(tmp_path):
    overrides, calls = _spies(["bc_loss_and_grads", "gae"])
    _tiny(tmp_path / "bc", "bc", overrides=overrides)
    assert calls == {"bc_loss_and_grads": 300, "gae": 0}
    assert _recorded(tmp_path / "bc") == [["bc_loss_and_grads"]] * 2
    overrides, calls = _spies(["input_gradient_backward", "wgan_gp_loss", "gae"])
    _tiny(tmp_path / "gail", "gail", overrides=overrides)
    assert calls["input_gradient_backward"] > 0 and calls["gae"] > 0 and calls["wgan_gp_loss"] == 0
    assert _recorded(tmp_path / "gail") == [["gae", "input_gradient_backward"]] * 2


def test_cli_homework_init_and_grade(tmp_path, capsys):
    from wdail_np.cli import main
    ws = tmp_path / "hw"
    assert main(["homework", "init", "--dir", str(ws)]) == 0
    assert main(["homework", "init", "--dir", str(ws)]) == 0
    out = capsys.readouterr().out
    assert "created in" in out and "kept (already there, not overwritten)" in out
    assert main(["grade", "--dir", str(ws)]) == 0  # nothing attempted: nothing failed
    assert f"0 of {len(hw.TASKS)} attempted" in capsys.readouterr().out
    _fill(ws, "gae", "[m.fn for m in __import__('wdail_np.teaching.homework.mistakes', fromlist=['_'])"
                     ".MISTAKES['gae'] if m.name == 'bootstrapping after termination'][0]")
    assert main(["grade", "ch04", "--dir", str(ws)]) == 1
    out = " ".join(capsys.readouterr().out.split())  # the diagnosis column wraps
    assert "FAIL" in out and "bootstrapping after termination" in out and "1 of 3 attempted, 0 correct" in out
    assert main(["grade", "ch01", "--dir", str(ws)]) == 0


def test_cli_train_refuses_a_failing_homework_function(tmp_path, capsys):
    from wdail_np.cli import main
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    _fill(ws, "input_gradient_backward", "lambda dg, cache: __import__('wdail_np.teaching.homework.mistakes', "
                                         "fromlist=['_']).without_second_derivative(dg, cache)")
    run = tmp_path / "run"
    code = main(["train", "--algo", "wdail", "--env", ENV, "--steps", "2048", "--out", str(run), "--homework", str(ws)])
    err = capsys.readouterr().err
    assert code == 2 and not run.exists()
    assert err.count("\n") == 1 and "error: homework function input_gradient_backward" in err
    assert "missing f″ term" in err
    code = main(["train", "--algo", "wdail", "--env", ENV, "--out", str(run), "--homework", str(tmp_path / "none")])
    assert code == 2 and "homework init" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_train_with_the_homework_records_it(tmp_path, capsys):
    import json
    from wdail_np.cli import main
    ws = _reference_workspace(tmp_path)
    out = tmp_path / "run"
    assert main(["train", "--algo", "wdail", "--env", ENV, "--steps", "1024", "--eval-every", "1024",
                 "--eval-episodes", "1", "--out", str(out), "--homework", str(ws)]) == 0
    used = ["clipped_surrogate", "gae", "gaussian_log_prob_backward", "wgan_gp_loss"]
    assert _recorded(out) == [used] * 2
    assert "homework: clipped_surrogate, gae, gaussian_log_prob_backward, wgan_gp_loss" in capsys.readouterr().out
    # a resumed homework run needs its workspace again
    (out / "summary.json").unlink()
    assert main(["train", "--resume", str(out)]) == 2
    assert "the run used the homework functions clipped_surrogate" in capsys.readouterr().err
    config = json.loads((out / "config.json").read_text())
    (out / "config.json").write_text(json.dumps({**config, "homework": 0}))
    assert main(["train", "--resume", str(out), "--homework", str(ws)]) == 2
    assert "config.json's homework is 0, not a list of function names" in capsys.readouterr().err


@pytest.mark.slow
def test_wdail_learns_inverted_pendulum_with_the_homework(tmp_path):
    """A workspace holding the reference implementations drives the run: with the settings of the
    package's own learning test (tests/imitation/test_imitation.py) it reaches the same threshold, and
    config.json and summary.json list the functions that came from the workspace."""
    ws = _reference_workspace(tmp_path)
    overrides = hw.load_workspace(str(ws), hw.TRAINING_FUNCTIONS)
    s = train_main("wdail", ENV, str(tmp_path / "w"), steps=81_920, seed=0, warmup_iters=3, eval_every=10_240,
                   eval_episodes=5, log=lambda s: None, overrides=overrides)
    assert s["final_normalized_score"] >= 0.9, s
    assert _recorded(tmp_path / "w") == [["clipped_surrogate", "gae", "gaussian_log_prob_backward", "wgan_gp_loss"]] * 2
