"""STAB2A: PSS/E's power-sensitive stabilizing unit (ASEA/ABB), input electrical power.

DYR record ``IBUS 'STAB2A' ID  K2 T2 K3 T3 K4 K5 T5 HLIM /``. PE in pu on MBASE:

    a1 = -K2 · s T2/(1 + s T2) · PE
    a2 =  K2 · s T2/(1 + s T2) · a1
    a3 =  K2 · s T2/(1 + s T2) · a2
    b  =  K3/(1 + s T3) · a3 + K4 · a3
    VS =  clip(K5/(1 + s T5) · K5/(1 + s T5) · b, -HLIM, HLIM)          (windup clip)

States: three washouts, the K3 lag and the two output lags. T2 must be positive; T3 = 0 or
T5 = 0 make their lags pass-throughs. VS = 0 at t = 0 (every washout output vanishes).

Sources: OpenIPSL PSSE.PSS.STAB2A (block diagram and parameter order, adapted from the PSS/E
manual); the IEC 61970-302 PssSTAB2A class names the same eight parameters (K2, T2, K3, T3,
K4, K5, T5, HLIM). GridPACK's 2026 ``stab2a.cpp`` (KT, T, T1..T4, H1, H2, speed input)
describes a different model and was not followed. No shipped case uses STAB2A.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, Y, Family, Param
from pfscreen.models.blocks import band_zc
from pfscreen.models.governors.common import negative, positive

K2, T2, K3, T3, K4, K5, T5, HLIM = range(8)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    for k in range(x.shape[1]):
        pe = u[0, k]
        k2, k3, k4, k5 = p[K2, k], p[K3, k], p[K4, k], p[K5, k]
        it2 = 1.0 / p[T2, k]
        i3 = 1.0 / p[T3, k] if p[T3, k] > 0.0 else 1.0
        i5 = 1.0 / p[T5, k] if p[T5, k] > 0.0 else 1.0
        a1 = -k2 * (pe - x[0, k])
        a2 = k2 * (a1 - x[1, k])
        a3 = k2 * (a2 - x[2, k])
        b = x[3, k] + k4 * a3
        h = abs(p[HLIM, k])
        o2 = x[5, k]
        if flags & Y:
            y[0, k] = min(h, max(-h, o2))
            if jac:
                Yx[k, 0, 5] = 1.0 if -h < o2 < h else 0.0
        if flags & F:
            f[0, k] = (pe - x[0, k]) * it2
            f[1, k] = (a1 - x[1, k]) * it2
            f[2, k] = (a2 - x[2, k]) * it2
            f[3, k] = (k3 * a3 - x[3, k]) * i3
            f[4, k] = (k5 * b - x[4, k]) * i5
            f[5, k] = (k5 * x[4, k] - x[5, k]) * i5
            zc[0, k] = band_zc(o2, -h, h)
            if jac:
                # gradients of a1, a2, a3, b over (x0, x1, x2, x3, pe)
                ga1 = (k2, 0.0, 0.0, 0.0, -k2)
                ga2 = (k2 * ga1[0], -k2, 0.0, 0.0, k2 * ga1[4])
                ga3 = (k2 * ga2[0], k2 * ga2[1], -k2, 0.0, k2 * ga2[4])
                gb = (k4 * ga3[0], k4 * ga3[1], k4 * ga3[2], 1.0, k4 * ga3[4])
                Jx[k, 0, 0] = -it2
                Ju[k, 0, 0] = it2
                for j in range(4):
                    Jx[k, 1, j] = ga1[j] * it2
                    Jx[k, 2, j] = ga2[j] * it2
                    Jx[k, 3, j] = k3 * ga3[j] * i3
                    Jx[k, 4, j] = k5 * gb[j] * i5
                Jx[k, 1, 1] -= it2
                Jx[k, 2, 2] -= it2
                Jx[k, 3, 3] -= i3
                Ju[k, 1, 0] = ga1[4] * it2
                Ju[k, 2, 0] = ga2[4] * it2
                Ju[k, 3, 0] = k3 * ga3[4] * i3
                Ju[k, 4, 0] = k5 * gb[4] * i5
                Jx[k, 4, 4] = -i5
                Jx[k, 5, 4] = k5 * i5
                Jx[k, 5, 5] = -i5


def initialize(p, sig):
    n = p.shape[1]
    if "PE" in sig:
        pe = np.asarray(sig["PE"], float) * np.ones(n)
    else:
        pe = sig["VTR"] * sig["ITR"] + sig["VTI"] * sig["ITI"]
    z = np.zeros(n)
    return np.array([pe, z, z, z, z, z]), {}


def algebraic(p):
    z = np.zeros(p.shape[1], bool)
    return np.array([z, z, z, p[T3] == 0.0, p[T5] == 0.0, p[T5] == 0.0])


def check(p):
    return positive(p, {"T2": T2}, "must be positive (washout)") + negative(p, {"T3": T3, "T5": T5})


FAMILY = Family(
    name="STAB2A", role="stabilizer",
    params=(Param("K2", "pu", "washout gain (each of the three)"),
            Param("T2", "s", "washout time constant", positive=True),
            Param("K3", "pu", "low-pass branch gain"),
            Param("T3", "s", "low-pass branch time constant", nonneg=True),
            Param("K4", "pu", "proportional branch gain"),
            Param("K5", "pu", "output low-pass gain (each of the two)"),
            Param("T5", "s", "output low-pass time constant", nonneg=True),
            Param("HLIM", "pu", "output limit (symmetric)")),
    states=("wo1", "wo2", "wo3", "lag3", "out1", "out2"), inputs=("PE",), outputs=("VS",), n_zc=1, kinks=(0,),
    initialize=initialize, kernel=kernel, check=check, algebraic=algebraic, doc=__doc__,
    source="PSS/E Model Library (STAB2A); OpenIPSL PSSE.PSS.STAB2A; IEC 61970-302 PssSTAB2A")
