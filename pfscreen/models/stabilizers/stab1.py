"""STAB1: PSS/E's speed-sensitive stabilizer (washout and two lead-lags on rotor speed).

DYR record ``IBUS 'STAB1' ID  K/T T T1/T3 T3 T2/T4 T4 HLIM /``: PSS/E gives each block by
its high-frequency gain and its denominator time constant. Δω = OMEGA - 1:

    w    = (K/T) · s T/(1 + s T) · Δω            = K s/(1 + s T) · Δω,   K = (K/T)·T
    l1   = (1 + s T1)/(1 + s T3) · w,            T1 = (T1/T3)·T3
    l2   = (1 + s T2)/(1 + s T4) · l1,           T2 = (T2/T4)·T4
    VS   = clip(l2, -HLIM, HLIM)                 (windup clip)

States: washout, two lead-lags. T must be positive; T3 = 0 (or T4 = 0) makes that lead-lag
a pass-through (its high-frequency gain ratio then plays no role: (1 + s r T3)/(1 + s T3)
tends to 1 as T3 -> 0). VS = 0 at t = 0.

Parameter order checked against GridPACK (``stab1.cpp``: J = K/T, J+1 = T, J+2 = T1/T3,
J+3 = T3, J+4 = T2/T4, J+5 = T4, J+6 = HLIM) and PowerWorld's STAB1 (K_T, T, T1_T3, T3,
T2_T4, T4, Hlim). No shipped case uses STAB1.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, Y, Family, Param
from pfscreen.models.blocks import band_zc
from pfscreen.models.governors.common import negative, positive

K_T, T, T1_T3, T3, T2_T4, T4, HLIM = range(7)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    for k in range(x.shape[1]):
        dw = u[0, k] - 1.0
        xw, x1, x2 = x[0, k], x[1, k], x[2, k]
        kt = p[K_T, k]
        w = kt * (dw - xw)
        r1 = p[T1_T3, k] if p[T3, k] > 0.0 else 0.0
        r2 = p[T2_T4, k] if p[T4, k] > 0.0 else 0.0
        i1 = 1.0 / p[T3, k] if p[T3, k] > 0.0 else 1.0
        i2 = 1.0 / p[T4, k] if p[T4, k] > 0.0 else 1.0
        l1 = x1 + r1 * (w - x1)
        l2 = x2 + r2 * (l1 - x2)
        h = abs(p[HLIM, k])
        ins = 1.0 if -h < l2 < h else 0.0
        # d(w), d(l1), d(l2) over (xw, x1, x2, omega)
        gw = (-kt, 0.0, 0.0, kt)
        g1 = (r1 * gw[0], 1.0 - r1, 0.0, r1 * gw[3])
        g2 = (r2 * g1[0], r2 * g1[1], 1.0 - r2, r2 * g1[3])
        if flags & Y:
            y[0, k] = min(h, max(-h, l2))
            if jac:
                for j in range(3):
                    Yx[k, 0, j] = ins * g2[j]
                Yu[k, 0, 0] = ins * g2[3]
        if flags & F:
            it = 1.0 / p[T, k]
            f[0, k] = (dw - xw) * it
            f[1, k] = (w - x1) * i1
            f[2, k] = (l1 - x2) * i2
            zc[0, k] = band_zc(l2, -h, h)
            if jac:
                Jx[k, 0, 0] = -it
                Ju[k, 0, 0] = it
                Jx[k, 1, 0] = gw[0] * i1
                Jx[k, 1, 1] = -i1
                Ju[k, 1, 0] = gw[3] * i1
                Jx[k, 2, 0] = g1[0] * i2
                Jx[k, 2, 1] = g1[1] * i2
                Jx[k, 2, 2] = -i2
                Ju[k, 2, 0] = g1[3] * i2


def initialize(p, sig):
    n = p.shape[1]
    dw = np.asarray(sig.get("OMEGA", 1.0), float) * np.ones(n) - 1.0
    return np.array([dw, np.zeros(n), np.zeros(n)]), {}


def algebraic(p):
    return np.array([np.zeros(p.shape[1], bool), p[T3] == 0.0, p[T4] == 0.0])


def check(p):
    return positive(p, {"T": T}, "must be positive (washout)") + negative(p, {"T3": T3, "T4": T4})


FAMILY = Family(
    name="STAB1", role="stabilizer",
    params=(Param("K_over_T", "pu", "washout high-frequency gain K/T"),
            Param("T", "s", "washout time constant", positive=True),
            Param("T1_over_T3", "pu", "first lead-lag high-frequency gain T1/T3"),
            Param("T3", "s", "first lead-lag denominator time constant", nonneg=True),
            Param("T2_over_T4", "pu", "second lead-lag high-frequency gain T2/T4"),
            Param("T4", "s", "second lead-lag denominator time constant", nonneg=True),
            Param("HLIM", "pu", "output limit (symmetric)")),
    states=("washout", "ll1", "ll2"), inputs=("OMEGA",), outputs=("VS",), feedthrough=("OMEGA",), n_zc=1, kinks=(0,),
    initialize=initialize, kernel=kernel, check=check, algebraic=algebraic, doc=__doc__,
    source="PSS/E Model Library (STAB1); GridPACK stab1.cpp; PowerWorld STAB1")
