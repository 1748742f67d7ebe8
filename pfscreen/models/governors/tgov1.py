"""TGOV1: PSS/E's steam turbine-governor (reheat approximated by one lead-lag).

DYR record ``IBUS 'TGOV1' ID  R T1 VMAX VMIN T2 T3 Dt /``. States x1 (valve position,
pu MBASE) and x2 (reheater lead-lag state); Δω = OMEGA - 1:

    u      = (Pref + R·DPREF - Δω) / R
    dx1/dt = (u - x1) / T1                x1 in [VMIN, VMAX]   (non-windup)
    dx2/dt = (x1 - x2) / T3
    PM     = x2 + (T2/T3)(x1 - x2) - Dt·Δω

Limits: VMAX/VMIN bound the T1 lag itself (non-windup: x1 is held at the limit while its
derivative points outward), as drawn in the PSS/E Model Library and implemented by
OpenIPSL (``SimpleLagLim``) and PowerSimulationsDynamics (``low_pass_nonwindup``).

Reference. Pref (derived, speed units like PSS/E's) is set at initialization so that
x1 = x2 = PM0: Pref = R·PM0. DPREF (the load-reference offset in steady-state
mechanical power, pu MBASE) enters as Pref_eff = Pref + R·DPREF, so at constant speed
and within limits PM rises by exactly DPREF.

Zero time constants: T1 = 0 makes the valve algebraic (x1 = clip(u, VMIN, VMAX)); T3 = 0
(with T2 = 0) makes the lead-lag a pass-through; T3 = 0 with T2 != 0 is refused. A
dispatch PM0 outside [VMIN, VMAX] raises InitError.

Parameter order checked against OpenIPSL (``Electrical/Controls/PSSE/TG/TGOV1.mo``),
PowerSystems.jl's PSS/E mapping (``SteamTurbineGov1: R, T1, (VMIN, VMAX) = (4, 3), T2,
T3, Dt``) and the shipped records (ieee14, kundur, WECC 240, the PSS/E TGOV1 reference).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, Y, Family, Param
from pfscreen.models.governors.common import (improper_leadlag, inv_t, limited_lag, ll_ratio, negative, ordered,
                                              require_within, zero_tc)

R, T1, VMAX, VMIN, T2, T3, DT, PREF = range(8)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    for k in range(x.shape[1]):
        dw, dpref = u[0, k] - 1.0, u[1, k]
        uu = (p[PREF, k] - dw) / p[R, k] + dpref
        f0, z0, dv, dx = limited_lag(flags, x, k, 0, uu, p[T1, k], p[VMIN, k], p[VMAX, k], mode, 0)
        x1, x2 = x[0, k], x[1, k]
        r = ll_ratio(p[T2, k], p[T3, k])
        if flags & Y:
            y[0, k] = x2 + r * (x1 - x2) - p[DT, k] * dw
            if jac:
                Yx[k, 0, 0] = r
                Yx[k, 0, 1] = 1.0 - r
                Yu[k, 0, 0] = -p[DT, k]
        if flags & F:
            i3 = inv_t(p[T3, k])
            f[0, k] = f0
            zc[0, k] = z0
            f[1, k] = (x1 - x2) * i3
            if jac:
                Jx[k, 0, 0] = dx
                Ju[k, 0, 0] = -dv / p[R, k]
                Ju[k, 0, 1] = dv
                Jx[k, 1, 0] = i3
                Jx[k, 1, 1] = -i3


def initialize(p, sig):
    pm0 = np.asarray(sig["PM"], float)
    require_within(pm0, p[VMIN], p[VMAX], "the valve position the dispatch needs", names="VMIN, VMAX")
    p[PREF] = p[R] * pm0
    return np.array([pm0.copy(), pm0.copy()]), {}


def algebraic(p):
    return zero_tc(p, [T1, T3])


def check(p):
    return (ordered(p, VMIN, VMAX, ("VMIN", "VMAX")) + negative(p, {"T1": T1, "T2": T2, "T3": T3})
            + improper_leadlag(p, T2, T3, ("T2", "T3")))


FAMILY = Family(
    name="TGOV1", role="governor",
    params=(Param("R", "pu", "permanent droop, pu speed per pu power (MBASE)", positive=True),
            Param("T1", "s", "valve (governor) time constant", nonneg=True),
            Param("VMAX", "pu", "maximum valve position (MBASE)"),
            Param("VMIN", "pu", "minimum valve position (MBASE)"),
            Param("T2", "s", "reheater lead (numerator) time constant", nonneg=True),
            Param("T3", "s", "reheater lag (denominator) time constant", nonneg=True),
            Param("Dt", "pu", "turbine damping coefficient (MBASE)", default=0.0)),
    states=("valve", "reheat"), inputs=("OMEGA", "DPREF"), outputs=("PM",), feedthrough=("OMEGA",),
    derived=("pref",), n_zc=1, nonwindup=(0,), n_modes=1, initialize=initialize, kernel=kernel, check=check,
    algebraic=algebraic, doc=__doc__,
    source="PSS/E Model Library (TGOV1); OpenIPSL PSSE.TG.TGOV1; PowerSimulationsDynamics SteamTurbineGov1")
