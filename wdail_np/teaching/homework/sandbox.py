"""The student's code in a child process: nothing it does at import or in a call stops the grader.

``grade_file(path, tasks, timeout)`` grades one workspace file's functions in a child process
(``multiprocessing`` with the 'forkserver' start method where there is one, else 'spawn'; the
fork server has the grading code imported, so a child costs a fork, not an interpreter start):

- the child imports the file and grades its functions in turn, telling the parent before and
  after each one (JSON over a pipe: nothing the child sends is ever executed by the parent);
- a function not graded within ``timeout`` seconds is a FAIL "timed out after N s: does it loop
  forever?"; the child, which leads its own process group, is killed with everything it started,
  and a fresh child grades the functions after it. An import that does not end within
  ``timeout`` fails the file's functions the same way;
- ``sys.exit``, ``os._exit`` (replaced in the child by an exception, so that its line is known),
  ``KeyboardInterrupt``, any exception and a syntax error, at import or in a call, are reported
  against the file and line; a child that dies anyhow else (a signal, a crash, no memory left)
  is reported with how it ended, and the next function is graded by a fresh child;
- what the student's code prints (stdout and stderr, caught at the file descriptors) is kept
  apart: per function, at most ``OUTPUT_LIMIT`` characters of it (``Result.output``);
- stdin is empty (``input()`` gets EOF instead of waiting) and no bytecode is written: grading
  leaves the workspace as it was.
"""
from __future__ import annotations

import dataclasses
import json
import multiprocessing as mp
import os
import signal
import sys
import time
import types
from multiprocessing.connection import wait
from pathlib import Path

from .engine import Result, grade_function, line_in
from .reference import StudentExit, exit_raises
from .tasks import TASKS

DEFAULT_TIMEOUT = 20.0
"""Seconds a function's grading (or a file's import) may take before it is stopped."""
STARTUP_LIMIT = 120.0
"""Seconds a child process may take to start (the first one starts the fork server too)."""
EXIT_GRACE = 2.0
"""Seconds a child that has said it is done gets to exit before it is killed."""
OUTPUT_LIMIT = 2000
"""Characters kept of what one function (or one import) prints."""


def exec_file(path: str | Path, name: str) -> types.ModuleType:
    """Execute the file at ``path`` as a fresh module ``name`` (registered in sys.modules, where
    dataclasses and pickling look a class's module up). No bytecode is cached."""
    path = Path(path)
    source = path.read_text(encoding="utf-8")  # FileNotFoundError if missing
    module = types.ModuleType(name)
    module.__file__ = str(path)
    sys.modules[name] = module
    exec(compile(source, str(path), "exec"), module.__dict__)
    return module


def _first_line(e: BaseException) -> str:
    try:
        text = str(e)
    except Exception:  # a student's exception whose __str__ fails
        text = ""
    return text.splitlines()[0] if text.strip() else ""


def student_line(e: BaseException, path: str | Path) -> int | None:
    """The line of the file at ``path`` where ``e`` was raised (the deepest one), or None."""
    path = str(path)
    if isinstance(e, SyntaxError) and e.filename == path and e.lineno:
        return e.lineno
    return line_in(e, path)


def describe(e: BaseException, path: str | Path, at_import: bool = False) -> str:
    """What stopped the student's code, with its line: 'SyntaxError line 3: invalid syntax',
    'sys.exit(0) at line 5', 'os._exit(0) at line 5', 'ZeroDivisionError line 9: division by zero'."""
    line = student_line(e, path)
    if isinstance(e, (SystemExit, StudentExit)):
        call = "sys.exit" if isinstance(e, SystemExit) else "os._exit"
        return (f"{call}({e.code!r}) " + (f"at line {line}" if line else "called")
                + (": a graded file only defines functions" if at_import else ": a graded function returns its answer"))
    at = f" line {line}" if line else ""
    message = e.msg if isinstance(e, SyntaxError) else _first_line(e)
    return f"{type(e).__name__}{at}" + (f": {message}" if message else "")


# -- the child ------------------------------------------------------------------------------
def _result_json(r: Result, seconds: float) -> dict:
    return {**dataclasses.asdict(r), "seconds": seconds}


def _child(path: str, names: list[str], msg, ack, out) -> None:
    """Import ``path`` and grade ``names``, sending ready / load / loaded / start / result / done,
    each acknowledged by the parent before the child goes on (so that the parent, reading what
    was printed before the acknowledgement, knows which function printed it)."""
    try:
        os.setsid()  # its own process group: killed with whatever it starts
    except OSError:
        pass
    sys.dont_write_bytecode = True
    os.environ["PYTHONDONTWRITEBYTECODE"] = "1"
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    for fd in (1, 2):
        os.dup2(out.fileno(), fd)
    out.close()
    sys.stdin = open(os.devnull, encoding="utf-8")

    def send(kind, **kw):
        for stream in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__):
            try:
                stream.flush()
            except Exception:  # a stream the student's code replaced or closed
                pass
        msg.send_bytes(json.dumps({"kind": kind, **kw}).encode())
        ack.recv_bytes()

    with exit_raises():
        send("ready")
        try:
            module = exec_file(path, f"wdail_homework_{Path(path).stem}")
        except BaseException as e:  # whatever the import does, it is reported, not obeyed
            send("load", error=describe(e, path, at_import=True))
            return
        send("loaded")
        for name in names:
            task = TASKS[name]
            task.prepared  # the cases and the reference's outcomes: the grader's time, not the student's
            send("start", name=name)
            t0 = time.perf_counter()
            try:
                fn = getattr(module, name, None)
                if callable(fn):
                    r = grade_function(task, fn)
                else:
                    r = Result(task.chapter, name, "skipped", diagnosis=f"{Path(path).name} defines no function {name}")
            except BaseException as e:  # sys.exit, os._exit, KeyboardInterrupt in the call
                r = Result(task.chapter, name, "fail", diagnosis=f"stopped the grading: {describe(e, path)}")
            send("result", result=_result_json(r, time.perf_counter() - t0))
        send("done")


# -- the parent -----------------------------------------------------------------------------
_CONTEXT = None


def _context():
    """The 'forkserver' context (its server imports the grading code and ``prepared``), else 'spawn'."""
    global _CONTEXT
    if _CONTEXT is None:
        if "forkserver" in mp.get_all_start_methods():
            _CONTEXT = mp.get_context("forkserver")
            _CONTEXT.set_forkserver_preload([__name__, f"{__package__}.prepared"])
        else:
            _CONTEXT = mp.get_context("spawn")
    return _CONTEXT


class _Output:
    """What a child printed since the last ``take``, at most OUTPUT_LIMIT characters of it."""

    def __init__(self):
        self.kept, self.dropped = bytearray(), 0

    def add(self, data: bytes) -> None:
        room = max(OUTPUT_LIMIT - len(self.kept), 0)
        self.kept += data[:room]
        self.dropped += max(len(data) - room, 0)

    def take(self) -> str:
        text = self.kept.decode("utf-8", errors="replace")
        if self.dropped:
            text += f"\n... ({self.dropped} bytes more)"
        self.kept, self.dropped = bytearray(), 0
        return text


def _how_it_ended(code) -> str:
    if code is None:
        return "the process stopped answering"
    if code < 0:
        try:
            return f"the process was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"the process was killed by signal {-code}"
    return f"the process ended with exit code {code}"


class _Child:
    """One child process grading ``names`` of the file at ``path``."""

    def __init__(self, path: Path, names: list[str]):
        ctx = _context()
        self.msg, msg_w = ctx.Pipe(duplex=False)
        ack_r, self.ack = ctx.Pipe(duplex=False)
        self.out, out_w = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=_child, args=(str(path), list(names), msg_w, ack_r, out_w),
                                   name=f"grade {path.name}")
        self.output = _Output()
        self.out_open = True
        main = sys.modules.get("__main__")
        # the child would import the parent's __main__ again (a teacher's script, a notebook's kernel)
        sys.modules["__main__"] = types.ModuleType("__main__")
        try:
            self.process.start()
        finally:
            sys.modules["__main__"] = main
            for conn in (msg_w, ack_r, out_w):
                conn.close()
        os.set_blocking(self.out.fileno(), False)

    def drain(self) -> None:
        while self.out_open:
            try:
                data = os.read(self.out.fileno(), 65536)
            except BlockingIOError:
                return
            except OSError:
                data = b""
            if not data:
                self.out_open = False
                return
            self.output.add(data)

    def next(self, seconds: float):
        """The child's next message (a dict), "timeout" after ``seconds``, or "died"."""
        deadline = time.monotonic() + seconds
        while True:
            if self.msg.poll(0):
                try:
                    message = json.loads(self.msg.recv_bytes())
                except (EOFError, OSError, ValueError):
                    message = None
                self.drain()  # all the child printed before it sent the message: it waits for the ack
                if not isinstance(message, dict):
                    return "died"
                try:
                    self.ack.send_bytes(b"ok")
                except OSError:
                    pass
                return message
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self.drain()
                return "timeout"
            ready = wait([self.msg, self.process.sentinel] + ([self.out] if self.out_open else []), remaining)
            if self.out in ready:
                self.drain()
            if self.process.sentinel in ready and not self.msg.poll(0):
                self.drain()
                return "died"

    def ended(self) -> str:
        self.process.join(1.0)
        return _how_it_ended(self.process.exitcode)

    def stop(self, grace: float = 0.0) -> None:
        """Wait up to ``grace`` seconds for the child to exit, then kill its process group."""
        p = self.process
        if grace > 0 and p.is_alive():
            wait([p.sentinel], grace)
        try:
            if os.getpgid(p.pid) == p.pid:
                os.killpg(p.pid, signal.SIGKILL)  # and whatever the student's code started
        except (ProcessLookupError, PermissionError, OSError):
            pass
        if p.is_alive():
            p.kill()
        p.join(10.0)
        for conn in (self.msg, self.ack, self.out):
            conn.close()


def _from_json(d: dict, output: str) -> Result:
    fields = {f.name for f in dataclasses.fields(Result)}
    d = {k: v for k, v in d.items() if k in fields}
    return Result(**{**d, "mistakes": tuple(d.get("mistakes", ())), "output": output})


def _failed(task, diagnosis: str, output: str = "", seconds: float | None = None) -> Result:
    return Result(task.chapter, task.name, "fail", diagnosis=diagnosis, output=output, seconds=seconds)


def grade_file(path: str | Path, tasks: list, timeout: float = DEFAULT_TIMEOUT) -> list[Result]:
    """The ``Result`` of each of ``tasks`` (functions of the file at ``path``, which exists),
    graded in child processes (see the module docstring)."""
    path = Path(path)
    by_name = {t.name: t for t in tasks}
    todo, results, first = [t.name for t in tasks], {}, True
    limit = f"{timeout:g} s"
    while todo:
        child = _Child(path, todo)
        grace = 0.0
        try:
            ready = child.next(STARTUP_LIMIT)
            if not isinstance(ready, dict) or ready.get("kind") != "ready":
                why = "did not start" if ready == "timeout" else f"failed to start ({child.ended()})"
                for name in todo:
                    results[name] = _failed(by_name[name], f"the grader's child process {why}")
                break
            loaded = child.next(timeout)
            if loaded == "timeout":
                why = f"importing it timed out after {limit}: does it loop forever (or wait) at import?"
            elif loaded == "died":
                why = f"{child.ended()} while importing it"
            elif loaded.get("kind") == "load":
                why = str(loaded.get("error"))
            else:
                why = None
            at_import = child.output.take()
            if why is not None:
                for i, name in enumerate(todo):
                    results[name] = _failed(by_name[name], f"{path.name} cannot be loaded: {why}",
                                            output=at_import if first and i == 0 else "")
                break
            prefix = f"(at import) {at_import}\n" if first and at_import else ""
            first, current, started = False, None, time.monotonic()
            while True:
                message = child.next(timeout)
                if message in ("timeout", "died"):
                    name = current or todo[0]
                    why = (f"timed out after {limit}: does it loop forever?" if message == "timeout"
                           else f"{child.ended()} while it was graded (a crash, a signal, no memory left?)")
                    results[name] = _failed(by_name[name], why, prefix + child.output.take(),
                                            time.monotonic() - started)
                    todo.remove(name)
                    break  # a fresh child grades the rest
                kind = message.get("kind")
                if kind == "start" and message.get("name") in todo:
                    current, started = message["name"], time.monotonic()
                    child.output.take()  # between two functions: the grader's own, nothing to show
                elif kind == "result" and isinstance(message.get("result"), dict):
                    r = _from_json(message["result"], prefix + child.output.take())
                    prefix, current = "", None
                    if r.name in todo:
                        results[r.name] = r
                        todo.remove(r.name)
                elif kind == "done":
                    grace = EXIT_GRACE
                    for name in todo:  # never the case: the child grades every name it is given
                        results[name] = _failed(by_name[name], "the grader's child process skipped it")
                    todo = []
                    break
        finally:
            child.stop(grace)
    return [results[t.name] for t in tasks]
