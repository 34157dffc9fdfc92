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
import textwrap
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Callable

import numpy as np

from .locate import FLOOR, locate
from .reference import REFERENCE, TOLERANCE, rel_error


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


def line_in(e: BaseException, filename: str) -> int | None:
    """The deepest line of ``e``'s traceback in the file ``filename``, or None."""
    line, tb = None, e.__traceback__
    while tb is not None:
        if tb.tb_frame.f_code.co_filename == filename:
            line = tb.tb_lineno
        tb = tb.tb_next
    return line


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


def _arrays(obj, path="", depth=0):
    """(path, array) of every numpy array inside tuples, lists, dicts and plain objects."""
    if isinstance(obj, np.ndarray):
        yield path, obj
    elif depth > 4:
        return
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _arrays(v, f"{path}[{k!r}]", depth + 1)
    elif isinstance(obj, (tuple, list)):
        for i, v in enumerate(obj):
            yield from _arrays(v, f"{path}[{i}]", depth + 1)
    elif hasattr(obj, "__dict__") and not callable(obj):
        for k, v in vars(obj).items():
            yield from _arrays(v, f"{path}.{k}", depth + 1)


def _changed_arguments(before: tuple, after: tuple) -> list[str]:
    """Paths of the arrays in ``before`` that are not the same in ``after`` (a call's arguments)."""
    now = dict(_arrays(after))
    return [f"argument{p}" for p, a in _arrays(before)
            if p not in now or now[p].shape != a.shape or not np.array_equal(now[p], a, equal_nan=True)]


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

    def call(self, fn: Callable, case: Case):
        """Outcome of ``fn`` on ``case``: a dict of float64 arrays or a ``Raised``; and the names
        of the arguments it changed in place."""
        args, kwargs = copy.deepcopy(case.args), copy.deepcopy(case.kwargs)
        try:
            with warnings.catch_warnings(), np.errstate(**(case.errstate or {"all": "ignore"})):
                warnings.simplefilter("ignore")
                out = fn(*args, **kwargs)
                named = self.outputs(out, args)
            named = {k: np.asarray(v, dtype=np.float64) for k, v in named.items()}
        except BadOutput as e:
            return Raised("BadOutput", str(e)), []
        except Exception as e:  # the student's code may raise anything: it is reported, not re-raised
            return Raised(type(e).__name__, str(e).splitlines()[0] if str(e) else "", _own_line(e, fn)), []
        return named, _changed_arguments(case.args, args)

    @cached_property
    def prepared(self):
        """(cases, the reference's outcomes, every mistake's outcomes), computed once."""
        cases = self.make_cases()
        ref = [self.call(self.reference, c)[0] for c in cases]
        bad = [r for r in ref if isinstance(r, Raised)]
        assert not bad, f"the reference of {self.name} raised on its own cases: {bad[0]}"
        wrong = {m.name: [self.call(m.fn, c)[0] for c in cases] for m in self.mistakes}
        return cases, ref, wrong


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


def grade_function(task: Task, fn: Callable) -> Result:
    """Grade ``fn`` as ``task``'s function (see the module docstring)."""
    cases, refs, wrong = task.prepared
    outs, errs, unmeasured, problems = [], [], False, []
    for i, case in enumerate(cases):
        out, changed = task.call(fn, case)
        if i == 0 and isinstance(out, Raised) and out.type == "NotImplementedError":
            own = out.message.startswith(f"{task.name}:") or not out.message
            why = "" if own else f" (NotImplementedError: {out.message[:70]})"
            return Result(task.chapter, task.name, "skipped", diagnosis="not attempted yet" + why)
        outs.append(out)
        err, unmeasurable, probs = _compare(case, out, refs[i], changed)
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
        where = None if unmeasured else locate(task.signature, cases, outs, refs)
        moved = [p for p in problems if p.startswith("changes ")]
        diagnosis = "; ".join(([where] if where else [problems[0]]) + (moved[:1] if where and moved else []))
    return Result(task.chapter, task.name, "fail", worst, diagnosis, detail, tuple(names))


OUTPUT_LINES = 4
"""Lines of a function's printed output shown under it in the report card."""


def shorten_output(text: str, lines: int = OUTPUT_LINES, width: int = 90) -> list[str]:
    """The first ``lines`` lines of ``text``, each cut at ``width`` characters, and a last line
    saying how much more there was."""
    rows = text.rstrip("\n").splitlines()
    dropped = rows.pop() if rows and rows[-1].startswith("... (") and rows[-1].endswith(" bytes more)") else None
    shown = [r if len(r) <= width else r[:width - 3] + "..." for r in rows[:lines]]
    if len(rows) > lines:
        shown.append(f"... ({len(rows) - lines} more lines" + (f", and {dropped[5:-1]} not kept)" if dropped else ")"))
    elif dropped:
        shown.append(dropped)
    return shown


def format_results(results: list[Result], width: int = 100) -> str:
    """The report card: one row per function (the diagnosis wrapped, what the function printed
    shortened under it), then the count of attempted and correct functions."""
    rows = [("chapter", "function", "status", "rel. error", "diagnosis")]
    for r in results:
        err = "-" if r.rel_error is None else f"{r.rel_error:.1e}"
        rows.append((r.chapter, r.name, r.status.upper() if r.status == "fail" else r.status, err, r.diagnosis))
    w = [max(len(row[i]) for row in rows) for i in range(4)]
    lines = []
    for row, printed in zip(rows, [""] + [r.output for r in results]):
        head = "  ".join(c.ljust(w[i]) for i, c in enumerate(row[:4]))
        wrapped = textwrap.wrap(row[4], max(width - len(head) - 2, 30)) or [""]
        lines.append(f"{head}  {wrapped[0]}".rstrip())
        lines += [" " * (len(head) + 2) + more for more in wrapped[1:]]
        if printed:
            lines.append(" " * (w[0] + 2) + "printed:")
            lines += [" " * (w[0] + 4) + "| " + p for p in shorten_output(printed, width=max(width - w[0] - 6, 30))]
    attempted = sum(r.attempted for r in results)
    correct = sum(r.passed for r in results)
    lines.append(f"{attempted} of {len(results)} attempted, {correct} correct")
    return "\n".join(lines)
