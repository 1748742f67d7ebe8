"""ST2CUT: PSS/E's dual-input stabilizer with output cut-off (IEE2ST plus VCU/VCL).

DYR record ``IBUS 'ST2CUT' ID  ICS1 IB1 ICS2 IB2  K1 K2 T1 T2 T3 T4 T5 T6 T7 T8 T9 T10
LSMAX LSMIN VCU VCL /`` (the four integer codes first). ICS1, ICS2 select the two inputs
(codes of ``stabilizers/common.py``; ICS2 = 0, or ICS1 = 0, means no such input); IB1, IB2
are remote buses (0: the unit's terminal; others not supported yet).

    i1   = K1/(1 + s T1) · input1,     i2 = K2/(1 + s T2) · input2
    w    = s T3/(1 + s T4) · (i1 + i2)            (T3 = 0: "sT3 = 1", a lag)
    VSS  = clip((1 + s T5)/(1 + s T6) (1 + s T7)/(1 + s T8) (1 + s T9)/(1 + s T10) · w,
                LSMIN, LSMAX)                      (windup clip)
    VS   = VSS while VCL < VT < VCU, else 0 (VCU = 0 / VCL = 0: not used)

States i1, i2, the washout, three lead-lags and the two input measurement states
(frequency / voltage derivative; else algebraic at 0). Zero time constants: T1, T2 = 0
make the input filters gains; T6, T8, T10 = 0 (with T5, T7, T9 = 0) make the lead-lags
pass-throughs. T4 must be positive.

Parameter order checked against GridPACK (``st2cut.cpp``: MODE, MODE2, K1, K2, T1..T10,
LSMAX, LSMIN, VCU, VCL), ANDES' ST2CUT (MODE, busr, MODE2, busr2, K1, K2, T1..T10, LSMAX,
LSMIN, VCU, VCL) and the ieee14 records.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import JAC, Family, Param
from pfscreen.models.blocks import vadd, vcopy
from pfscreen.models.governors.common import improper_leadlag, negative, ordered, positive
from pfscreen.models.stabilizers.common import (INPUTS, I_VT, code_problems, emit, lag_g, leadlag_g, measure,
                                                measure0, remote_bus_problems, washout_g)
from pfscreen.models.scratch import keep, noref

(ICS1, IB1, ICS2, IB2, K1, K2, T1, T2, T3, T4, T5, T6, T7, T8, T9, T10, LSMAX, LSMIN, VCU, VCL,
 OMEGA_B) = range(21)
NS, NI = 8, 6
NV = NS + NI


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    ev_, V_, G_, fl_ = np.eye(NV), np.zeros((6, NV)), np.zeros((NS, NV)), np.zeros(NS)
    ev, V, G, fl = noref(ev_), noref(V_), noref(G_), noref(fl_)     # models/scratch.py
    g_s, g_fz, g_o, g_f, gsum, gv = V[0], V[1], V[2], V[3], V[4], V[5]
    for k in range(x.shape[1]):
        s1, fl[6] = measure(p[ICS1, k], u, k, x[6, k], 6, NS, p[OMEGA_B, k], g_s, g_fz, jac)
        if jac:
            vcopy(G[6], g_fz)
        i1, fl[0] = lag_g(x[0, k], 0, s1, g_s, p[K1, k], p[T1, k], ev, g_o, g_f, jac)
        if jac:
            vcopy(G[0], g_f)
            vcopy(gsum, g_o)
        s2, fl[7] = measure(p[ICS2, k], u, k, x[7, k], 7, NS, p[OMEGA_B, k], g_s, g_fz, jac)
        if jac:
            vcopy(G[7], g_fz)
        i2, fl[1] = lag_g(x[1, k], 1, s2, g_s, p[K2, k], p[T2, k], ev, g_o, g_f, jac)
        if jac:
            vcopy(G[1], g_f)
            vadd(gsum, g_o)
        w, fl[2] = washout_g(x[2, k], 2, i1 + i2, gsum, 1.0, p[T3, k], p[T4, k], ev, g_o, g_f, jac)
        v = w
        if jac:
            vcopy(G[2], g_f)
            vcopy(gv, g_o)
        for j in range(3):
            ta, tb = (T5, T6) if j == 0 else ((T7, T8) if j == 1 else (T9, T10))
            v, fl[3 + j] = leadlag_g(x[3 + j, k], 3 + j, v, gv, p[ta, k], p[tb, k], ev, g_o, g_f, jac)
            if jac:
                vcopy(G[3 + j], g_f)
                vcopy(gv, g_o)
        emit(flags, k, v, gv, p[LSMIN, k], p[LSMAX, k], p[VCU, k], p[VCL, k], u[I_VT, k], fl, G, NS, NI,
             f, y, zc, Jx, Ju, Yx, Yu)
    keep((ev_, V_, G_, fl_))


def initialize(p, sig):
    s1, z1 = measure0(p[ICS1], sig)
    s2, z2 = measure0(p[ICS2], sig)
    i1, i2 = p[K1] * s1, p[K2] * s2
    w0 = np.where(p[T3] > 0.0, 0.0, i1 + i2)
    return np.array([i1, i2, i1 + i2, w0, w0, w0, z1, z2]), {}


def algebraic(p):
    return np.array([p[T1] == 0.0, p[T2] == 0.0, np.zeros(p.shape[1], bool), p[T6] == 0.0, p[T8] == 0.0,
                     p[T10] == 0.0, ~np.isin(p[ICS1], (2.0, 6.0)), ~np.isin(p[ICS2], (2.0, 6.0))])


def check(p):
    out = code_problems(p, ICS1, "ICS1", (0, 1, 2, 3, 4, 5, 6)) + code_problems(p, ICS2, "ICS2", (0, 1, 2, 3, 4, 5, 6))
    out += remote_bus_problems(p, ICS1, IB1, "ICS1", "IB1") + remote_bus_problems(p, ICS2, IB2, "ICS2", "IB2")
    out += positive(p, {"T4": T4}, "must be positive (washout)")
    out += negative(p, {f"T{j}": row for j, row in zip(range(1, 11), (T1, T2, T3, T4, T5, T6, T7, T8, T9, T10))})
    for a, b, names in ((T5, T6, ("T5", "T6")), (T7, T8, ("T7", "T8")), (T9, T10, ("T9", "T10"))):
        out += improper_leadlag(p, a, b, names)
    out += ordered(p, LSMIN, LSMAX, ("LSMIN", "LSMAX"))
    return out


FAMILY = Family(
    name="ST2CUT", role="stabilizer",
    params=(Param("ICS1", "-", "first input code (0 none, 1..6 as IEEEST)", integer=True),
            Param("IB1", "-", "remote bus of the first input (0: terminal)", default=0.0, integer=True),
            Param("ICS2", "-", "second input code (0 none, 1..6 as IEEEST)", default=0.0, integer=True),
            Param("IB2", "-", "remote bus of the second input (0: terminal)", default=0.0, integer=True),
            Param("K1", "pu", "first input gain"),
            Param("K2", "pu", "second input gain"),
            Param("T1", "s", "first input transducer time constant", nonneg=True),
            Param("T2", "s", "second input transducer time constant", nonneg=True),
            Param("T3", "s", "washout numerator time constant (0: sT3 = 1)", nonneg=True),
            Param("T4", "s", "washout denominator time constant", positive=True),
            Param("T5", "s", "first lead time constant", nonneg=True),
            Param("T6", "s", "first lag time constant", nonneg=True),
            Param("T7", "s", "second lead time constant", nonneg=True),
            Param("T8", "s", "second lag time constant", nonneg=True),
            Param("T9", "s", "third lead time constant", nonneg=True),
            Param("T10", "s", "third lag time constant", nonneg=True),
            Param("LSMAX", "pu", "maximum stabilizer output"),
            Param("LSMIN", "pu", "minimum stabilizer output"),
            Param("VCU", "pu", "upper cut-off voltage (0: not used)", default=0.0),
            Param("VCL", "pu", "lower cut-off voltage (0: not used)", default=0.0)),
    states=("in1", "in2", "washout", "ll1", "ll2", "ll3", "meas1", "meas2"),
    inputs=INPUTS, outputs=("VS",), feedthrough=("VT",), unit_params=("omega_b",), n_zc=3, kinks=(0,),
    initialize=initialize, kernel=kernel, check=check, algebraic=algebraic, doc=__doc__,
    source="PSS/E Model Library (ST2CUT, IEE2ST); GridPACK st2cut.cpp; ANDES ST2CUT; OpenIPSL PSSE.PSS.IEE2ST")
