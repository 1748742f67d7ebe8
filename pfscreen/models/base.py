"""The contract every device-model family fulfils.

A *family* is one model (GENROU, SEXS, TGOV1, ...) vectorized over all devices of that
model in a case. It lives in one module (``models/<role>s/<name>.py``) that defines a
``FAMILY = Family(...)`` descriptor: its parameters in DYR order, its states, the unit
signals it reads and writes, a numpy initializer, and one numba kernel. The engine
(``engine/system.py``) wires families together per generating unit through the unit
signals below and composes their partial derivatives into the system Jacobian; a new
model touches only its own module and the registry (``models/registry.py``).

Unit signals (one value per generating unit; per unit on the unit's MBASE unless said):

    VTR, VTI   terminal-bus voltage, real and imaginary parts, network frame (pu)   [engine]
    VT         |terminal voltage| (pu)                                               [engine]
    ITR, ITI   current injected into the network by the machine, network frame      [machine]
    OMEGA      rotor speed, pu of synchronous speed (1.0 at synchronism)             [machine]
    IFD        field current in the exciter's base (PSS/E's XADIFD), pu              [machine]
    PE, QE     electrical output at the terminals, P = Re(V·conj(I)), Q = Im(...)    [engine]
    EFD        field voltage (pu, the machine's field base)                          [exciter]
    PM         mechanical power (pu MBASE)                                           [governor]
    VS         stabilizer output, added at the exciter's summing point (pu)          [stabilizer]
    DVREF      offset of the exciter's voltage reference (0 at t = 0; events)        [engine]
    DPREF      offset of the governor's load reference, in steady-state mechanical
               power (pu MBASE): the paper's line-flow feedback plus events           [engine]

Without an exciter EFD stays at its initial value, without a governor PM does; without a
stabilizer VS = 0. Evaluation order within a unit: machine outputs, PE/QE, governor,
stabilizer, exciter, machine derivatives (a machine's outputs never depend on EFD or PM).

Kernel. One signature for every family (``KERNEL_SIG``)::

    kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu)

    flags  bit field: Y (compute outputs y), F (compute f and zc), JAC (with Y: Yx, Yu;
           with F: Jx, Ju), UPDATE (step start: re-decide discrete modes from x, u and
           clip states held at a limit; x may be written)
    p      (n_p, n)                   parameters in PARAMS order, then UNIT_PARAMS (values the
                                      engine supplies per device: ``omega_b`` rad/s, ``mbase``
                                      and ``sbase`` MVA, ``r_source``/``x_source`` the unit's
                                      ZSORCE pu on MBASE), then DERIVED (filled by initialize)
    x      (n_states, n)              states
    u      (n_inputs, n)              input signals in INPUTS order
    f      (n_states, n)  out         dx/dt; for a state flagged algebraic by
                                      ``algebraic`` the residual of its equation
    y      (n_outputs, n) out         output signals in OUTPUTS order
    zc     (n_zc, n)      out         switching functions: the integrator ends a step where
                                      one changes sign (a limit reached or released);
                                      those listed in ``Family.kinks`` (pointwise clips and
                                      selectors, no mode) are not located by default;
                                      those in ``Family.nonwindup`` (a state held at its
                                      limit: the state stays continuous) may be stepped
                                      over too (``Options.locate_limits``)
    mode   (n_modes, n)   in/out      discrete modes (limiter locks ...), written only
                                      under UPDATE
    Jx     (n, n_states, n_states)    ∂f/∂x      (zeroed by the engine before each call)
    Ju     (n, n_states, n_inputs)    ∂f/∂u
    Yx     (n, n_outputs, n_states)   ∂y/∂x
    Yu     (n, n_outputs, n_inputs)   ∂y/∂u      (only FEEDTHROUGH inputs may appear)

The engine passes these arrays as views without a reference count. Work arrays a kernel
allocates and hands to helpers once per device should be ``scratch.noref`` views too
(``models/scratch.py``): a counted array costs two atomic operations per helper call,
which cost GENROU's residual more than its arithmetic.

Initializer (numpy, once per case): ``initialize(p, sig) -> (x0, extra)`` where ``sig``
maps signal names to (n,) arrays of the operating point (for a machine: VTR, VTI,
ITR, ITI; for the others additionally the machine's outputs and the required value of
the family's own output: EFD for an exciter, PM for a governor). It fills the DERIVED
rows of ``p`` in place (e.g. the exciter's reference) and returns the states and, for a
machine, ``extra = {"EFD": ..., "PM": ..., "OMEGA": ..., "IFD": ...}``. It raises
``InitError`` naming the devices whose operating point is impossible (a limit violated
at t = 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numba import types

SIGNALS = ("VTR", "VTI", "VT", "ITR", "ITI", "OMEGA", "IFD", "PE", "QE", "EFD", "PM", "VS",
           "DVREF", "DPREF")
SIG = {name: i for i, name in enumerate(SIGNALS)}
N_SIGNALS = len(SIGNALS)

ROLES = ("machine", "exciter", "governor", "stabilizer")
ROLE_OUTPUT = {"exciter": ("EFD",), "governor": ("PM",), "stabilizer": ("VS",),
               "machine": ("ITR", "ITI", "OMEGA", "IFD")}

UNIT_PARAMS = ("omega_b", "mbase", "sbase", "r_source", "x_source")

# kernel flags
Y, F, JAC, UPDATE = 1, 2, 4, 8

_A2 = types.float64[:, ::1]
_A3 = types.float64[:, :, ::1]
KERNEL_SIG = types.void(types.int64, _A2, _A2, _A2, _A2, _A2, _A2, _A2, _A3, _A3, _A3, _A3)


class InitError(Exception):
    """Devices whose operating point cannot be initialized: ``problems`` is a list of
    (device index within the family, message) or (device, message, fix), where ``fix``
    maps parameter names to the values that would make the operating point feasible
    (a violated limit widened to the value the point needs). The engine applies fixes
    only when asked to (``init_limits="extend"``), and reports each one."""

    def __init__(self, problems: list[tuple]):
        self.problems = problems
        super().__init__("; ".join(p[1] for p in problems))


def limit_fix(value, lo, hi, names: str) -> dict:
    """The fix for a required ``value`` outside [lo, hi] whose bounds are the parameters
    named in ``names`` (e.g. "VRMIN, VRMAX" or "[VIMIN, VIMAX]"): the violated one set to
    the value. Empty when the names are not plain parameters (e.g. "VT·VRMAX")."""
    parts = [s.strip() for s in names.strip().strip("[]").split(",")]
    if len(parts) != 2 or not all(p.isascii() and p.isidentifier() for p in parts):
        return {}
    return {parts[1]: float(value)} if value > hi else ({parts[0]: float(value)} if value < lo else {})


@dataclass(frozen=True)
class Param:
    """One parameter, in the model's DYR order. ``unit`` as documented (``pu`` means
    per unit on the unit's MBASE unless the doc says otherwise)."""
    name: str
    unit: str
    doc: str
    default: float | None = None   # used when a YAML record leaves it out (None: required)
    positive: bool = False         # must be > 0
    nonneg: bool = False           # must be >= 0
    integer: bool = False          # a flag or code
    allow_inf: bool = False        # +inf is meaningful (an infinite bus's H)


@dataclass(frozen=True)
class Family:
    """The descriptor of one model (see the module doc)."""
    name: str
    role: str
    params: tuple[Param, ...]
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    initialize: Callable
    kernel: object                                  # numba dispatcher (compiled on first use)
    doc: str = ""
    derived: tuple[str, ...] = ()
    unit_params: tuple[str, ...] = ()               # see UNIT_PARAMS
    feedthrough: tuple[str, ...] = ()               # inputs the outputs depend on directly
    n_zc: int = 0
    kinks: tuple[int, ...] = ()                     # switching functions of pointwise clips/selectors
    nonwindup: tuple[int, ...] = ()                 # ... of non-windup limits (a state held at its limit)
    n_modes: int = 0
    check: Callable | None = None                   # (p) -> [(device, param, message)]
    algebraic: Callable | None = None               # (p) -> (n_states, n) bool
    angle_state: str | None = None                  # machines: the rotor angle (rad)
    source: str = ""                                # block-diagram source (PSS/E manual, OpenIPSL, ...)
    min_params: int | None = None                   # DYR records may omit trailing params

    def __post_init__(self):
        assert self.role in ROLES, self.role
        for s in self.inputs + self.outputs:
            assert s in SIG, f"{self.name}: unknown signal {s}"
        assert set(self.unit_params) <= set(UNIT_PARAMS), self.unit_params
        assert set(self.feedthrough) <= set(self.inputs)
        assert all(0 <= q < self.n_zc for q in self.kinks), self.kinks
        assert all(0 <= q < self.n_zc and q not in self.kinks for q in self.nonwindup), self.nonwindup

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def row(self, name: str) -> int:
        """Row of parameter, unit parameter or derived quantity ``name`` in ``p``."""
        names = self.param_names + self.unit_params + self.derived
        return names.index(name)

    def param_array(self, records: list[dict], unit: dict | None = None) -> np.ndarray:
        """The kernel's ``p`` (params, unit params, derived rows zero) from per-device dicts
        of parameter values and a dict of unit-parameter values (arrays or scalars)."""
        n = len(records)
        npar, nun = len(self.params), len(self.unit_params)
        p = np.zeros((npar + nun + len(self.derived), n))
        for j, par in enumerate(self.params):
            for k, r in enumerate(records):
                v = r.get(par.name, par.default)
                p[j, k] = np.nan if v is None else float(v)
        for j, name in enumerate(self.unit_params):
            p[npar + j] = np.broadcast_to(np.asarray((unit or {})[name], float), (n,))
        return p

    def validate(self, record: dict, unit: dict | None = None) -> list[tuple[str, str]]:
        """Problems of one device's parameters: (parameter, message). ``unit`` gives the
        device's unit parameters where known (e.g. ZSORCE); the others reach ``check``
        as NaN, which a check reads as "unknown" and skips."""
        out = []
        for par in self.params:
            v = record.get(par.name, par.default)
            if v is None:
                out.append((par.name, "missing"))
                continue
            v = float(v)
            if v != v or v == -np.inf or (v == np.inf and not par.allow_inf):
                out.append((par.name, f"must be finite, got {v}"))
            elif par.positive and not v > 0:
                out.append((par.name, f"must be positive, got {v:g}"))
            elif par.nonneg and v < 0:
                out.append((par.name, f"must not be negative, got {v:g}"))
            elif par.integer and v != int(v):
                out.append((par.name, f"must be an integer code, got {v:g}"))
        extra = set(record) - set(self.param_names)
        for k in sorted(extra):
            out.append((k, f"not a parameter of {self.name} (its parameters: {', '.join(self.param_names)})"))
        if not out and self.check is not None:
            p = self.param_array([record], {k: (unit or {}).get(k, np.nan) for k in self.unit_params})
            out += [(name, msg) for _, name, msg in self.check(p)]
        return out


@dataclass
class FamilyData:
    """The engine's per-case instance of a family: devices' parameters, state indices
    and work arrays (allocated once)."""
    family: Family
    units: np.ndarray              # (n,) unit index of each device
    p: np.ndarray
    x_index: np.ndarray            # (n_states, n) position of each state in z
    in_sig: np.ndarray             # (n_inputs,) signal index of each input
    out_sig: np.ndarray            # (n_outputs,) signal index of each output
    work: dict = field(default_factory=dict)
