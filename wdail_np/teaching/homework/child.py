"""The grading child: a fresh isolated interpreter that runs one workspace's functions and sends
back only what they returned (``wire``), never a verdict.

The parent (``sandbox``) starts ``python -I -S -B -c BOOT`` in a temporary copy of the workspace,
with a temporary home, and writes the job on its stdin: a JSON line (the files, the names to
run in each, a nonce), then the cases' arguments, pickled by the parent (the only pickle of the
exchange, and it goes from the grader to the child). Then the child

1. keeps its stdout as the channel of messages and sends what the student's code prints
   (file descriptors 1 and 2) to the parent's second pipe; stdin becomes empty;
2. installs an audit hook noting writes outside the copy, reads of the package's or other
   workspaces' files (imports aside: the static scan judges those), exec/eval/compile and
   call-stack inspection (reported as flags);
3. executes each file as a fresh module and calls each function on copies of every case's
   arguments, sending for each case the value returned (or the exception raised) and the
   arguments' arrays after the call.

Before each message it writes a marker (with the nonce) to the output pipe, so that the parent
knows which function printed what. ``os._exit`` raises instead of exiting, so that its line is
known. This module imports only the standard library, numpy, the package's activations and ``wire``.
"""
from __future__ import annotations

import copy
import io
import json
import os
import pickle
import sys
import time
import types
import warnings

import numpy as np

from wdail_np.nn.layers import ACTIVATIONS

from .wire import arrays, encode, line_in

_MARK = "\x1e{nonce}:{seq}\x1e"


class StudentExit(BaseException):
    """Raised by ``os._exit`` while student code runs (the child reports it with its line)."""

    def __init__(self, code=0):
        super().__init__(code)
        self.code = code


def _first_line(e: BaseException) -> str:
    try:
        text = str(e)
    except Exception:  # a student's exception whose __str__ fails
        text = ""
    return text.splitlines()[0] if text.strip() else ""


def student_line(e: BaseException, path) -> int | None:
    path = str(path)
    if isinstance(e, SyntaxError) and e.filename == path and e.lineno:
        return e.lineno
    return line_in(e, path)


def describe(e: BaseException, path, at_import: bool = False) -> str:
    """What stopped the student's code, with its line: 'SyntaxError line 3: invalid syntax',
    'sys.exit(0) at line 5', 'os._exit(0) at line 5', 'ZeroDivisionError line 9: division by zero'."""
    line = student_line(e, path)
    if isinstance(e, SystemExit) or type(e).__name__ == "StudentExit":
        call = "sys.exit" if isinstance(e, SystemExit) else "os._exit"
        return (f"{call}({getattr(e, 'code', None)!r}) " + (f"at line {line}" if line else "called")
                + (": a graded file only defines functions" if at_import else ": a graded function returns its answer"))
    at = f" line {line}" if line else ""
    message = e.msg if isinstance(e, SyntaxError) else _first_line(e)
    return f"{type(e).__name__}{at}" + (f": {message}" if message else "")


class _Watch:
    """The audit hook's notes: what the student's code did that a flag reports."""

    WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_APPEND | os.O_CREAT | os.O_TRUNC

    def __init__(self, copy_root: str, package: str, others: list[str], files: list[str], graders: str = ""):
        self.copy_root, self.package = os.path.realpath(copy_root), os.path.realpath(package)
        self.own = os.path.dirname(self.copy_root) + os.sep  # its copy, home and temp folder
        self.graders = graders  # where every workspace's temporary copy lives (a prefix)
        self.others = [os.path.realpath(o) for o in others]
        self.files = set(files)
        self.notes, self.armed, self.busy = [], False, False

    def note(self, text: str) -> None:
        kind = text.split(":")[0] if ":" in text else " ".join(text.split()[:3])
        same = [n for n in self.notes if n.startswith(kind)]
        if text not in self.notes and len(same) < 3 and len(self.notes) < 30:
            self.notes.append(text)

    def take(self) -> list[str]:
        notes, self.notes = self.notes, []
        return notes

    def _from_student(self, depth: int) -> bool:
        """Whether one of the ``depth`` frames that raised the event is the student's code."""
        f = sys._getframe(2)
        for _ in range(depth):
            if f is None:
                return False
            if f.f_code.co_filename in self.files:
                return True
            f = f.f_back
        return False

    def __call__(self, event: str, args) -> None:
        if not self.armed or self.busy:
            return
        self.busy = True
        try:
            importing = sys._getframe(1).f_code.co_filename.startswith("<frozen importlib")
            if event == "open" and isinstance(args[0], (str, bytes, os.PathLike)) and not importing:
                path = os.path.realpath(os.fsdecode(args[0]))
                mode, flags = args[1], args[2] if len(args) > 2 else 0
                writes = (isinstance(mode, str) and any(c in mode for c in "wax+")) or (
                    mode is None and isinstance(flags, int) and flags & self.WRITE_FLAGS)
                inside = path == self.copy_root or path.startswith(self.copy_root + os.sep)
                if writes and not inside and path != os.devnull:
                    self.note(f"writes a file outside its folder: {path}")
                elif path.startswith(self.package + os.sep) and path.endswith(".py"):
                    self.note(f"reads the package's files: {os.path.relpath(path, os.path.dirname(self.package))}")
                elif any(path.startswith(o + os.sep) for o in self.others) or (
                        self.graders and path.startswith(self.graders) and not path.startswith(self.own)):
                    self.note(f"reads another workspace's files: {path}")
            elif event in ("exec", "compile") and self._from_student(1):
                self.note("runs code built at run time (exec, eval or compile)")
            elif event in ("sys._getframe", "sys._current_frames") and self._from_student(4):
                self.note("inspects the call stack")
        except Exception:  # a note is a courtesy: the grading goes on without it
            pass
        finally:
            self.busy = False


def exec_file(path, name: str) -> types.ModuleType:
    """Execute the file at ``path`` as a fresh module ``name`` in this process (registered in
    sys.modules, where dataclasses and pickling look a class's module up); no bytecode cached."""
    with open(path, encoding="utf-8") as f:  # FileNotFoundError if missing
        source = f.read()
    module = types.ModuleType(name)
    module.__file__ = str(path)
    sys.modules[name] = module
    exec(compile(source, str(path), "exec"), module.__dict__)
    return module


def _exec_file(path: str, name: str, watch: _Watch) -> types.ModuleType:
    with open(path, encoding="utf-8") as f:
        source = f.read()
    code = compile(source, path, "exec")
    module = types.ModuleType(name)
    module.__file__ = path
    sys.modules[name] = module
    watch.armed = True
    try:
        exec(code, module.__dict__)
    finally:
        watch.armed = False
    return module


def _call(fn, case, watch: _Watch, path: str) -> dict:
    """What ``fn`` did with one case: {"value", "after"} or {"raised"}; a BaseException that is
    not an Exception (an exit, Ctrl-C) propagates."""
    args, kwargs, errstate = case
    args, kwargs = copy.deepcopy(args), copy.deepcopy(kwargs)
    watch.armed = True
    try:
        with warnings.catch_warnings(), np.errstate(**(errstate or {"all": "ignore"})):
            warnings.simplefilter("ignore")
            out = fn(*args, **kwargs)
    except Exception as e:  # the student's code may raise anything: it is sent, not re-raised
        watch.armed = False
        return {"raised": {"type": type(e).__name__, "message": _first_line(e), "line": line_in(e, path)}}
    finally:
        watch.armed = False
    try:
        return {"value": encode(out), "after": {p: encode(a) for p, a in arrays(args)}}
    except Exception as e:  # a student's object that breaks while it is read
        return {"raised": {"type": "BadOutput", "message": f"the value returned cannot be read ({type(e).__name__})",
                           "line": None}}


class _Unpickler(pickle.Unpickler):
    """The cases' arguments as the parent pickled them, activations by name (``sandbox._Pickler``)."""

    def persistent_load(self, pid):
        return ACTIVATIONS[pid[1]]


def main() -> None:
    head = json.loads(sys.stdin.buffer.readline())
    cases = _Unpickler(io.BytesIO(sys.stdin.buffer.read(int(head["pickle_bytes"])))).load()
    channel = os.dup(1)
    os.dup2(2, 1)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    sys.stdin = open(os.devnull, encoding="utf-8")
    sys.stdout = open(1, "w", encoding="utf-8", errors="replace", closefd=False, buffering=1)
    sys.stderr = open(2, "w", encoding="utf-8", errors="replace", closefd=False, buffering=1)
    seq, harness = [0], os.getpid()

    def send(kind, **kw):
        if os.getpid() != harness:  # a process the student's code forked: it ends here, unheard
            real_exit(0)
        for stream in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__):
            try:
                stream.flush()
            except Exception:  # a stream the student's code replaced or closed
                pass
        try:
            os.write(2, _MARK.format(nonce=head["nonce"], seq=seq[0]).encode())
        except OSError:
            pass
        data = json.dumps({"kind": kind, "seq": seq[0], "notes": watch.take(), **kw}).encode()
        os.write(channel, b"%012d" % len(data) + data)
        seq[0] += 1

    real_exit = os._exit
    files = [f for f, _ in head["files"]]
    watch = _Watch(head["copy"], head["package"], head["others"], files, head.get("graders", ""))
    sys.addaudithook(watch)

    def student_exit(code=0):
        if os.getpid() != harness:  # a forked process exits for real
            real_exit(code)
        raise StudentExit(code)

    os._exit = student_exit
    send("ready")
    for path, names in head["files"]:
        try:
            module = _exec_file(path, f"wdail_homework_{os.path.splitext(os.path.basename(path))[0]}", watch)
        except BaseException as e:  # whatever the import does, it is reported, not obeyed
            send("load", path=path, error=describe(e, path, at_import=True))
            continue
        send("loaded", path=path)
        for name in names:
            send("start", name=name)
            t0 = time.perf_counter()
            fn = getattr(module, name, None)
            outcomes, stopped = [], None
            if callable(fn):
                try:
                    for case in cases[name]:
                        outcomes.append(_call(fn, case, watch, path))
                        if len(outcomes) == 1 and outcomes[0].get("raised", {}).get("type") == "NotImplementedError":
                            break
                except BaseException as e:  # sys.exit, os._exit, KeyboardInterrupt in the call
                    stopped = describe(e, path)
            send("result", name=name, defined=callable(fn), outcomes=outcomes, stopped=stopped,
                 seconds=time.perf_counter() - t0)
    send("done")
    sys.stdout.flush()
    real_exit(0)
