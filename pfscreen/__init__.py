"""pfscreen: transient-stability screening with power-flow-based adaptive governor controls.

The Python API mirrors the command line:

>>> from pfscreen import load_case, Simulator, Fault
>>> res = Simulator(load_case("ieee11")).run(Fault(bus=4, duration=0.10))
"""

__version__ = "0.1.0"

from .case import Case, load_case  # noqa: E402
from .errors import InputError, PowerFlowError  # noqa: E402
from .powerflow import solve_power_flow  # noqa: E402
from .simulation import Fault, SimulationResult, Simulator, simulate  # noqa: E402

__all__ = ["Case", "load_case", "InputError", "PowerFlowError", "solve_power_flow",
           "Fault", "SimulationResult", "Simulator", "simulate", "__version__"]
