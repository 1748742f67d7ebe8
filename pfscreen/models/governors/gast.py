"""GAST: PSS/E's gas turbine-governor (Rowen's simplified model).

DYR record ``IBUS 'GAST' ID  R T1 T2 T3 AT KT VMAX VMIN Dturb /``. States x1 (fuel
valve, pu MBASE), x2 (fuel flow / turbine power), x3 (exhaust temperature measurement);
Δω = OMEGA - 1:

    a      = Pref + DPREF - Δω/R                    speed governor demand
    b      = AT + KT (AT - x3)                      exhaust-temperature (load) limit
    dx1/dt = (min(a, b) - x1) / T1                  x1 in [VMIN, VMAX]  (non-windup)
    dx2/dt = (x1 - x2) / T2
    dx3/dt = (x2 - x3) / T3
    PM     = x2 - Dturb·Δω

Limits: the low-value select min(a, b) (a switch located by the sign of a - b) and the
non-windup valve limits VMAX/VMIN on the T1 lag (PSS/E diagram; OpenIPSL LV_GATE +
SimpleLagLim; PowerSimulationsDynamics ``low_pass_nonwindup``).

Reference. Pref = PM0 (derived) at OMEGA = 1; DPREF adds to it one for one, so within
limits PM rises by DPREF. The dispatch must satisfy VMIN <= PM0 <= VMAX and PM0 <= AT
(else the temperature limit would be in control at t = 0 with no equilibrium):
InitError otherwise.

Zero time constants: T1, T2 or T3 = 0 make their lags pass-throughs (algebraic states;
with T1 = 0 the valve is clip(min(a, b), VMIN, VMAX)).

Parameter order checked against PowerSystems.jl's PSS/E mapping (GasTG: R, T1, T2, T3,
AT, Kt, (VMIN, VMAX) = (8, 7), D_turb), OpenIPSL PSSE.TG.GAST and the WECC 240 records.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, Y, Family, Param
from pfscreen.models.governors.common import inv_t, limited_lag, negative, ordered, require_within, zero_tc

R, T1, T2, T3, AT, KT, VMAX, VMIN, DTURB, PREF = range(10)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    for k in range(x.shape[1]):
        dw, dpref = u[0, k] - 1.0, u[1, k]
        a = p[PREF, k] + dpref - dw / p[R, k]
        b = p[AT, k] + p[KT, k] * (p[AT, k] - x[2, k])
        sel_a = a <= b
        f0, z0, dv, dx = limited_lag(flags, x, k, 0, a if sel_a else b, p[T1, k], p[VMIN, k], p[VMAX, k], mode, 0)
        x1, x2, x3 = x[0, k], x[1, k], x[2, k]
        if flags & Y:
            y[0, k] = x2 - p[DTURB, k] * dw
            if jac:
                Yx[k, 0, 1] = 1.0
                Yu[k, 0, 0] = -p[DTURB, k]
        if flags & F:
            i2, i3 = inv_t(p[T2, k]), inv_t(p[T3, k])
            f[0, k] = f0
            f[1, k] = (x1 - x2) * i2
            f[2, k] = (x2 - x3) * i3
            zc[0, k] = z0
            zc[1, k] = a - b
            if jac:
                # the low-value gate passes a (speed governor) or b (temperature limit)
                if sel_a:
                    Ju[k, 0, 0] = -dv / p[R, k]
                    Ju[k, 0, 1] = dv
                else:
                    Jx[k, 0, 2] = -dv * p[KT, k]
                Jx[k, 0, 0] = dx
                Jx[k, 1, 0], Jx[k, 1, 1] = i2, -i2
                Jx[k, 2, 1], Jx[k, 2, 2] = i3, -i3


def initialize(p, sig):
    pm0 = np.asarray(sig["PM"], float)
    require_within(pm0, p[VMIN], p[VMAX], "the fuel valve position the dispatch needs", names="VMIN, VMAX")
    require_within(pm0, -np.inf, p[AT], "the dispatch (exhaust-temperature load limit AT)")
    p[PREF] = pm0
    return np.array([pm0.copy(), pm0.copy(), pm0.copy()]), {}


def algebraic(p):
    return zero_tc(p, [T1, T2, T3])


def check(p):
    out = ordered(p, VMIN, VMAX, ("VMIN", "VMAX")) + negative(p, {"T1": T1, "T2": T2, "T3": T3})
    bad = p[KT] <= -1.0
    out += [(int(k), "KT", f"KT = {p[KT, k]:g}: the temperature limit loop needs KT > -1") for k in np.flatnonzero(bad)]
    return out


FAMILY = Family(
    name="GAST", role="governor",
    params=(Param("R", "pu", "speed droop, pu speed per pu power (MBASE)", positive=True),
            Param("T1", "s", "fuel valve time constant", nonneg=True),
            Param("T2", "s", "fuel flow (turbine) time constant", nonneg=True),
            Param("T3", "s", "exhaust-temperature (load limit) time constant", nonneg=True),
            Param("AT", "pu", "ambient temperature load limit (MBASE)"),
            Param("KT", "pu", "temperature limiter feedback gain"),
            Param("VMAX", "pu", "maximum fuel valve opening (MBASE)"),
            Param("VMIN", "pu", "minimum fuel valve opening (MBASE)"),
            Param("Dturb", "pu", "turbine damping (MBASE)", default=0.0)),
    states=("valve", "flow", "exhaust"), inputs=("OMEGA", "DPREF"), outputs=("PM",), feedthrough=("OMEGA",),
    derived=("pref",), n_zc=2, nonwindup=(0,),
    n_modes=1, initialize=initialize, kernel=kernel, check=check, algebraic=algebraic,
    doc=__doc__, source="PSS/E Model Library (GAST); OpenIPSL PSSE.TG.GAST; PowerSimulationsDynamics GasTG")
