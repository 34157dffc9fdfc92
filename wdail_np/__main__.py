import os
import sys

# a standard stream closed by the shell (``>&-``, ``2>&-``, ``<&-``): Python sets it to None, so the
# first print (or the exit's flush) raised a traceback, and the next file opened would take its
# number: a child process would write its output into that file. The null device takes its place.
for _fd, _name, _flags in ((0, "stdin", os.O_RDONLY), (1, "stdout", os.O_WRONLY), (2, "stderr", os.O_WRONLY)):
    if getattr(sys, _name) is None:
        try:
            _null = os.open(os.devnull, _flags)
            if _null != _fd:
                os.dup2(_null, _fd)
                os.close(_null)
            setattr(sys, _name, open(_fd, "r" if _fd == 0 else "w", closefd=False))
        except OSError:
            setattr(sys, _name, open(os.devnull, "r" if _fd == 0 else "w"))

try:  # a current folder that was deleted: one line, before any library looks for its files there
    os.getcwd()
except OSError:
    sys.stderr.write("error: the current folder no longer exists (deleted or moved away): cd into a folder that "
                     "exists and run the command again\n")
    raise SystemExit(2)

_threads = os.environ.get("WDAIL_BLAS_THREADS")
if _threads is not None and not (_threads.strip().isdecimal() and 1 <= int(_threads) <= 1024):
    sys.stderr.write(f"error: WDAIL_BLAS_THREADS={_threads!r} must be a whole number from 1 to 1024 (the BLAS threads "
                     "of each process; default 1): set a number, or unset it\n")
    raise SystemExit(2)

for _stream in (sys.stdout, sys.stderr):  # a terminal that cannot show "±" or "≥" gets "\xb1", not a crash
    try:
        _stream.reconfigure(errors="backslashreplace")
    except (AttributeError, OSError, ValueError):  # not a text stream of io's, or one that cannot be reset
        pass

# Every figure of the command line is a file drawn with Agg: a MPLBACKEND meant for one's own sessions
# (a typo, a GUI backend not installed) stopped plot and report with matplotlib's line that names no
# variable, and an MPLCONFIGDIR that is no folder this user can write printed matplotlib's warning with
# its raw "[Errno 17] File exists". Neither changes what a command draws: Agg, and matplotlib's default
# folder for its cache.
os.environ["MPLBACKEND"] = "Agg"
_mpl_config = os.environ.get("MPLCONFIGDIR")
if _mpl_config is not None and not (os.path.isdir(_mpl_config) and os.access(_mpl_config, os.W_OK | os.X_OK)):
    del os.environ["MPLCONFIGDIR"]


def _not_about_the_cache_folder(record) -> bool:
    """matplotlib's warning that it keeps its cache in a temporary folder (HOME a file, a read-only home):
    two lines with a raw "[Errno 20]" about a cache the command line does not need; left out."""
    m = record.getMessage()
    return not (m.startswith("mkdir -p failed for path") or m.startswith("Matplotlib created a temporary cache"))


import logging  # noqa: E402

logging.getLogger("matplotlib").addFilter(_not_about_the_cache_folder)



class _MarkedStdout:
    """sys.stdout, whose write errors say they are its own (``OSError.wdail_stdout``): ``> /dev/full``
    or a full disk under a redirected stdout is then named as the output, not as "a file"."""

    def __init__(self, stream):
        self._stream = stream

    def _mark(self, call, *args):
        try:
            return call(*args)
        except OSError as e:
            e.wdail_stdout = True
            raise

    def write(self, text):
        return self._mark(self._stream.write, text)

    def flush(self):
        return self._mark(self._stream.flush)

    def __getattr__(self, name):
        return getattr(self._stream, name)


sys.stdout = _MarkedStdout(sys.stdout)

try:  # Ctrl-C while the libraries load (a second or two): one line, as Ctrl-C anywhere later
    from .cli import main  # noqa: E402
except KeyboardInterrupt:
    sys.stderr.write("error: interrupted\n")
    raise SystemExit(130) from None

code = main()
try:  # what is still buffered, flushed here: a reader gone (| head) is quiet, not "Exception ignored" at exit
    sys.stdout.flush()
except BrokenPipeError:
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    code = 141
except OSError as _e:  # the last output did not fit (> /dev/full): one line, and the exit's flush writes nowhere
    sys.stderr.write(f"error: the standard output cannot be written ({_e.strerror or _e}): send it where it can "
                     "be written (> FILE on a disk with space), or to the null device\n")
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    code = 2
raise SystemExit(code)
