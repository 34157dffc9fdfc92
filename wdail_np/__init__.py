"""wdail_np: WDAIL (Zhang et al., DDCLS 2020), GAIL and BC in numpy, every gradient by hand."""
import os as _os

__version__ = "0.1.0"

# Our matrices are small (batch <= 2048, width <= 256). A multi-threaded BLAS that has to share
# two cores with the simulator (or another run) stalls: we measured a PPO update 16x slower with
# OpenBLAS's 2 threads than with 1 on a loaded 2-core machine. So wdail_np uses one BLAS thread,
# unless WDAIL_BLAS_THREADS says otherwise. The environment variables work only before numpy's
# first import; threadpoolctl also fixes a numpy that is already loaded (e.g. in a notebook).
_threads = _os.environ.get("WDAIL_BLAS_THREADS", "1")
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, _threads)
try:
    _os.getcwd()
    import numpy as _np  # noqa: F401  (threadpoolctl only sees loaded libraries)
    from threadpoolctl import threadpool_limits as _limits

    _limits(limits=int(_threads), user_api="blas")
except ImportError:  # threadpoolctl is optional; the environment variables above still apply
    pass
except OSError:  # a deleted current folder, where threadpoolctl's search fails: the variables still apply
    pass
