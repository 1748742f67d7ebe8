"""SEXS: simplified excitation system, PSS/E's model.

DYR record (PSS/E order): ``TA/TB TB K TE EMIN EMAX`` (the first value is the RATIO
TA/TB, not TA). States xll (lead-lag), efd (= EFD), pu on the machine's field base:

    err        = VREF + DVREF + VS - VT                (no transducer lag)
    w          = (1 + s TA)/(1 + s TB) err,  TA = (TA/TB)·TB     (TB = 0: w = err)
    TE defd/dt = K w - efd,   efd in [EMIN, EMAX], NON-WINDUP     (TE = 0: efd = clip(K w))
    EFD        = efd

VS enters at the summing point with the reference; DVREF offsets VREF (computed at
initialization so that all derivatives vanish). The EMIN/EMAX limit acts on the TE lag
itself and is non-windup (PSS/E's diagram draws the limits on the K/(1 + sTE) block;
OpenIPSL's verified PSSE.ES.SEXS uses a limited lag, PowerSimulationsDynamics.jl's SEXS
holds the state at the limit). Parameter order from PowerSystems.jl's PSS/E dynamic
mapping (SEXS: TA/TB, TB, K, TE, (EMIN, EMAX)), OpenIPSL's PSSE.ES.SEXS and the PSS/E
reference case ThreeBus_SEXS.dyr (0.4 5.0 20.0 1.0 -50 50).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import Family, InitError, Param
from pfscreen.models.exciters._dc_common import limit_problems, st_sexs_device

TA_TB, TB, K, TE, EMIN, EMAX, VREF = range(7)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    for k in range(x.shape[1]):
        st_sexs_device(flags, k, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu,
                       p[TA_TB, k], p[TB, k], p[K, k], p[TE, k], p[EMIN, k], p[EMAX, k], p[VREF, k],
                       False, 0.0, 0.0)


def sexs_states(p, sig, e0):
    """(x0, vref) of SEXS/SCRX from the required limited-lag output e0."""
    vt = np.asarray(sig["VT"], float)
    vs0 = np.broadcast_to(np.asarray(sig.get("VS", 0.0), float), vt.shape)
    problems = limit_problems(e0, p[EMIN], p[EMAX], "an exciter output E0", "[EMIN, EMAX]")
    if problems:
        raise InitError(problems)
    w0 = e0 / p[K]
    p[VREF] = w0 + vt - vs0
    return np.array([w0, e0.copy()])


def initialize(p, sig):
    return sexs_states(p, sig, np.asarray(sig["EFD"], float)), {}


def check(p):
    out = [(k, "EMIN", f"EMIN = {p[EMIN, k]:g} must be below EMAX = {p[EMAX, k]:g}")
           for k in range(p.shape[1]) if not p[EMIN, k] < p[EMAX, k]]
    out += [(k, "K", "K must not be 0") for k in range(p.shape[1]) if p[K, k] == 0.0]
    return out


def algebraic(p):
    return np.array([p[TB] == 0, p[TE] == 0])


FAMILY = Family(
    name="SEXS", role="exciter",
    params=(Param("TA_TB", "-", "ratio TA/TB of the lead-lag", nonneg=True),
            Param("TB", "s", "lead-lag denominator time constant (0: lead-lag bypassed)", nonneg=True),
            Param("K", "pu", "gain"),
            Param("TE", "s", "exciter time constant (0: algebraic)", nonneg=True),
            Param("EMIN", "pu", "minimum exciter output"),
            Param("EMAX", "pu", "maximum exciter output")),
    states=("xll", "efd"), inputs=("VT", "VS", "DVREF"), outputs=("EFD",), derived=("vref",),
    n_zc=2, nonwindup=(0,), n_modes=1, initialize=initialize, kernel=kernel, check=check, algebraic=algebraic,
    doc=__doc__, source="PSS/E Model Library SEXS (via OpenIPSL PSSE.ES.SEXS, PowerSystems.jl DYR mapping)")
