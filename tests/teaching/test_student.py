"""The chapters compute with the student's function once it passes its grade and is not the package's
own (``teaching.student``); the find-the-bug suspects fail their grade with a mistake outside the
homework's catalogue, the published fixes pass, and the package's own implementation is refused as a
fix (``teaching.find_the_bug``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wdail_np.teaching.homework import workspace as hw
from wdail_np.teaching.find_the_bug import SUSPECTS, grade_fix, suspect
from wdail_np.teaching.homework.reference import REFERENCE
from wdail_np.teaching.student import overrides, passing_workspace, yours_or_package


def _write(ws: Path, name: str, body: str) -> None:
    """Replace the stub of ``name`` in its chapter's file by ``name = <body>``."""
    path = ws / f"{hw.CHAPTERS[hw.TASKS[name].chapter]}.py"
    path.write_text(path.read_text(encoding="utf-8") + f"\n\n{name} = {body}\n", encoding="utf-8")


_OWN = {  # a student's own, correct implementations (not the package's code)
    "linear_backward": """
def linear_backward(dz, cache):
    x, W = cache
    return dz @ W.T, {"W": x.T @ dz, "b": dz.sum(axis=0)}
""",
    "gae": """
def gae(rewards, values, next_values, terminated, truncated, gamma, lam):
    import numpy as np
    r, v, nv = (np.asarray(a, dtype=float) for a in (rewards, values, next_values))
    term, trunc = np.asarray(terminated, bool), np.asarray(truncated, bool)
    out, carry = np.zeros(len(r)), 0.0
    for t in range(len(r) - 1, -1, -1):
        d = r[t] + gamma * (0.0 if term[t] else nv[t]) - v[t]
        carry = d + (0.0 if (term[t] or trunc[t]) else gamma * lam * carry)
        out[t] = carry
    return out, out + v
""",
}


def _write_own(ws: Path, name: str) -> None:
    path = ws / f"{hw.CHAPTERS[hw.TASKS[name].chapter]}.py"
    path.write_text(path.read_text(encoding="utf-8") + "\n" + _OWN[name], encoding="utf-8")


def test_no_workspace_gives_the_package_and_says_how_to_make_one(tmp_path):
    lines = []
    c = yours_or_package("gae", str(tmp_path / "none"), log=lines.append)
    assert c.fn is REFERENCE["gae"] and not c.mine and c.label == "the package's gae"
    assert "homework init" in lines[0] and "ch04_ppo.py" in lines[0]


def test_a_stub_gives_the_package_a_passing_function_the_students(tmp_path, monkeypatch):
    ws = tmp_path / "homework"
    hw.init(str(ws), log=None)
    c = yours_or_package("linear_backward", str(ws), log=None)
    assert not c.mine and "not written yet" in c.why
    _write_own(ws, "linear_backward")
    lines = []
    c = yours_or_package("linear_backward", str(ws), log=lines.append)
    assert c.mine and c.fn is not REFERENCE["linear_backward"] and c.label == "your linear_backward"
    assert lines == [f"linear_backward: using your linear_backward (yours passes its grade ({ws}/ch01_backprop.py))"]
    monkeypatch.chdir(tmp_path)  # a chapter runs in notebooks/ and finds notebooks/homework as "homework"
    assert yours_or_package("linear_backward", log=None).mine
    monkeypatch.setenv("WDAIL_HOMEWORK", str(tmp_path / "elsewhere"))
    assert not yours_or_package("linear_backward", log=None).mine


def test_a_failing_function_gives_the_package_and_names_the_mistake(tmp_path):
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    _write(ws, "mlp_backward", "__import__('wdail_np.teaching.find_the_bug', fromlist=['_']).suspect('01')")
    c = yours_or_package("mlp_backward", str(ws), log=None)
    assert not c.mine and c.fn is REFERENCE["mlp_backward"]
    assert "fails its grade" in c.why
    assert passing_workspace(str(ws)) is None


def test_overrides_hold_only_the_students_functions(tmp_path):
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    _write_own(ws, "gae")
    gae, surr = (yours_or_package(n, str(ws), log=None) for n in ("gae", "clipped_surrogate"))
    assert overrides(gae, surr) == {"gae": gae.fn}
    assert passing_workspace(str(ws)) == str(ws) and passing_workspace(str(tmp_path / "none")) is None
    with pytest.raises(KeyError, match="no homework function 'nope'"):
        yours_or_package("nope")


@pytest.mark.parametrize("how", ["imported", "wrapped", "copied"])
def test_the_packages_own_function_in_a_workspace_is_not_the_students(tmp_path, how):
    import inspect
    import textwrap
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    body = {"imported": "from wdail_np.rl.rollout import gae\n",
            "wrapped": ("from wdail_np.rl.rollout import gae as _g\n\n"
                        "def gae(rewards, values, next_values, terminated, truncated, gamma, lam):\n"
                        "    return _g(rewards, values, next_values, terminated, truncated, gamma, lam)\n"),
            "copied": "import numpy as np\n" + textwrap.dedent(inspect.getsource(REFERENCE["gae"])).replace(
                '"""', '"""my own: ', 1)}[how]
    path = ws / "ch04_ppo.py"
    path.write_text(path.read_text(encoding="utf-8") + "\n" + body, encoding="utf-8")
    c = yours_or_package("gae", str(ws), log=None)
    assert not c.mine and c.fn is REFERENCE["gae"] and "write your own" in c.why, c.why


def _published_fix(chapter: str):
    """The fix that notebooks/solutions/NN_*.md#find-the-bug publishes, executed."""
    import re
    from wdail_np.imitation.double_backprop import gradient_penalty, input_gradient, input_gradient_backward
    (path,) = (Path(__file__).resolve().parents[2] / "notebooks" / "solutions").glob(f"{chapter}_*.md")
    section = path.read_text(encoding="utf-8").split('<a id="find-the-bug"></a>')[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    scope = {"np": np, "input_gradient": input_gradient, "gradient_penalty": gradient_penalty,
             "input_gradient_backward": input_gradient_backward}
    exec(compile(code, f"solutions/{chapter}#find-the-bug", "exec"), scope)
    (fn,) = [v for k, v in scope.items() if k.startswith("fixed_") and callable(v)]
    return fn


@pytest.mark.parametrize("chapter", list(SUSPECTS))
def test_every_suspect_fails_outside_the_catalogue_and_the_published_fix_passes(chapter):
    from wdail_np.teaching.homework.mistakes import MISTAKES
    name, _ = SUSPECTS[chapter]
    r = grade_fix(chapter, suspect(chapter), log=None)
    assert r.status == "fail" and "colleague's function itself" in r.diagnosis, r.line()
    r = hw.check(name, suspect(chapter), log=None)  # graded as a homework answer: wrong, and no catalogued mistake
    assert r.status == "fail" and not r.mistakes, r.line()
    assert MISTAKES[name], name
    assert grade_fix(chapter, None, log=None).status == "skipped"
    fixed = grade_fix(chapter, _published_fix(chapter), log=None)
    assert fixed.status == "pass" and fixed.name.startswith(f"the fix of chapter {chapter}'s find-the-bug"), fixed.line()
    with pytest.raises(KeyError, match="no find-the-bug in chapter '05'"):
        suspect("05")


@pytest.mark.parametrize("chapter", list(SUSPECTS))
def test_grade_fix_refuses_the_packages_own_implementation(chapter, tmp_path):
    import importlib.util
    import inspect
    import textwrap
    name, _ = SUSPECTS[chapter]
    ref = REFERENCE[name]
    lines = []
    r = grade_fix(chapter, ref, log=lines.append)
    assert r.status == "fail" and "package's own" in r.diagnosis and len(lines) == 1 and "\n" not in lines[0], lines
    wrapper = lambda *a, **k: ref(*a, **k)  # noqa: E731
    assert "calls the package's" in grade_fix(chapter, wrapper, log=None).diagnosis
    src = textwrap.dedent(inspect.getsource(ref)).replace("def ", "def my_", 1)  # renamed, in a file of its own
    (tmp_path / "copied.py").write_text("from __future__ import annotations\n" + src, encoding="utf-8")
    spec = importlib.util.spec_from_file_location("copied", tmp_path / "copied.py")
    mod = importlib.util.module_from_spec(spec)
    mod.__dict__.update({k: v for k, v in ref.__globals__.items() if not k.startswith("__")})
    spec.loader.exec_module(mod)
    copied = getattr(mod, "my_" + ref.__name__)
    assert "copy of the package's" in grade_fix(chapter, copied, log=None).diagnosis


def test_the_chapter_01_suspect_trains_the_sine_but_its_slope_is_wrong():
    """What chapter 01 shows: the same fit with the suspect's backward is as good, its dx is not."""
    from wdail_np.checks.gradcheck import rel_error
    from wdail_np.nn.losses import mse_loss
    from wdail_np.nn.mlp import MLP
    from wdail_np.nn.optim import Adam
    from wdail_np.teaching.datasets import noisy_sine

    def fit(backward):
        rng = np.random.default_rng(0)
        x, y = noisy_sine(256, rng, noise=0.1)
        net = MLP((1, 32, 32, 1), activation="tanh")
        p = net.init(rng, init="orthogonal", hidden_gain=np.sqrt(2.0), out_gain=1.0)
        opt = Adam(p, lr=1e-2)
        for _ in range(600):
            i = rng.integers(0, 256, 64)
            pred, cache = net.forward(p, x[i])
            opt.step(p, backward(net, mse_loss(pred, y[i])[1], cache)[1])
        xt = np.linspace(-np.pi, np.pi, 200)[:, None]
        slope = backward(net, np.ones_like(xt), net.forward(p, xt)[1])[0]
        fd = (net.predict(p, xt + 1e-5) - net.predict(p, xt - 1e-5)) / 2e-5
        return mse_loss(net.predict(p, xt), np.sin(xt))[0], rel_error(slope, fd)

    (mse_bug, slope_bug), (mse_ok, slope_ok) = fit(suspect("01")), fit(REFERENCE["mlp_backward"])
    assert mse_bug < 2 * mse_ok + 1e-3 and slope_bug > 1e-2 and slope_ok < 1e-6


def test_each_find_the_bug_chapter_hands_over_its_suspect_and_grades_the_fix():
    import json
    notebooks = Path(__file__).resolve().parents[2] / "notebooks"
    for chapter in SUSPECTS:
        (path,) = notebooks.glob(f"{chapter}_*.ipynb")
        cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
        code = "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")
        text = "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "markdown")
        assert f'suspect("{chapter}")' in code and f'grade_fix("{chapter}", ' in code, path.name
        assert "getsource(suspect" not in code and "getsource(colleague" not in code, path.name  # unlabelled, unread
        assert "find the bug" in text.lower() and "#find-the-bug)" in text, path.name
        assert "fix" in "".join(cells[-1]["source"]).split("exercise_report(")[1], path.name  # counted in the report


def test_a_one_line_answer_that_reads_like_the_packages_is_the_students():
    """Two people can write the same one-liner: only longer bodies are compared as copies."""
    from wdail_np.imitation.rewards import EXP_CAP
    from wdail_np.teaching.student import package_copy

    scope = {"np": np, "EXP_CAP": EXP_CAP}
    exec("def exp(x):\n    return np.exp(np.minimum(np.asarray(x, dtype=np.float64), EXP_CAP))\n", scope)
    assert package_copy("exp", scope["exp"]) is None
    from wdail_np.nn.layers import _sigmoid
    helper = {"_sigmoid": _sigmoid}
    exec("def sigmoid(x):\n    return _sigmoid(x)\n", helper)
    assert "calls the package's" in package_copy("sigmoid", helper["sigmoid"])
