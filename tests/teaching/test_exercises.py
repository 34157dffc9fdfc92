"""The notebooks' exercise checks (``teaching.exercises``): every published solution passes, every
known mistake fails and is named, an open stub is skipped, and every notebook grades its
exercises with them."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from wdail_np.imitation.bc import bc_loss_and_grads
from wdail_np.imitation.demos import shipped_demos_path
from wdail_np.checks.nn import random_params
from wdail_np.nn.mlp import MLP
from wdail_np.rl.policy import GaussianPolicy
from wdail_np.teaching.exercises import EXERCISES, ExerciseError, exercise_report, grade_exercise

NOTEBOOKS = Path(__file__).resolve().parents[2] / "notebooks"


def _given(number: str) -> dict:
    """What the notebook hands over for exercise ``number``, at fixed random non-trivial values."""
    rng = np.random.default_rng(int(number.replace(".", "")))
    net = MLP((3, 5, 1), activation="tanh")
    params = random_params(net, rng)
    x = rng.standard_normal((4, 3))
    values, done = rng.standard_normal(6), np.array([0, 0, 1, 0, 1, 1], bool)
    next_values = np.where(done, rng.standard_normal(6), np.append(values[1:], 0.0))  # V(s'_t) = V(s_{t+1}) within an episode
    stream = dict(rewards=rng.standard_normal(6), values=values, next_values=next_values,
                  terminated=np.array([0, 0, 1, 0, 0, 0], bool), truncated=np.array([0, 0, 0, 0, 1, 0], bool),
                  gamma=0.99)
    if number == "6.1":
        pol = GaussianPolicy(4, 2, (16, 16), rng=rng)
        pol.params.update(random_params(pol.net, rng))
        return dict(policy=pol, obs_n=rng.standard_normal((60, 4)), act=rng.standard_normal((60, 2)))
    return {
        "1.1": dict(z=2.0 * rng.standard_normal((4, 3)), dy=rng.standard_normal((4, 3))),
        "1.2": dict(p=rng.standard_normal((5, 2)), t=rng.standard_normal((5, 2))),
        "2.1": dict(net=net, params=params, x=x),
        "2.2": dict(net=net, params=params, x=x, v=rng.standard_normal(x.shape)),
        "2.3": dict(net=net, params=params, x=x, v=rng.standard_normal(x.shape)),
        "3.1": dict(a=rng.standard_normal(500), b=0.5 + 3.0 * rng.standard_normal(500)),  # the CDFs cross
        "3.2": dict(z=4.0 * rng.standard_normal(8)),
        "4.1": dict(r=np.array([0.5, 0.9, 1.1, 1.5, 0.5, 0.9, 1.1, 1.5]),
                    A=np.array([1.0, 1.0, 1.0, 1.0, -1.0, -1.0, -1.0, -2.0]), eps=0.2),
        "4.2": stream,
        "5.1": dict(R_learner=0.37 * 3700 + 0.63 * -20.0, R_rand=-20.0, R_exp=3700.0),
        "5.2": dict(path=shipped_demos_path("Hopper-v5")),
        "6.2": dict(eps=0.002, T=1000),
        "7.1": dict(epochs=[100, 100, 5, 5, 5], steps_per_epoch=16),
        "7.2": dict(epochs=5, rollout_steps=2048, batch=128, n_expert=200),
        "8.1": dict(mu=3.0, x=np.linspace(-2.0, 5.0, 8)),
        "8.2": dict(D_E=1.0 + rng.standard_normal(40), D_pi=rng.standard_normal(30)),
        "9.1": dict(gamma=0.99),
        "9.2": dict(rows=[{"train_episode_length": float(n)} for n in rng.integers(10, 100, 8)]),
        "10.1": dict(scores=np.concatenate([rng.uniform(0.0, 0.1, 6), rng.uniform(0.3, 0.7, 5), rng.uniform(0.9, 1.05, 7)])),
        "10.2": dict(s=0.23),
    }[number]


@pytest.mark.parametrize("number", list(EXERCISES))
def test_the_published_solution_passes(number):
    given = _given(number)
    r = grade_exercise(number, EXERCISES[number].solution(**given), log=None, **given)
    assert r.status == "pass", r.line()


@pytest.mark.parametrize("number", list(EXERCISES))
def test_every_known_mistake_fails_and_is_named(number):
    ex, given = EXERCISES[number], _given(number)
    assert ex.mistakes, f"exercise {number} recognises no mistake"
    for m in ex.mistakes:
        wrong = m.fn(**given)
        lines = []
        with pytest.raises(ExerciseError) as err:
            grade_exercise(number, wrong, log=lines.append, **given)
        assert m.name in lines[0] and " fail" in lines[0], (m.name, lines)
        assert re.search(r"expected:", str(err.value))


@pytest.mark.parametrize("number", list(EXERCISES))
def test_an_open_stub_is_skipped_and_a_wrong_shape_fails(number):
    ex, given = EXERCISES[number], _given(number)
    r = grade_exercise(number, None, log=None, **given)
    assert r.status == "skipped" and not r.attempted and "not attempted" in r.diagnosis
    bad = "seven" if ex.kind == "integer" else np.zeros(17)
    with pytest.raises(ExerciseError, match="integer|shape"):
        grade_exercise(number, bad, log=None, **given)


def test_the_truth_of_the_ml_sigma_is_where_the_bc_gradient_vanishes():
    given = _given("6.1")
    pol = given["policy"]
    pol.params["log_std"] = EXERCISES["6.1"].truth(**given)
    _, g = bc_loss_and_grads(pol, given["obs_n"], given["act"])
    assert np.abs(g["log_std"]).max() < 1e-10


def test_the_compounding_errors_truth_agrees_with_a_simulation():
    first = np.random.default_rng(62).geometric(0.002, size=200_000)
    simulated = np.mean(np.maximum(1000 - first + 1, 0))
    assert EXERCISES["6.2"].truth(eps=0.002, T=1000) == pytest.approx(simulated, rel=0.01)


def test_bad_calls_name_the_problem():
    with pytest.raises(KeyError, match="no exercise '9.9'"):
        grade_exercise("9.9", 1)
    with pytest.raises(TypeError, match="graded on z, dy"):
        grade_exercise("1.1", np.zeros(3), z=np.zeros(3))
    with pytest.raises(ExerciseError, match="NaN"):
        grade_exercise("3.2", np.full(8, np.nan), log=None, **_given("3.2"))


def test_exercise_report_counts_attempted_and_correct():
    g = _given("9.1")
    results = [grade_exercise("9.1", None, log=None, **g), grade_exercise("9.1", 230, log=None, **g)]
    lines = []
    assert exercise_report(results, log=lines.append) == (1, 1)
    assert lines == ["exercises with a check: 1 of 2 attempted, 1 correct (9.1)"]


def test_every_notebook_grades_its_exercises_with_these_checks():
    """Each exercise with a check is graded in its chapter by ``grade_exercise`` (no check of its own
    in the cell), and the chapter's last cell reports them with ``exercise_report``."""
    for path in sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb")):
        chapter = str(int(path.name[:2]))
        cells = ["".join(c["source"]) for c in json.loads(path.read_text(encoding="utf-8"))["cells"] if c["cell_type"] == "code"]
        code = "\n".join(cells)
        mine = [n for n in EXERCISES if n.split(".")[0] == chapter]
        assert mine, path.name
        for n in mine:
            assert re.search(rf'grade_exercise\("{re.escape(n)}"', code), (path.name, n)
        assert "exercise_report(" in cells[-1], path.name
        assert "check_gradient_answer" not in code and "not attempted yet" not in code, path.name


def test_the_readme_counts_the_known_mistakes():
    readme = (NOTEBOOKS.parent / "README.md").read_text(encoding="utf-8")
    n = sum(len(e.mistakes) for e in EXERCISES.values())
    assert f"the {n} known-wrong answers in `exercise_checks.py`" in readme
