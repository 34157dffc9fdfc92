"""wdail_np: WDAIL (Zhang et al., DDCLS 2020), GAIL and BC in numpy, every gradient by hand."""
import os as _os
import sys as _sys

__version__ = "0.1.0"

# ``python -m wdail_np`` puts the current folder first on the path, so that a file there named
# like a module (a student's numpy.py, in the workspace being graded) would be imported in place
# of it. While ``-m`` locates the package sys.argv is ["-m"]: then the current folder is taken
# off the path, unless the package is found there (a source checkout run from its root).
if _sys.argv[:1] == ["-m"]:
    _root = _os.path.dirname(_os.path.dirname(_os.path.abspath(__file__)))
    _cwd = _os.getcwd()
    _sys.path[:] = [p for p in _sys.path if _os.path.abspath(p or ".") != _cwd or _cwd == _root]

# Our matrices are small (batch <= 2048, width <= 256). A multi-threaded BLAS that has to share
# two cores with the simulator (or another run) stalls: we measured a PPO update 16x slower with
# OpenBLAS's 2 threads than with 1 on a loaded 2-core machine. So wdail_np uses one BLAS thread,
# unless WDAIL_BLAS_THREADS says otherwise. The environment variables work only before numpy's
# first import; threadpoolctl also fixes a numpy that is already loaded (e.g. in a notebook).
# A value that is not a whole number from 1 to 1024 is left alone here (the command line refuses it in one
# line, __main__), so that importing the package never fails on it.
_threads = _os.environ.get("WDAIL_BLAS_THREADS", "1").strip()
if _threads.isdecimal() and 1 <= int(_threads) <= 1024:  # more overflows threadpoolctl's C int
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        _os.environ.setdefault(_var, _threads)
    try:
        _os.getcwd()  # threadpoolctl's search for the BLAS fails in a deleted current folder
        import numpy as _np  # noqa: F401  (threadpoolctl only sees loaded libraries)
        from threadpoolctl import threadpool_limits as _limits

        _limits(limits=int(_threads), user_api="blas")
    except ImportError:  # threadpoolctl is optional; the environment variables above still apply
        pass
    except OSError:  # the deleted current folder (__main__ says so in one line): the variables still apply
        pass
    except KeyboardInterrupt:  # Ctrl-C while numpy loads: the command line's one line, a library's traceback
        import sys as _sys

        if _sys.argv[:1] != ["-m"]:  # "-m" while ``python -m wdail_np`` imports the package
            raise
        _sys.stderr.write("error: interrupted\n")
        raise SystemExit(130) from None
