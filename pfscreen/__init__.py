"""pfscreen: transient-stability screening with power-flow-based adaptive governor controls.

The Python API mirrors the command line:

>>> from pfscreen import load_case, Simulator, Fault
>>> res = Simulator(load_case("ieee11")).run(Fault(bus=4, duration=0.10))
"""

__version__ = "0.1.0"

import os as _os

# numba caches the compiled kernels beside the sources; where the installed package is
# read-only, use a per-user cache instead of compiling (~20 s) in every process.
if "NUMBA_CACHE_DIR" not in _os.environ and not _os.access(_os.path.dirname(__file__), _os.W_OK):
    _os.environ["NUMBA_CACHE_DIR"] = _os.path.join(_os.path.expanduser("~"), ".cache", "pfscreen", "numba")

from .case import Case, load_case  # noqa: E402
from .errors import InputError, PowerFlowError  # noqa: E402
from .powerflow import solve_power_flow  # noqa: E402
from .simulation import Fault, SimulationResult, Simulator, simulate  # noqa: E402

__all__ = ["Case", "load_case", "InputError", "PowerFlowError", "solve_power_flow",
           "Fault", "SimulationResult", "Simulator", "simulate", "__version__"]
