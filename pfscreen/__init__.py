"""pfscreen: transient-stability screening with power-flow-based adaptive governor controls.

The Python API mirrors the command line:

>>> from pfscreen import load_case, Simulator, Fault
>>> res = Simulator(load_case("ieee11")).run(Fault(bus=4, duration=0.10))
"""

__version__ = "0.1.0"

import os as _os


def _sources_hash() -> str:
    import hashlib
    here = _os.path.dirname(_os.path.abspath(__file__))
    h = hashlib.sha1(__version__.encode())
    srcs = []
    for d, dirs, files in _os.walk(here):
        dirs[:] = [x for x in dirs if x != "__pycache__"]
        srcs += [_os.path.join(d, n) for n in files if n.endswith(".py")]
    for p in sorted(srcs):
        with open(p, "rb") as f:
            h.update(_os.path.relpath(p, here).encode() + f.read())
    return h.hexdigest()[:16]


_SOURCES = _sources_hash()


def source_digest() -> str:
    """A hash of the version and of every source file of this pfscreen: two processes
    with the same digest compute the same numbers (a Dask worker is checked for it)."""
    return _SOURCES


def _numba_cache_dir() -> str:
    """A cache directory for the compiled kernels, keyed by a hash of the package
    sources: numba checks only a function's own file, so a kernel calling into an edited
    module could otherwise run stale code. Beside the package where it is writable,
    else per user (compiling takes ~20 s, so every process must find the cache)."""
    here = _os.path.dirname(_os.path.abspath(__file__))
    base = _os.path.join(here, "__pycache__") if _os.access(here, _os.W_OK) else \
        _os.path.join(_os.path.expanduser("~"), ".cache", "pfscreen")
    return _os.path.join(base, f"numba-{_SOURCES}")


if "NUMBA_CACHE_DIR" not in _os.environ:
    _os.environ["NUMBA_CACHE_DIR"] = _numba_cache_dir()

from pfscreen.case import Case, load_case  # noqa: E402
from pfscreen.errors import InputError, PowerFlowError  # noqa: E402
from pfscreen.engine.system import System  # noqa: E402
from pfscreen.studies.simulate import Fault, SimulationResult, Simulator, simulate  # noqa: E402

from pfscreen.engine.powerflow import solve_power_flow  # noqa: E402

__all__ = ["Case", "load_case", "InputError", "PowerFlowError", "solve_power_flow", "System",
           "Fault", "SimulationResult", "Simulator", "simulate", "__version__"]
