"""A command run as a child process whose stdout lines a test reads as they come, and a snapshot of
files to prove the child touched nothing it should not have.

Shared by the tests that stop a training part-way (``tests/test_hostile.py``,
``tests/experiments/test_reliability.py``); ``pyproject.toml`` puts ``tests/`` on the import path.
"""
import os
import queue
import signal
import subprocess
import threading
import time
from pathlib import Path


def sigint_default():
    """In a child: SIGINT back to its default, as in a terminal. A suite started in the background of a
    script inherits SIGINT ignored, and the training loop rightly keeps ignoring an ignored signal."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def pump(stream, lines: queue.Queue) -> None:
    """Each line of ``stream`` onto ``lines``, then None; a pipe the test has closed ends it too."""
    try:
        for ln in stream:
            lines.put(ln)
    except ValueError:  # I/O operation on closed file: the test read the rest with communicate()
        pass
    lines.put(None)


def start_reading(argv, *, env, cwd):
    """``argv`` as a child (SIGINT as in a terminal); returns the process and the queue its stdout
    lines arrive on, None after the last."""
    p = subprocess.Popen(list(argv), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=cwd,
                         preexec_fn=sigint_default)
    lines = queue.Queue()
    threading.Thread(target=pump, args=(p.stdout, lines), daemon=True).start()
    return p, lines


def wait_for_line(p, lines, prefix, timeout=120):
    """The lines ``p`` printed up to the first that starts with ``prefix``; fails, with what it saw
    and the child's stderr, if ``p`` ends first or ``timeout`` seconds pass."""
    seen, t_end = [], time.time() + timeout
    while True:
        try:
            ln = lines.get(timeout=max(t_end - time.time(), 0.1))
        except queue.Empty:
            raise AssertionError(f"no line {prefix!r} within {timeout} s; saw {seen}") from None
        if ln is None:
            raise AssertionError(f"process ended (exit {p.wait()}) before printing {prefix!r}; it printed {seen}; "
                                 f"stderr {p.stderr.read()!r}")
        seen.append(ln)
        if ln.startswith(prefix):
            return seen


def snapshot(path):
    """Bytes and mtime of every file under ``path`` (or of the file ``path``); a fifo by its mtime only."""
    path = Path(path)
    if path.is_file():
        return {".": (path.read_bytes(), path.stat().st_mtime_ns)}
    out = {}
    for root, _, files in os.walk(path):
        for f in files:
            p = Path(root, f)
            key = str(p.relative_to(path))
            out[key] = ("fifo" if p.is_fifo() else p.read_bytes(), p.stat().st_mtime_ns)
    return out
