"""A workspace graded by a fresh interpreter of its own: its code never runs in the grader.

``grade_workspace(folder, files, timeout, seed, others)`` grades the functions of a workspace's
files (``files``: [(path, tasks)]):

- its files are copied into a temporary folder, beside a temporary home and temp folder; a
  child interpreter (``processes.start``: isolated, no site, its own session) is started there
  for this workspace alone and is sent the cases' arguments; it runs the functions
  (``child``) and sends back, for every case, only the value returned, by value (``wire``);
- every check and every diagnosis is made here, in the parent (``engine.grade_outcomes``), so
  nothing the student's code does to its own interpreter (replacing the grader's functions,
  say) can change a verdict;
- a function not done within ``timeout`` seconds is a FAIL "timed out after N s: does it loop
  forever?"; an import that does not end fails the file's functions the same way; either way
  the child is killed with its process group and a fresh child goes on with the rest;
- ``sys.exit``, ``os._exit``, ``KeyboardInterrupt``, any exception and a syntax error, at import
  or in a call, are reported against the file and line; a child that dies is reported with how;
- what the code prints (stdout and stderr) is kept per function, at most ``OUTPUT_LIMIT``
  characters; stdin is empty (``input()`` gets EOF);
- at the end the process group is killed again and the processes that escaped it are swept
  (``processes.sweep``); files created or changed outside the copy (``outside``) and what the
  child's audit hook saw are reported as the workspace's notes; the copy is removed.
"""
from __future__ import annotations

import io
import json
import os
import pickle
import queue
import secrets
import shutil
import signal
import tempfile
import threading
import time
from pathlib import Path

from . import processes
from .child import describe, exec_file
from .engine import Result, grade_outcomes
from .outside import Snapshot, changed
from .reference import Activation

DEFAULT_TIMEOUT = 20.0
"""Seconds a function's grading (or a file's import) may take before it is stopped."""
STARTUP_LIMIT = 60.0
"""Seconds a child process may take to start and read its cases."""
OUTPUT_LIMIT = 2000
"""Characters kept of what one function (or one import) prints."""
COPY_LIMIT = 20 * 2 ** 20
"""Bytes of a workspace copied for its grading (files past this are left out)."""
COPY_FILES = 2000
"""Files of a workspace copied for its grading (the rest are left out)."""

__all__ = ["DEFAULT_TIMEOUT", "OUTPUT_LIMIT", "Graded", "copy_files", "describe", "exec_file", "grade_workspace"]


LEFT = "left a process running after its grading (killed): "


class Graded(list):
    """The results of one workspace (a list of ``Result``) and its ``notes``: what its grading
    found outside the functions (processes left behind, files written outside its copy).
    ``orphans``: (when it started, note) of the processes found that may be another
    workspace's (``processes.sweep``); ``window``: when its grading ran, in the same clock."""

    notes: list

    def __init__(self, results=(), notes=(), orphans=(), window=(0.0, 0.0)):
        super().__init__(results)
        self.notes, self.orphans, self.window = list(notes), list(orphans), window


class _Output:
    """What the child printed, cut into segments at its markers (one before each message)."""

    def __init__(self, nonce: str):
        self.tag, self.pending = f"\x1e{nonce}:".encode(), b""
        self.kept, self.dropped = bytearray(), 0
        self.segments, self.cond, self.closed = {}, threading.Condition(), False

    def _add(self, data: bytes) -> None:
        room = max(OUTPUT_LIMIT - len(self.kept), 0)
        self.kept += data[:room]
        self.dropped += max(len(data) - room, 0)

    def _text(self) -> str:
        text = self.kept.decode("utf-8", errors="replace")
        if self.dropped:
            text += f"\n... ({self.dropped} bytes more)"
        self.kept, self.dropped = bytearray(), 0
        return text

    def feed(self, data: bytes) -> None:
        with self.cond:
            data, self.pending, room = self.pending + data, b"", len(self.tag) + 20
            while data:
                i = data.find(self.tag)
                j = data.find(b"\x1e", i + len(self.tag)) if i >= 0 else -1
                if i < 0:  # no marker; one may begin at the end
                    k = data.rfind(b"\x1e")
                    k = k if k >= 0 and len(data) - k <= room else len(data)
                    self._add(data[:k])
                    self.pending = data[k:]
                    break
                if j < 0 and len(data) - i <= room:  # a marker not complete yet
                    self._add(data[:i])
                    self.pending = data[i:]
                    break
                seq = data[i + len(self.tag):j] if j >= 0 else b""
                if not seq.isdigit():  # printed, not a marker
                    self._add(data[:i + len(self.tag)])
                    data = data[i + len(self.tag):]
                    continue
                self._add(data[:i])
                self.segments[int(seq)] = self._text()
                data = data[j + 1:]
            self.cond.notify_all()

    def close(self) -> None:
        with self.cond:
            self._add(self.pending)
            self.pending, self.closed = b"", True
            self.cond.notify_all()

    def segment(self, seq: int, wait: float = 2.0) -> str:
        """What was printed before marker ``seq`` (since the marker before it)."""
        with self.cond:
            self.cond.wait_for(lambda: seq in self.segments or self.closed, wait)
            return self.segments.pop(seq, "")

    def rest(self) -> str:
        with self.cond:
            self._add(self.pending)
            self.pending = b""
            return self._text()


def _read_messages(stream, q: queue.Queue) -> None:
    try:
        while True:
            head = stream.read(12)
            if len(head) < 12 or not head.isdigit():
                break
            data = stream.read(int(head))
            message = json.loads(data)
            q.put(message if isinstance(message, dict) else None)
    except (OSError, ValueError):
        pass
    q.put(None)
    stream.close()


def _read_output(stream, out: _Output) -> None:
    try:
        while True:
            data = stream.read1(65536)
            if not data:
                break
            out.feed(data)
    except (OSError, ValueError):
        pass
    out.close()
    stream.close()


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
    """One child interpreter running ``files`` ([(path in the copy, names)])."""

    def __init__(self, root: Path, files: list, payload: bytes, others: list[str], token: str):
        nonce = secrets.token_hex(8)
        self.process = processes.start(root / "workspace", root / "home", root / "tmp", token)
        self.output, self.messages = _Output(nonce), queue.Queue()
        head = {"nonce": nonce, "files": files, "copy": str(root / "workspace"), "others": others,
                "package": str(Path(processes.wdail_np.__file__).resolve().parent), "pickle_bytes": len(payload),
                "graders": os.path.join(os.path.realpath(tempfile.gettempdir()), "wdail-")}
        threading.Thread(target=_read_messages, args=(self.process.stdout, self.messages), daemon=True).start()
        threading.Thread(target=_read_output, args=(self.process.stderr, self.output), daemon=True).start()
        try:
            self.process.stdin.write(json.dumps(head).encode() + b"\n" + payload)
            self.process.stdin.close()
        except OSError:
            pass

    def next(self, seconds: float):
        """The child's next message (a dict), "timeout" after ``seconds``, or "died"."""
        try:
            message = self.messages.get(timeout=seconds)
        except queue.Empty:
            return "timeout"
        if message is None:
            return "died"
        message["printed"] = self.output.segment(message.get("seq", -1))
        return message

    def ended(self) -> str:
        try:
            self.process.wait(2.0)
        except Exception:  # still running: it is killed below
            pass
        return _how_it_ended(self.process.poll())

    def stop(self) -> None:
        """Kill the child's process group. Its pipes are closed by their readers at their end
        (closing one here would wait for a process that escaped the group and holds it)."""
        processes.kill(self.process)


def copy_files(folder: Path, into: Path) -> list[str]:
    """Copy the regular files of ``folder`` into ``into`` (links to folders not followed, at most
    ``COPY_FILES`` files and ``COPY_LIMIT`` bytes); notes on what was left out or followed."""
    notes, size, count = [], 0, 0
    into.mkdir(parents=True)
    for top, dirs, files in os.walk(folder, followlinks=False, onerror=lambda e: notes.append(
            f"{Path(e.filename).name if e.filename else '?'} cannot be read ({e.strerror})")):
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and d != "__pycache__")
        for name in sorted(f for f in files if not f.startswith(".")):
            p = Path(top) / name
            rel = p.relative_to(folder)
            try:
                if p.is_symlink():
                    notes.append(f"{rel} is a link to {p.resolve()}" + (": its text is graded" if p.suffix == ".py"
                                                                        and p.is_file() else ""))
                    if p.suffix != ".py":
                        continue
                if not p.is_file():
                    continue
                size, count = size + p.stat().st_size, count + 1
                if size > COPY_LIMIT or count > COPY_FILES:
                    notes.append(f"{rel} left out: the workspace holds more than {COPY_FILES} files or "
                                 f"{COPY_LIMIT // 2 ** 20} MB")
                    continue
                (into / rel).parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(p, into / rel)
            except (OSError, RuntimeError) as e:  # unreadable, a loop of links, gone meanwhile
                notes.append(f"{rel} cannot be copied ({getattr(e, 'strerror', None) or type(e).__name__})")
    return notes


_PAYLOADS: dict = {}


class _Pickler(pickle.Pickler):
    """Activations travel by name (the child takes the package's own, ``child._Unpickler``)."""

    def persistent_id(self, obj):
        return ("activation", obj.name) if isinstance(obj, Activation) else None


def _payload(tasks: list, seed) -> bytes:
    """The cases' arguments of ``tasks``, pickled for the child (once per run)."""
    key = (seed, tuple(t.name for t in tasks))
    if key not in _PAYLOADS:
        buffer = io.BytesIO()
        _Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(
            {t.name: [(c.args, c.kwargs, c.errstate) for c in t.prepare(seed)[0]] for t in tasks})
        _PAYLOADS[key] = buffer.getvalue()
    return _PAYLOADS[key]


def _failed(task, diagnosis: str, output: str = "", seconds: float | None = None) -> Result:
    return Result(task.chapter, task.name, "fail", diagnosis=diagnosis, output=output, seconds=seconds)


def _result(task, message: dict, seed, output: str) -> Result:
    if message.get("stopped"):
        return _failed(task, f"stopped the grading: {message['stopped']}", output, message.get("seconds"))
    if not message.get("defined"):
        return Result(task.chapter, task.name, "skipped", diagnosis=f"{message.get('file')} defines no function "
                      f"{task.name}", output=output)
    cases = task.prepare(seed)[0]
    sent = message.get("outcomes") if isinstance(message.get("outcomes"), list) else []
    calls = [task.received(s if isinstance(s, dict) else {}, c) for s, c in zip(sent, cases)]
    r = grade_outcomes(task, calls, seed)
    seconds = message.get("seconds")
    return Result(**{**r.__dict__, "output": output, "seconds": seconds if isinstance(seconds, float) else None})


def grade_workspace(folder, files: list, timeout: float = DEFAULT_TIMEOUT, seed=None, others=(),
                    watch: tuple = ((), ())) -> Graded:
    """The ``Result`` of each task of ``files`` ([(path of a workspace file, [tasks])]), graded in
    a fresh child of its own (see the module docstring). ``others``: the class's other
    workspaces (reading them is noted); ``watch``: (folders listed whole, folders listed at
    their top) whose changes during the grading are reported."""
    folder = Path(folder)
    tasks = [t for _, ts in files for t in ts]
    by_name = {t.name: t for t in tasks}
    payload = _payload(tasks, seed)
    root = Path(tempfile.mkdtemp(prefix="wdail-grade-"))
    token = secrets.token_hex(12)
    notes = copy_files(folder, root / "workspace")
    for d in ("home", "tmp"):
        (root / d).mkdir()
    before = Snapshot(*watch)
    todo = [(str(root / "workspace" / Path(p).name), [t.name for t in ts]) for p, ts in files]
    results, flags, limit, since = {}, {}, f"{timeout:g} s", None
    try:
        while todo:
            child = _Child(root, todo, payload, [str(o) for o in others], token)
            since = processes.started_at(child.process.pid) if since is None else since
            try:
                _run(child, todo, by_name, results, flags, timeout, limit, seed)
            finally:
                child.stop()
    finally:
        survivors = processes.sweep(token, str(root), float("inf") if since is None else since)
        notes += [f"{LEFT}{s}" for s, born in survivors if born is None]
        orphans = [(born, f"{LEFT}{s}, one that had cleared its environment and left its folder (graded alongside "
                          "others, it is noted on each workspace graded when it started)") for s, born in survivors
                   if born is not None]
        window = (float("inf") if since is None else since, processes.now())
        try:
            home = sorted(os.listdir(root / "home"))
        except OSError:
            home = ["(its home folder cannot be read)"]
        notes += [f"wrote into its home folder: {h}" for h in home[:5]]
        notes += [f"a file outside its copy was {c}" for c in changed(before, Snapshot(*watch))[:10]]
        shutil.rmtree(root, ignore_errors=True)
    out = []
    for t in tasks:
        r = results[t.name]
        out.append(Result(**{**r.__dict__, "flags": tuple(dict.fromkeys(r.flags + tuple(flags.get(t.name, ()))))}))
    graded = Graded(out, notes)
    graded.orphans, graded.window = orphans, window
    return graded


def _run(child: _Child, todo: list, by_name: dict, results: dict, flags: dict, timeout, limit, seed) -> None:
    """Read ``child``'s messages until it is done or stops; ``todo`` loses what is graded."""
    ready = child.next(STARTUP_LIMIT)
    if not isinstance(ready, dict) or ready.get("kind") != "ready":
        why = "did not start" if ready == "timeout" else f"failed to start ({child.ended()})"
        for _, names in todo:
            for name in names:
                results[name] = _failed(by_name[name], f"the grader's child process {why}")
        todo.clear()
        return
    while todo:
        path, names = todo[0]
        loaded = child.next(timeout)
        file = Path(path).name
        if isinstance(loaded, dict) and loaded.get("kind") == "loaded":
            why = None
        elif loaded == "timeout":
            why = f"importing it timed out after {limit}: does it loop forever (or wait) at import?"
        elif loaded == "died":
            why = f"{child.ended()} while importing it"
        else:
            why = str(loaded.get("error"))
        at_import = loaded.get("printed", "") if isinstance(loaded, dict) else child.output.rest()
        import_notes = loaded.get("notes", []) if isinstance(loaded, dict) else []
        if why is not None:
            for i, name in enumerate(names):
                results[name] = _failed(by_name[name], f"{file} cannot be loaded: {why}", at_import if i == 0 else "")
            flags.setdefault(names[0], []).extend(import_notes)
            todo.pop(0)
            if loaded in ("timeout", "died"):
                return  # a fresh child goes on with the next file
            continue
        prefix = f"(at import) {at_import}\n" if at_import else ""
        flags.setdefault(names[0], []).extend(import_notes)
        started = time.monotonic()
        while names:
            message = child.next(timeout)
            if message in ("timeout", "died"):
                name = names.pop(0)
                why = (f"timed out after {limit}: does it loop forever?" if message == "timeout"
                       else f"{child.ended()} while it was graded (a crash, a signal, no memory left?)")
                results[name] = _failed(by_name[name], why, prefix + child.output.rest(), time.monotonic() - started)
                if not names:
                    todo.pop(0)
                return
            kind = message.get("kind")
            if kind == "start":
                started = time.monotonic()
            elif kind == "result" and message.get("name") == names[0]:
                name = names.pop(0)
                message["file"] = file
                results[name] = _result(by_name[name], message, seed, prefix + message.get("printed", ""))
                flags.setdefault(name, []).extend(str(n) for n in message.get("notes", []))
                prefix = ""
        todo.pop(0)
