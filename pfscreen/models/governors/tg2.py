"""The paper's turbine governor (Eq. 1-3), with its line-flow feedback (Eq. 4) arriving
as the load-reference offset DPREF.

One state x (pu on MBASE). The input is the speed droop minus the reference offset:

    u     = (ω - 1)/R - DPREF                       (Eq. 4; DPREF = -Σ λ_j (P_j - P_j0))
    dx/dt = -(x + (1 - T1/T2) u) / T2               (Eq. 1)
    pm*   = x - (T1/T2) u + pm0                     (Eq. 3)
    PM    = min(pmax, max(pmin, pm*))               (Eq. 2: a windup output limit)

so PM - pm0 = -(1 + s T1)/(1 + s T2) · u: steady gain 1 (1/R on ω), high-frequency gain
T1/T2. pm0 is the initial dispatch; a dispatch outside [pmin, pmax] has no equilibrium
and is refused at initialization. Source: the paper (Power Flow-Based Adaptive Generator
Controls), Eq. 1-4; PSAT's turbine governor type II.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, Y, Family, InitError, Param, limit_fix
from pfscreen.models.blocks import band_zc

R, T1, T2, PMAX, PMIN, PM0 = range(6)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    for k in range(x.shape[1]):
        omega, dpref = u[0, k], u[1, k]
        r12 = p[T1, k] / p[T2, k]
        uu = (omega - 1.0) / p[R, k] - dpref
        pm_star = x[0, k] - r12 * uu + p[PM0, k]
        if flags & Y:
            lo, hi = p[PMIN, k], p[PMAX, k]
            free = 1.0 if lo < pm_star < hi else 0.0
            y[0, k] = min(hi, max(lo, pm_star))
            if jac:
                Yx[k, 0, 0] = free
                Yu[k, 0, 0] = -free * r12 / p[R, k]
                Yu[k, 0, 1] = free * r12
        if flags & F:
            c = (1.0 - r12) / p[T2, k]
            f[0, k] = -x[0, k] / p[T2, k] - c * uu
            zc[0, k] = band_zc(pm_star, p[PMIN, k], p[PMAX, k])
            if jac:
                Jx[k, 0, 0] = -1.0 / p[T2, k]
                Ju[k, 0, 0] = -c / p[R, k]
                Ju[k, 0, 1] = c


def initialize(p, sig):
    pm0 = sig["PM"]
    tol = 1e-9 * np.maximum(1.0, np.abs(pm0))          # a dispatch exactly at a limit is fine
    bad = np.flatnonzero((pm0 < p[PMIN] - tol) | (pm0 > p[PMAX] + tol))
    if len(bad):
        raise InitError([(int(k), f"the dispatch {pm0[k]:.4g} pu (MBASE) lies outside its governor limits "
                                   f"[{p[PMIN, k]:g}, {p[PMAX, k]:g}]: no equilibrium",
                          limit_fix(pm0[k], p[PMIN, k], p[PMAX, k], "pmin, pmax")) for k in bad])
    p[PM0] = pm0
    return np.zeros((1, len(pm0))), {}


def check(p):
    return [(k, "pmin", "pmin must be below pmax") for k in range(p.shape[1]) if not p[PMIN, k] < p[PMAX, k]]


FAMILY = Family(
    name="tg2", role="governor",
    params=(Param("R", "pu", "droop, pu speed per pu power (MBASE)", positive=True),
            Param("T1", "s", "transient gain (zero) time constant", nonneg=True),
            Param("T2", "s", "governor (pole) time constant", positive=True),
            Param("pmax", "pu", "maximum mechanical power (MBASE)"),
            Param("pmin", "pu", "minimum mechanical power (MBASE)", default=0.0)),
    states=("x",), inputs=("OMEGA", "DPREF"), outputs=("PM",), feedthrough=("OMEGA", "DPREF"),
    derived=("pm0",), n_zc=1, kinks=(0,), initialize=initialize, kernel=kernel, check=check,
    doc=__doc__, source="the paper, Eq. 1-4; PSAT turbine governor type II")
