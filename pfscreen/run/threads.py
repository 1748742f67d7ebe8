"""One BLAS thread per process.

pfscreen runs in parallel by processes (the pool's workers); a BLAS library that also
starts a thread per CPU in each of them only makes them fight for the same CPUs. On a
loaded machine an OpenBLAS thread pool waiting for its threads turns a small SVD
(the damping estimate's, 536 × 34) from 0.6 ms into 0.4-1 s. The command line sets
``OPENBLAS_NUM_THREADS`` (and the OpenMP/MKL equivalents) to 1 before numpy loads
unless the user set them; pool workers, which may run under a library caller that did
not, call :func:`single_blas_thread` at start. It finds the OpenBLAS copies loaded in
the process (numpy's and scipy's bundle their own) and sets their thread count, as
``threadpoolctl`` does, with ctypes only.
"""

from __future__ import annotations

import ctypes
import os

ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def set_env_single_thread() -> None:
    """Before numpy is imported: one BLAS/OpenMP thread unless the user chose."""
    for k in ENV:
        os.environ.setdefault(k, "1")


def _loaded_openblas() -> list[str]:
    try:
        with open("/proc/self/maps") as fh:
            paths = {line.split()[-1] for line in fh if "openblas" in line.lower() and "/" in line}
    except OSError:
        return []
    return sorted(p for p in paths if ".so" in p)


def single_blas_thread() -> int:
    """Set every loaded OpenBLAS to one thread; returns how many were set (0 where the
    libraries cannot be found, e.g. not Linux or another BLAS)."""
    n = 0
    for path in _loaded_openblas():
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for sym in ("openblas_set_num_threads", "openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                    "scipy_openblas_set_num_threads64_"):
            fn = getattr(lib, sym, None)
            if fn is not None:
                fn.argtypes = [ctypes.c_int]
                fn(1)
                n += 1
                break
    return n
