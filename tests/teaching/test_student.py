"""The chapters compute with the student's function once it passes its grade (``teaching.student``),
and the find-the-bug suspects are wrong in a way the homework's grader names (``teaching.find_the_bug``)."""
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


def _copy_of_reference(name: str) -> str:
    return (f"(lambda ref: (lambda *a, **k: ref(*a, **k)))(__import__('wdail_np.teaching.homework.reference', "
            f"fromlist=['_']).REFERENCE[{name!r}])")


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
    _write(ws, "linear_backward", _copy_of_reference("linear_backward"))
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
    assert "fails its grade" in c.why and "missing f′" in c.why
    assert passing_workspace(str(ws)) is None


def test_overrides_hold_only_the_students_functions(tmp_path):
    ws = tmp_path / "hw"
    hw.init(str(ws), log=None)
    _write(ws, "gae", _copy_of_reference("gae"))
    gae, surr = (yours_or_package(n, str(ws), log=None) for n in ("gae", "clipped_surrogate"))
    assert overrides(gae, surr) == {"gae": gae.fn}
    assert passing_workspace(str(ws)) == str(ws) and passing_workspace(str(tmp_path / "none")) is None
    with pytest.raises(KeyError, match="no homework function 'nope'"):
        yours_or_package("nope")


@pytest.mark.parametrize("chapter", list(SUSPECTS))
def test_every_suspect_fails_its_grade_with_a_named_mistake_and_a_fix_passes(chapter):
    name, _ = SUSPECTS[chapter]
    r = grade_fix(chapter, suspect(chapter), log=None)
    assert r.status == "fail" and r.mistakes, r.line()
    assert grade_fix(chapter, None, log=None).status == "skipped"
    assert grade_fix(chapter, REFERENCE[name], log=None).status == "pass"
    with pytest.raises(KeyError, match="no find-the-bug in chapter '05'"):
        suspect("05")


def test_the_chapter_01_suspect_does_not_learn_the_sine():
    """What chapter 01 shows: the same fit with the suspect's backward ends far worse (600 steps)."""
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
        return mse_loss(net.predict(p, xt), np.sin(xt))[0]

    assert fit(suspect("01")) > 10 * fit(REFERENCE["mlp_backward"])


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
        assert "find out" in text.lower() and "#find-the-bug)" in text, path.name
        assert "fix" in "".join(cells[-1]["source"]).split("exercise_report(")[1], path.name  # counted in the report
