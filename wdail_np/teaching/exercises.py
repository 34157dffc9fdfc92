"""The notebooks' exercises, graded like the homework (``homework.engine.Result``).

A notebook cell holds the stub (``None``) and hands it over with what the exercise is about::

    ex3_1 = grade_exercise("3.1", w1_ex, a=a_ex, b=b_ex)

- ``None``: the exercise is still open (status "skipped"), the notebook runs on;
- right: "pass", with the relative error against the truth;
- wrong: "fail"; the line names the classic mistake when the answer agrees with one of the
  exercise's known-wrong answers, and ``ExerciseError`` stops the notebook there.

The exercises themselves (truth, solution, mistakes) are in ``exercise_checks``;
``exercise_report`` prints a chapter's count of attempted and correct.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..checks.gradcheck import rel_error
from .exercise_checks import EXERCISES, Exercise
from .homework.engine import FLOOR, Mistake, Result

__all__ = ["EXERCISES", "ExerciseError", "exercise_report", "grade_exercise"]


class ExerciseError(AssertionError):
    """A wrong answer: the message is the grade's line, then the answer and the truth."""


def _difference(ex: Exercise, answer, truth) -> tuple[bool, float | None, str]:
    """(right?, error, what differs) of one answer against the truth."""
    if ex.kind == "integer":
        if isinstance(answer, bool) or not isinstance(answer, (int, np.integer)) and not (
                isinstance(answer, (float, np.floating)) and float(answer).is_integer()):
            return False, None, f"the answer should be an integer, got {answer!r}"
        return int(answer) == int(truth), None, f"your answer {int(answer)}"
    a = np.asarray(answer, dtype=np.float64)
    t = np.asarray(truth, dtype=np.float64)
    if a.shape != t.shape:
        return False, None, f"your answer has shape {a.shape}, expected {t.shape}"
    if not np.all(np.isfinite(a)):
        return False, None, "your answer holds NaN or inf"
    if ex.kind == "number":
        err = float(abs(a - t) / max(abs(t), FLOOR))
    else:
        err = rel_error(a, t, tiny=FLOOR)
    return err <= ex.tol, err, ""


def grade_exercise(number: str, answer, log: Callable | None = print, **given) -> Result:
    """Grade the answer to exercise ``number`` (see ``EXERCISES``) given what it is about.

    Returns the ``Result`` ("skipped" while ``answer`` is None, else "pass"); a wrong answer
    prints its line and raises ``ExerciseError`` with the answer and the truth."""
    ex = EXERCISES.get(str(number))
    if ex is None:
        raise KeyError(f"no exercise {number!r}; exercises with a check: {', '.join(EXERCISES)}")
    if set(given) != set(ex.given):
        raise TypeError(f"{ex.label} is graded on {', '.join(ex.given)}; got {', '.join(sorted(given)) or 'nothing'}")
    r, truth = _grade(ex, answer, given)
    if log:
        log(r.line())
    if r.status == "fail":
        raise ExerciseError(f"{r.line()}\nyour answer:\n{np.asarray(answer)}\nexpected:\n{np.asarray(truth)}")
    return r


def _grade(ex: Exercise, answer, given: dict) -> tuple[Result, object]:
    """The grade of ``answer`` and the truth it was compared with (None for an open stub)."""
    chapter = f"ch{int(ex.number.split('.')[0]):02d}"
    if answer is None:
        return Result(chapter, ex.label, "skipped",
                      diagnosis="not attempted yet (replace the None in the stub with your answer)"), None
    truth = ex.truth(**given)
    right, err, detail = _difference(ex, answer, truth)
    if right:
        return Result(chapter, ex.label, "pass", rel_error=err), truth
    named = tuple(m.name for m in ex.mistakes if _is_mistake(ex, answer, m, given, truth))
    diagnosis = "; ".join(m.message for m in ex.mistakes if m.name in named) or detail or "differs from the truth"
    return Result(chapter, ex.label, "fail", rel_error=err, diagnosis=diagnosis, detail=detail, mistakes=named), truth


def _is_mistake(ex: Exercise, answer, mistake: Mistake, given: dict, truth) -> bool:
    """Does the answer agree with the mistake's, where that differs from the truth?"""
    try:
        wrong = mistake.fn(**given)
    except Exception:  # a variant that cannot be computed for these inputs names nothing
        return False
    if _difference(ex, wrong, truth)[0]:
        return False
    return _difference(ex, answer, wrong)[0]


def exercise_report(results: list[Result], log: Callable | None = print) -> tuple[int, int]:
    """Print and return (attempted, correct) over a chapter's exercises with a check."""
    attempted = [r for r in results if r.attempted]
    correct = [r for r in attempted if r.passed]
    names = ", ".join(r.name.split(" (")[0].removeprefix("Exercise ") for r in attempted)
    if log:
        log(f"exercises with a check: {len(attempted)} of {len(results)} attempted, {len(correct)} correct"
            + (f" ({names})" if names else ""))
    return len(attempted), len(correct)
