"""How one function is graded: cases, outcomes, checks and the diagnosis of a failure.

A ``Task`` is one function of the homework. Its ``cases`` (built once, from fixed seeds, in
float64 with tanh at random non-trivial parameters) hold the arguments of a call and, for
gradient outputs, what central finite differences give. ``outputs`` turns whatever the function
returned into named arrays (``{"dx": ..., "dW": ...}``). A function is then graded by

1. calling it on every case (on copies of the arguments, with numpy warnings silenced); a
   ``NotImplementedError`` on the first case means "not attempted yet": the grade is *skipped*;
2. checking the outputs: every named array is present, has the reference's shape, is close
   to the finite differences (gradients) and to the package's reference (every output), and no
   argument was changed in place;
3. on a failure, comparing the outputs with those of the task's known-wrong variants
   (``Mistake``): where the student's output differs from the reference, does it agree with a
   variant's? Then the diagnosis names that mistake. When none agrees, the diagnosis says
   where the answer is wrong (``locate``): each output's relative error, the worst first, and
   the simple factor (−1, 2, N, λ, ...) an output is off by, if it is.

The error shown is the worst relative error ‖a − b‖ / max(‖a‖ + ‖b‖, 1e-8) over all checks
(an output whose true value is 0 is so compared in absolute terms, at 1e-8).
"""
from __future__ import annotations

import copy
import inspect
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Callable

import numpy as np

from .locate import FLOOR, locate
from .reference import REFERENCE, TOLERANCE, rel_error
from .wire import arrays, decode, line_in


class BadOutput(Exception):
    """Raised by a task's ``outputs`` when the returned value cannot be read (says what is wrong)."""


@dataclass(frozen=True)
class Case:
    """One call: ``fn(*args, **kwargs)``; ``fd`` maps output names to finite-difference gradients."""

    label: str
    args: tuple
    fd: dict = field(default_factory=dict)
    kwargs: dict = field(default_factory=dict)
    errstate: dict | None = None
    """np.errstate for the call (default: every floating-point warning ignored)."""


@dataclass(frozen=True)
class Mistake:
    """A known-wrong variant of a task's function: ``fn`` makes the mistake ``name``."""

    name: str
    hint: str
    fn: Callable

    @property
    def message(self) -> str:
        return f"{self.name}: {self.hint}"


@dataclass(frozen=True)
class Raised:
    """The outcome of a call that raised."""

    type: str
    message: str
    line: int | None = None
    """The line of the function's own file where it raised (the deepest one), if known."""

    def __str__(self) -> str:
        at = f" at line {self.line}" if self.line else ""
        return f"raised {self.type}{at}: {self.message}"


def _own_line(e: BaseException, fn) -> int | None:
    """The deepest line of ``e``'s traceback in the file that defines ``fn``."""
    code = getattr(fn, "__code__", None) or getattr(getattr(fn, "__func__", None), "__code__", None)
    return None if code is None else line_in(e, code.co_filename)


@dataclass(frozen=True)
class Result:
    """The grade of one function. ``status`` is "pass", "fail" or "skipped"; ``rel_error`` the
    worst relative error over its checks (None when nothing could be compared); ``diagnosis``
    the mistake recognised (or the first failed check), ``detail`` the failed checks;
    ``mistakes`` the names of the known-wrong variants the output agrees with; ``output`` what
    the student's code printed while it was graded, ``seconds`` how long that took (both filled
    in by ``sandbox``)."""

    chapter: str
    name: str
    status: str
    rel_error: float | None = None
    diagnosis: str = ""
    detail: str = ""
    mistakes: tuple = ()
    output: str = ""
    seconds: float | None = None
    case: str = ""
    """The label of the first case that failed (its shapes, and its seed if it is a hidden one)."""
    flags: tuple = ()
    """What the copy flags (``flags``) and the grading child's audit hook found in this function."""

    def line(self) -> str:
        """One line: name, status, error, diagnosis and what failed."""
        err = "" if self.rel_error is None else f", relative error {self.rel_error:.1e}"
        diag = f"; {self.diagnosis}" if self.diagnosis else ""
        detail = f" [{self.detail}]" if self.detail and self.detail != self.diagnosis else ""
        return f"{self.name}: {self.status}{err}{diag}{detail}"

    @property
    def passed(self) -> bool:
        return self.status == "pass"

    @property
    def attempted(self) -> bool:
        return self.status != "skipped"


def _changed_arguments(before: tuple, after: dict) -> list[str]:
    """Paths of the arrays in ``before`` (a case's arguments) that are not the same in ``after``
    (path -> array, the copies the function was called with, after the call)."""
    return [f"argument{p}" for p, a in arrays(before)
            if not isinstance(after.get(p), np.ndarray) or after[p].shape != a.shape
            or not np.array_equal(after[p], a, equal_nan=True)]


def _close(a: np.ndarray, b: np.ndarray, tol: float = TOLERANCE) -> bool:
    """Same shape, NaN in the same places, the rest within ``tol`` (relative, floored)."""
    if a.shape != b.shape:
        return False
    na, nb = ~np.isfinite(a), ~np.isfinite(b)
    if not np.array_equal(na, nb) or not np.array_equal(a[na], b[nb], equal_nan=True):
        return False
    return rel_error(a[~na], b[~nb], tiny=FLOOR) <= tol


@dataclass(frozen=True, eq=False)
class Task:
    """One graded function: ``name`` as the workspace spells it, the chapter it belongs to, the
    equation it implements, the cases (a function building them) and how to read its output."""

    chapter: str
    name: str
    equation: str
    make_cases: Callable[[], list]
    outputs: Callable[[Any, tuple], dict]
    mistakes: tuple = ()
    hidden: Callable[[int], list] | None = None
    """The hidden cases drawn from a seed (``hidden_cases``), or None."""

    @property
    def reference(self) -> Callable:
        return REFERENCE[self.name]

    @cached_property
    def signature(self) -> inspect.Signature | None:
        """The reference's signature (how a case's arguments are named in a diagnosis)."""
        try:
            return inspect.signature(self.reference)
        except (TypeError, ValueError):
            return None

    def read(self, raw, case: Case):
        """The named float64 arrays of a returned value ``raw`` (``outputs``), or a ``Raised``
        ("BadOutput") saying why it cannot be read: a list, None, a matrix or a wrong dtype
        where an array is required, say."""
        try:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                named = self.outputs(raw, case.args)
            return {k: np.asarray(v, dtype=np.float64) for k, v in named.items()}
        except BadOutput as e:
            return Raised("BadOutput", str(e))

    def call(self, fn: Callable, case: Case):
        """Outcome of ``fn`` on ``case``, in this process: a dict of float64 arrays or a
        ``Raised``; and the names of the arguments it changed in place."""
        args, kwargs = copy.deepcopy(case.args), copy.deepcopy(case.kwargs)
        try:
            with warnings.catch_warnings(), np.errstate(**(case.errstate or {"all": "ignore"})):
                warnings.simplefilter("ignore")
                out = fn(*args, **kwargs)
        except Exception as e:  # the student's code may raise anything: it is reported, not re-raised
            return Raised(type(e).__name__, str(e).splitlines()[0] if str(e) else "", _own_line(e, fn)), []
        named = self.read(out, case)
        return named, ([] if isinstance(named, Raised) else _changed_arguments(case.args, dict(arrays(args))))

    def received(self, sent: dict, case: Case):
        """Outcome of one call made in a grading child, from what it sent (``child._call``)."""
        if "raised" in sent:
            r = sent["raised"] if isinstance(sent["raised"], dict) else {}
            line = r.get("line")
            return Raised(str(r.get("type", "?"))[:80], str(r.get("message", ""))[:300],
                          line if isinstance(line, int) else None), []
        named = self.read(decode(sent.get("value")), case)
        after = sent.get("after") if isinstance(sent.get("after"), dict) else {}
        return named, ([] if isinstance(named, Raised)
                       else _changed_arguments(case.args, {str(k): decode(v) for k, v in after.items()}))

    def prepare(self, seed: int | None = None):
        """(cases, the reference's outcomes, every mistake's outcomes): the public cases and,
        with ``seed``, the hidden ones drawn from it; computed once per seed."""
        cache = self.__dict__.setdefault("_prepared", {})
        if seed not in cache:
            cases = list(self.make_cases()) + ([] if seed is None or self.hidden is None else list(self.hidden(seed)))
            ref = [self.call(self.reference, c)[0] for c in cases]
            bad = [r for r in ref if isinstance(r, Raised)]
            assert not bad, f"the reference of {self.name} raised on its own cases: {bad[0]}"
            wrong = {m.name: [self.call(m.fn, c)[0] for c in cases] for m in self.mistakes}
            cache[seed] = cases, ref, wrong
        return cache[seed]

    @property
    def prepared(self):
        """``prepare()``: the public cases only."""
        return self.prepare(None)


def _compare(case: Case, out, ref: dict, changed: list[str]):
    """(worst relative error, whether some output could not be measured, problems) of one
    outcome against its case."""
    if isinstance(out, Raised):
        return None, True, [f"{out} (case {case.label})"]
    problems, errs, unmeasured = [], [], False
    for key, want in ref.items():
        got = out.get(key)
        if got is None:
            problem = f"no output {key!r}"
        elif got.shape != want.shape:
            problem = f"{key} has shape {got.shape}, expected {want.shape}"
        elif not np.all(np.isfinite(got)):
            problem = f"{key} is not finite (NaN or inf)"
        else:
            problem = None
        if problem:
            problems.append(f"{problem} (case {case.label})")
            unmeasured = True
            continue
        for what, target in (("finite differences", case.fd.get(key)), ("the reference", want)):
            if target is None:
                continue
            err = rel_error(got, target, tiny=FLOOR)
            errs.append(err)
            if err > TOLERANCE:
                problems.append(f"{key}: relative error {err:.1e} against {what} (case {case.label})")
    problems += [f"changes {c} in place (case {case.label})" for c in changed]
    return (max(errs) if errs else None), unmeasured, problems


def _recognise(outs: list, refs: list, wrong: dict[str, list]) -> list[str]:
    """Names of the mistakes that explain the student's outcomes: those whose outcomes agree
    with the student's everywhere (if any do), else those that agree wherever the student's
    differ from the reference's (a mistake made in one layer of several, say)."""
    full, partial = [], []
    for name, mouts in wrong.items():
        agree, differs, everywhere = True, False, True
        for out, ref, mout in zip(outs, refs, mouts):
            if isinstance(out, Raised) or isinstance(mout, Raised):
                same = isinstance(out, Raised) and isinstance(mout, Raised) and out.type == mout.type
                agree &= same
                differs |= same
                everywhere &= same
                continue
            for key in ref:
                got = out.get(key)
                if got is None:
                    everywhere = False
                    continue
                same = key in mout and _close(got, mout[key])
                everywhere &= same
                if not _close(got, ref[key]):
                    differs = True
                    agree &= same
        if agree and differs:
            (full if everywhere else partial).append(name)
    return full or partial


BOTTOM_UP = {"input_gradient_backward"}
"""Functions whose layer gradients come from a sweep that runs up the network first."""


def _elementwise(cases: list, outs: list, refs: list) -> str:
    """For a function of one array applied element by element (a reward shape): the first
    inputs where the answer is wrong, 'x = 745, 1000 (of case …)'; "" otherwise."""
    for case, out, ref in zip(cases, outs, refs):
        if len(case.args) != 1 or not isinstance(case.args[0], np.ndarray) or not isinstance(out, dict):
            return ""
        x = case.args[0]
        for key, want in ref.items():
            got = out.get(key)
            if got is None or got.shape != x.shape or want.shape != x.shape:
                return ""
            bad = ~np.isclose(got, want, rtol=TOLERANCE, atol=FLOOR, equal_nan=True)
            if bad.any():
                shown = ", ".join(f"{v:g}" for v in x[bad][:4]) + (f" and {bad.sum() - 4} more" if bad.sum() > 4 else "")
                return f"x = {shown} (of {bad.size} in case {case.label})"
    return ""


def grade_function(task: Task, fn: Callable, seed: int | None = None) -> Result:
    """Grade ``fn`` as ``task``'s function, in this process (see the module docstring)."""
    cases, _, _ = task.prepare(seed)
    calls = []
    for i, case in enumerate(cases):
        calls.append(task.call(fn, case))
        if i == 0 and isinstance(calls[0][0], Raised) and calls[0][0].type == "NotImplementedError":
            break
    return grade_outcomes(task, calls, seed)


def grade_outcomes(task: Task, calls: list, seed: int | None = None) -> Result:
    """The ``Result`` of ``task``'s function from its outcomes, (outcome, arguments changed)
    per case in ``task.prepare(seed)``'s order: here every check and diagnosis is made."""
    cases, refs, wrong = task.prepare(seed)
    outs, errs, unmeasured, problems, first, failing = [], [], False, [], "", []
    if len(calls) < len(cases) and not (calls and isinstance(calls[0][0], Raised)
                                        and calls[0][0].type == "NotImplementedError"):
        return Result(task.chapter, task.name, "fail", diagnosis=f"ran {len(calls)} of {len(cases)} cases")
    for i, (case, (out, changed)) in enumerate(zip(cases, calls)):
        if i == 0 and isinstance(out, Raised) and out.type == "NotImplementedError":
            own = out.message.startswith(f"{task.name}:") or not out.message
            why = "" if own else f" (NotImplementedError: {out.message[:70]})"
            return Result(task.chapter, task.name, "skipped", diagnosis="not attempted yet" + why)
        outs.append(out)
        err, unmeasurable, probs = _compare(case, out, refs[i], changed)
        first = first or (case.label if probs else "")
        failing += [case.label] if probs else []
        problems += probs
        unmeasured |= unmeasurable
        errs += [] if err is None else [err]
    worst = max(errs) if errs else None
    if not problems:
        return Result(task.chapter, task.name, "pass", worst)
    if unmeasured and (worst is None or worst <= TOLERANCE):
        worst = None  # the small errors of the outputs that could be compared would mislead
    names = _recognise(outs, refs, wrong)
    by_name = {m.name: m for m in task.mistakes}
    detail = "; ".join(problems[:3]) + (f" (and {len(problems) - 3} more)" if len(problems) > 3 else "")
    if names:
        diagnosis = "looks like " + " or ".join(by_name[n].message for n in names)
    else:  # no known mistake: where the outputs differ from the truth, array by array
        where = None if unmeasured else locate(task.signature, cases, outs, refs, task.name in BOTTOM_UP)
        moved = [p for p in problems if p.startswith("changes ")]
        diagnosis = "; ".join(([where] if where else [problems[0]]) + (moved[:1] if where and moved else []))
    at = _elementwise(cases, outs, refs)
    diagnosis += f"; wrong at {at}" if at else ""
    if "(case " not in diagnosis:
        diagnosis += (f"; wrong only in case {' and in case '.join(failing)}" if len(failing) < len(cases)
                      else f"; first failing case: {first}")
    return Result(task.chapter, task.name, "fail", worst, diagnosis, detail, tuple(names), case=first)
