"""IEESGO: PSS/E's IEEE standard steam turbine-governor (reheat, three stages).

DYR record ``IBUS 'IEESGO' ID  T1 T2 T3 T4 T5 T6 K1 K2 K3 PMAX PMIN /``. Δω = OMEGA - 1.

    x1 = K1/(1 + s T1) · Δω                      (state x1)
    w  = (1 + s T2)/(1 + s T3) · x1              (state x2)
    g  = clip(P0 + DPREF - w, PMIN, PMAX)        (windup output clip of the controller)
    x4 = g/(1 + s T4),  x5 = K2/(1 + s T5) · x4,  x6 = K3/(1 + s T6) · x5
    PM = (1 - K2) x4 + (1 - K3) x5 + x6

States x1, x2 (controller), x4, x5, x6 (turbine stages), pu MBASE. In steady state
PM = x4 = g, so P0 (derived) = PM0 and DPREF adds one for one: within limits PM rises
by DPREF.

Limits: PMAX/PMIN clip the controller output before the steam-chest lag (a static,
windup limiter: no state is held), as in the PSS/E diagram, OpenIPSL PSSE.TG.IEESGO
(Limiter) and GridPACK ``ieesgo.cpp`` (static clip). A dispatch outside [PMIN, PMAX]
raises InitError.

Zero time constants: any of T1, T3, T4, T5, T6 = 0 makes its block a pass-through
(algebraic state); T3 = 0 with T2 != 0 is refused.

Parameter order checked against OpenIPSL (PSSE.TG.IEESGO: T_1..T_6, K_1..K_3, P_MAX,
P_MIN) and GridPACK's parser/model (T1..T6, K1, K2, K3, PMAX, PMIN). No shipped case uses
IEESGO; tests use representative data (OpenIPSL's defaults).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, Y, Family, Param
from pfscreen.models.blocks import band_zc, inside
from pfscreen.models.governors.common import improper_leadlag, inv_t, ll_ratio, negative, ordered, require_within, zero_tc

T1, T2, T3, T4, T5, T6, K1, K2, K3, PMAX, PMIN, P0 = range(12)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    for k in range(x.shape[1]):
        x1, x2, x4, x5, x6 = x[0, k], x[1, k], x[2, k], x[3, k], x[4, k]
        dw, dpref = u[0, k] - 1.0, u[1, k]
        k2, k3 = p[K2, k], p[K3, k]
        if flags & Y:
            y[0, k] = (1.0 - k2) * x4 + (1.0 - k3) * x5 + x6
            if jac:
                Yx[k, 0, 2] = 1.0 - k2
                Yx[k, 0, 3] = 1.0 - k3
                Yx[k, 0, 4] = 1.0
        if flags & F:
            r = ll_ratio(p[T2, k], p[T3, k])
            w = x2 + r * (x1 - x2)
            graw = p[P0, k] + dpref - w
            lo, hi = p[PMIN, k], p[PMAX, k]
            g = min(hi, max(lo, graw))
            ins = inside(graw, lo, hi)
            i1, i3, i4, i5, i6 = (inv_t(p[T1, k]), inv_t(p[T3, k]), inv_t(p[T4, k]), inv_t(p[T5, k]),
                                  inv_t(p[T6, k]))
            f[0, k] = (p[K1, k] * dw - x1) * i1
            f[1, k] = (x1 - x2) * i3
            f[2, k] = (g - x4) * i4
            f[3, k] = (k2 * x4 - x5) * i5
            f[4, k] = (k3 * x5 - x6) * i6
            zc[0, k] = band_zc(graw, lo, hi)
            if jac:
                Jx[k, 0, 0] = -i1
                Ju[k, 0, 0] = p[K1, k] * i1
                Jx[k, 1, 0], Jx[k, 1, 1] = i3, -i3
                Jx[k, 2, 0] = -ins * r * i4
                Jx[k, 2, 1] = -ins * (1.0 - r) * i4
                Jx[k, 2, 2] = -i4
                Ju[k, 2, 1] = ins * i4
                Jx[k, 3, 2], Jx[k, 3, 3] = k2 * i5, -i5
                Jx[k, 4, 3], Jx[k, 4, 4] = k3 * i6, -i6


def initialize(p, sig):
    pm0 = np.asarray(sig["PM"], float)
    require_within(pm0, p[PMIN], p[PMAX], "the dispatch", names="PMIN, PMAX")
    p[P0] = pm0
    z = np.zeros_like(pm0)
    return np.array([z, z.copy(), pm0.copy(), p[K2] * pm0, p[K3] * p[K2] * pm0]), {}


def algebraic(p):
    return zero_tc(p, [T1, T3, T4, T5, T6])


def check(p):
    return (ordered(p, PMIN, PMAX, ("PMIN", "PMAX"))
            + negative(p, {"T1": T1, "T2": T2, "T3": T3, "T4": T4, "T5": T5, "T6": T6})
            + improper_leadlag(p, T2, T3, ("T2", "T3")))


FAMILY = Family(
    name="IEESGO", role="governor",
    params=(Param("T1", "s", "controller lag", nonneg=True),
            Param("T2", "s", "controller lead compensation", nonneg=True),
            Param("T3", "s", "governor lag", nonneg=True),
            Param("T4", "s", "steam chest and inlet piping delay", nonneg=True),
            Param("T5", "s", "reheater delay", nonneg=True),
            Param("T6", "s", "crossover and LP delay", nonneg=True),
            Param("K1", "pu", "1/droop, pu power per pu speed"),
            Param("K2", "pu", "fraction of power after the reheater (IP + LP)"),
            Param("K3", "pu", "fraction of the reheated power from the LP stage"),
            Param("PMAX", "pu", "upper power limit (MBASE)"),
            Param("PMIN", "pu", "lower power limit (MBASE)")),
    states=("x1", "x2", "x4", "x5", "x6"), inputs=("OMEGA", "DPREF"), outputs=("PM",),
    derived=("P0",), n_zc=1, kinks=(0,), initialize=initialize, kernel=kernel, check=check, algebraic=algebraic,
    doc=__doc__, source="PSS/E Model Library (IEESGO); OpenIPSL PSSE.TG.IEESGO; GridPACK ieesgo")
