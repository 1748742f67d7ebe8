"""IEEEST: PSS/E's IEEE (1981) stabilizer with a fourth-order filter.

DYR record ``IBUS 'IEEEST' ID  ICS IB  A1 A2 A3 A4 A5 A6 T1 T2 T3 T4 T5 T6 KS LSMAX LSMIN
VCU VCL /`` (the two integer codes ICS, IB come first). ICS selects the input signal
(see ``stabilizers/common.py``: 1 speed, 2 bus frequency, 3 PE, 4 PM - PE, 5 VT,
6 dVT/dt); IB is a remote bus (0: the unit's terminal; others not supported yet).

    y    = (1 + A5 s + A6 s²) / ((1 + A1 s + A2 s²)(1 + A3 s + A4 s²)) · input
    VSS  = clip(KS · s T5/(1 + s T6) · (1 + s T1)/(1 + s T2) · (1 + s T3)/(1 + s T4) · y,
                LSMIN, LSMAX)                                             (windup clip)
    VS   = VSS while VCL < VT < VCU, else 0 (VCU = 0 / VCL = 0: that side not used)

States: the filter in controllable canonical form (f1..f4: f1 = input/D(s) and its
derivatives; n = degree of D; the unused ones algebraic at 0), the two lead-lags, the
washout, and the input measurement state z (bus frequency / voltage derivative; else 0).
The filter's numerator may not exceed the denominator's degree (``check``).

Zero time constants (common in real data): A1..A6 = 0 make the filter a pass-through; T2 = 0
(or T4 = 0) with T1 = 0 (T3 = 0) a pass-through; T5 = 0 follows PSS/E's convention "sT5 = 1"
(the washout becomes the lag KS/(1 + s T6)). T6 must be positive.

At t = 0 every block is in steady state; the output is 0 for the speed, frequency and
derivative inputs and KS·input·(washout DC gain, 0 unless T5 = 0) otherwise.

Parameter order checked against PowerSystems.jl's PSS/E mapping (IEEEST: input_code,
remote bus, A1..A6, T1..T6, Ks, (LSMIN, LSMAX) = (17, 16), Vcu, Vcl), OpenIPSL
PSSE.PSS.IEEEST and the records in ieee14, ACTIVSg2000 and the PSS/E IEEEST reference.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import JAC, Family, Param
from pfscreen.models.blocks import vcopy, vdiv, vneg, vscale
from pfscreen.models.governors.common import improper_leadlag, negative, ordered, positive
from pfscreen.models.stabilizers.common import (INPUTS, I_VT, code_problems, emit, leadlag_g, measure, measure0,
                                                remote_bus_problems, washout_g)
from pfscreen.models.scratch import keep, noref

ICS, IB, A1, A2, A3, A4, A5, A6, T1, T2, T3, T4, T5, T6, KS, LSMAX, LSMIN, VCU, VCL, OMEGA_B = range(20)
NS, NI = 8, 6
NV = NS + NI


@njit(inline="always", cache=True)
def filter_coefficients(a1, a2, a3, a4, a5, a6, d, c):
    """Order n and coefficients d[0..4] (d0 = 1) of D(s) = (1 + a1 s + a2 s²)(1 + a3 s + a4 s²),
    c[0..4] of N(s) = 1 + a5 s + a6 s², written into d and c."""
    d[0], d[1], d[2], d[3], d[4] = 1.0, a1 + a3, a2 + a4 + a1 * a3, a1 * a4 + a2 * a3, a2 * a4
    c[0], c[1], c[2], c[3], c[4] = 1.0, a5, a6, 0.0, 0.0
    n = 0
    for j in range(1, 5):
        if d[j] != 0.0:
            n = j
    return n, d, c


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    ev_, G_, V_, fl_ = np.eye(NV), np.zeros((NS, NV)), np.zeros((8, NV)), np.zeros(NS)
    d_, c_ = np.zeros(5), np.zeros(5)
    ev, G, V, fl, d, c = noref(ev_), noref(G_), noref(V_), noref(fl_), noref(d_), noref(c_)   # models/scratch.py
    g_s, g_fz, g_o, g_f, g_y, g_acc, g1, g2 = V[0], V[1], V[2], V[3], V[4], V[5], V[6], V[7]
    for k in range(x.shape[1]):
        s, fl[7] = measure(p[ICS, k], u, k, x[7, k], 7, NS, p[OMEGA_B, k], g_s, g_fz, jac)
        if jac:
            vcopy(G[7], g_fz)
        # filter N(s)/D(s) in controllable canonical form
        n, d, c = filter_coefficients(p[A1, k], p[A2, k], p[A3, k], p[A4, k], p[A5, k], p[A6, k], d, c)
        if n == 0:
            yf = s
            if jac:
                vcopy(g_y, g_s)
        else:
            cn = c[n] / d[n]
            yf = cn * s
            acc = s
            if jac:
                vscale(g_y, cn, g_s)
                vcopy(g_acc, g_s)
            for j in range(n):
                cj = c[j] - cn * d[j]
                yf += cj * x[j, k]
                acc -= d[j] * x[j, k]
                if jac:
                    g_y[j] += cj
                    g_acc[j] -= d[j]
            for j in range(n - 1):
                fl[j] = x[j + 1, k]
                if jac:
                    vcopy(G[j], ev[j + 1])
            fl[n - 1] = acc / d[n]
            if jac:
                vdiv(G[n - 1], g_acc, d[n])
        for j in range(n, 4):
            fl[j] = -x[j, k]
            if jac:
                vneg(G[j], ev[j])
        o1, fl[4] = leadlag_g(x[4, k], 4, yf, g_y, p[T1, k], p[T2, k], ev, g_o, g_f, jac)
        if jac:
            vcopy(G[4], g_f)
            vcopy(g1, g_o)
        o2, fl[5] = leadlag_g(x[5, k], 5, o1, g1, p[T3, k], p[T4, k], ev, g_o, g_f, jac)
        if jac:
            vcopy(G[5], g_f)
            vcopy(g2, g_o)
        vraw, fl[6] = washout_g(x[6, k], 6, o2, g2, p[KS, k], p[T5, k], p[T6, k], ev, g_o, g_f, jac)
        if jac:
            vcopy(G[6], g_f)
        emit(flags, k, vraw, g_o, p[LSMIN, k], p[LSMAX, k], p[VCU, k], p[VCL, k], u[I_VT, k], fl, G, NS, NI,
             f, y, zc, Jx, Ju, Yx, Yu)
    keep((ev_, G_, V_, fl_, d_, c_))


def initialize(p, sig):
    s0, z0 = measure0(p[ICS], sig)
    n = len(s0)
    x = np.zeros((NS, n))
    for k in range(n):
        order = filter_coefficients(*(p[r, k] for r in (A1, A2, A3, A4, A5, A6)), np.zeros(5), np.zeros(5))[0]
        if order > 0:
            x[0, k] = s0[k]
    x[4] = x[5] = x[6] = s0
    x[7] = z0
    return x, {}


def algebraic(p):
    n = p.shape[1]
    alg = np.zeros((NS, n), bool)
    for k in range(n):
        order = filter_coefficients(*(p[r, k] for r in (A1, A2, A3, A4, A5, A6)), np.zeros(5), np.zeros(5))[0]
        alg[order:4, k] = True
    alg[4] = p[T2] == 0.0
    alg[5] = p[T4] == 0.0
    alg[7] = ~np.isin(p[ICS], (2.0, 6.0))
    return alg


def check(p):
    out = code_problems(p, ICS, "ICS") + remote_bus_problems(p, ICS, IB, "ICS", "IB")
    out += positive(p, {"T6": T6}, "must be positive (washout)")
    out += negative(p, {name: row for name, row in zip(("A1", "A2", "A3", "A4", "A5", "A6", "T1", "T2", "T3", "T4",
                                                          "T5"), (A1, A2, A3, A4, A5, A6, T1, T2, T3, T4, T5))})
    out += improper_leadlag(p, T1, T2, ("T1", "T2")) + improper_leadlag(p, T3, T4, ("T3", "T4"))
    out += ordered(p, LSMIN, LSMAX, ("LSMIN", "LSMAX"))
    for k in range(p.shape[1]):
        order = filter_coefficients(*(p[r, k] for r in (A1, A2, A3, A4, A5, A6)), np.zeros(5), np.zeros(5))[0]
        num = 2 if p[A6, k] != 0 else (1 if p[A5, k] != 0 else 0)
        if num > order:
            out.append((k, "A5" if num == 1 else "A6",
                        f"the filter numerator 1 + A5 s + A6 s² (degree {num}) exceeds its denominator's degree "
                        f"{order} (A1..A4): an improper filter"))
    return out


FAMILY = Family(
    name="IEEEST", role="stabilizer",
    params=(Param("ICS", "-", "input code (1 speed, 2 frequency, 3 PE, 4 PM - PE, 5 VT, 6 dVT/dt)", integer=True),
            Param("IB", "-", "remote bus of the input signal (0: the unit's terminal)", default=0.0, integer=True),
            Param("A1", "s", "filter denominator, first factor, s coefficient", nonneg=True),
            Param("A2", "s²", "filter denominator, first factor, s² coefficient", nonneg=True),
            Param("A3", "s", "filter denominator, second factor, s coefficient", nonneg=True),
            Param("A4", "s²", "filter denominator, second factor, s² coefficient", nonneg=True),
            Param("A5", "s", "filter numerator, s coefficient", nonneg=True),
            Param("A6", "s²", "filter numerator, s² coefficient", nonneg=True),
            Param("T1", "s", "first lead time constant", nonneg=True),
            Param("T2", "s", "first lag time constant", nonneg=True),
            Param("T3", "s", "second lead time constant", nonneg=True),
            Param("T4", "s", "second lag time constant", nonneg=True),
            Param("T5", "s", "washout numerator time constant (0: sT5 = 1)", nonneg=True),
            Param("T6", "s", "washout denominator time constant", positive=True),
            Param("KS", "pu", "stabilizer gain"),
            Param("LSMAX", "pu", "maximum stabilizer output"),
            Param("LSMIN", "pu", "minimum stabilizer output"),
            Param("VCU", "pu", "upper cut-off voltage (0: not used)", default=0.0),
            Param("VCL", "pu", "lower cut-off voltage (0: not used)", default=0.0)),
    states=("filt1", "filt2", "filt3", "filt4", "ll1", "ll2", "washout", "meas"),
    inputs=INPUTS, outputs=("VS",), feedthrough=INPUTS, unit_params=("omega_b",), n_zc=3, kinks=(0,),
    initialize=initialize, kernel=kernel, check=check, algebraic=algebraic, doc=__doc__,
    source="PSS/E Model Library (IEEEST); OpenIPSL PSSE.PSS.IEEEST; PowerSystems.jl IEEEST")
