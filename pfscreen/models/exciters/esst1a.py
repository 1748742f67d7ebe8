"""ESST1A: the IEEE 421.5 (1992/2005) ST1A static excitation system, PSS/E's model.

DYR record (PSS/E order; ICONs first):
``UEL VOS TR VIMAX VIMIN TC TB TC1 TB1 KA TA VAMAX VAMIN VRMAX VRMIN KC KF TF KLR ILR``.
(ANDES 2.0 reads these in another order; this is PSS/E's, as PowerSystems.jl's mapping
[1, 2, 3, (5, 4), 6, 7, 8, 9, 10, 11, (13, 12), (15, 14), 16 .. 20] and OpenIPSL's
PSSE.ES.ESST1A parameter list state it.)
States vm, xll1, xll2 (lead-lags), va (regulator), xf (rate-feedback lag), pu field base:

    vs1, vs2  = VS, 0 (VOS = 1: stabilizer at the voltage error)  or  0, VS (VOS = 2: after VA)
    TR dvm/dt = VT - vm                                         (TR = 0: vm = VT)
    ilr       = KLR · max(0, IFD - ILR)                         (field current limiter)
    s         = va + vs2 - ilr
    VF        = KF/TF (s - xf),   TF dxf/dt = s - xf            (rate feedback of s)
    vi        = clip(VREF + DVREF + vs1 - vm - VF, VIMIN, VIMAX)   (static input limiter: windup)
    w         = (1 + s TC1)/(1 + s TB1) · (1 + s TC)/(1 + s TB) vi   (TB, TB1 = 0: bypassed)
    TA dva/dt = KA w - va,   va in [VAMIN, VAMAX], NON-WINDUP   (TA = 0: va = clip(KA w))
    EFD       = clip(s, VT·VRMIN, VT·VRMAX - KC·IFD)            (WINDUP output limit)

The rate feedback takes s (the signal entering the HV/LV gates), as OpenIPSL's verified
PSSE.ES.ESST1A wires it. The UEL and OEL gates are not modelled (pfscreen has no UEL/OEL
signal: the HV gate sees -inf, the LV gate +inf); the UEL code is read and ignored. IFD
is XADIFD. DVREF offsets the reference VREF computed at initialization. EFD depends
directly on VT, IFD and (VOS = 2) VS.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, UPDATE, Y, Family, InitError, Param
from pfscreen.models.blocks import band_zc, clip, inside
from pfscreen.models.exciters._dc_common import (exc_params, exc_signals, leadlag_any, limit_problems, limited_lag,
                                                  st_chain_row, st_efd_clip, transducer, washout_any)
from pfscreen.models.scratch import keep, noref

(UEL, VOS, TR, VIMAX, VIMIN, TC, TB, TC1, TB1, KA, TA, VAMAX, VAMIN, VRMAX, VRMIN, KC, KF, TF, KLR, ILR,
 VREF) = range(21)
# gradient columns: states vm xll1 xll2 va xf, then inputs VT VS DVREF IFD
C_VM, C_L1, C_L2, C_VA, C_XF, C_VT, C_VS, C_DV, C_IFD = range(9)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    g_, dvi_, dw1_ = np.zeros(9), np.zeros(9), np.zeros(9)
    g, dvi, dw1 = noref(g_), noref(dvi_), noref(dw1_)    # models/scratch.py
    for k in range(x.shape[1]):
        vm, x1, x2, va, xf = x[0, k], x[1, k], x[2, k], x[3, k], x[4, k]
        vt, vs, dvref, ifd = u[0, k], u[1, k], u[2, k], u[3, k]
        vos2 = 1.0 if p[VOS, k] == 2.0 else 0.0
        vos1 = 1.0 - vos2
        over = ifd - p[ILR, k]
        dilr = p[KLR, k] if over > 0.0 else 0.0
        ilr = dilr * over
        # the regulator (its limit is decided first: x may be clipped under UPDATE)
        vf, dvf_dxf, dvf_ds, fxf, dfxf_dxf, dfxf_ds = washout_any(xf, va + vos2 * vs - ilr, p[KF, k], p[TF, k])
        e = p[VREF, k] + dvref + vos1 * vs - vm - vf
        vi = clip(e, p[VIMIN, k], p[VIMAX, k])
        w1, dw1_dx, dw1_dv, f1, df1_dx, df1_dv = leadlag_any(x1, vi, p[TC, k], p[TB, k])
        w2, dw2_dx, dw2_dv, f2, df2_dx, df2_dv = leadlag_any(x2, w1, p[TC1, k], p[TB1, k])
        va, m0, fva, dfva_dva, dfva_dw, _d, z1 = limited_lag(flags, va, w2, p[KA, k], p[TA, k],
                                                            p[VAMIN, k], p[VAMAX, k], 0.0, 0.0, mode[0, k])
        if flags & UPDATE:
            mode[0, k] = m0
            if x[3, k] != va:
                x[3, k] = va
                vf, dvf_dxf, dvf_ds, fxf, dfxf_dxf, dfxf_ds = washout_any(xf, va + vos2 * vs - ilr, p[KF, k],
                                                                         p[TF, k])
                e = p[VREF, k] + dvref + vos1 * vs - vm - vf
                vi = clip(e, p[VIMIN, k], p[VIMAX, k])
                w1, dw1_dx, dw1_dv, f1, df1_dx, df1_dv = leadlag_any(x1, vi, p[TC, k], p[TB, k])
                w2, dw2_dx, dw2_dv, f2, df2_dx, df2_dv = leadlag_any(x2, w1, p[TC1, k], p[TB1, k])
                va, m0, fva, dfva_dva, dfva_dw, _d, z1 = limited_lag(0, va, w2, p[KA, k], p[TA, k],
                                                                    p[VAMIN, k], p[VAMAX, k], 0.0, 0.0, m0)
        s = va + vos2 * vs - ilr
        efd, dy_ds, dy_dvt, dy_difd, zefd = st_efd_clip(s, vt, ifd, p[VRMIN, k], p[VRMAX, k], p[KC, k], 0.0)
        if flags & Y:
            y[0, k] = efd
            if jac:
                Yx[k, 0, 3], Yu[k, 0, 0] = dy_ds, dy_dvt
                Yu[k, 0, 1], Yu[k, 0, 3] = dy_ds * vos2, dy_difd - dy_ds * dilr
        if flags & F:
            f[0, k], dfvm_dvm, dfvm_dvt = transducer(vm, vt, p[TR, k])
            f[1, k], f[2, k], f[3, k], f[4, k] = f1, f2, fva, fxf
            zc[0, k] = band_zc(e, p[VIMIN, k], p[VIMAX, k])
            zc[1, k] = z1
            zc[2, k] = zefd
            zc[3, k] = over if p[KLR, k] != 0.0 else 1.0
            if jac:
                Jx[k, 0, 0], Ju[k, 0, 0] = dfvm_dvm, dfvm_dvt
                ins = inside(e, p[VIMIN, k], p[VIMAX, k])
                dvi[:] = 0.0
                dvi[C_VM] = -ins
                dvi[C_XF] = -ins * dvf_dxf
                dvi[C_VA] = -ins * dvf_ds
                dvi[C_VS] = ins * (vos1 - dvf_ds * vos2)
                dvi[C_DV] = ins
                dvi[C_IFD] = ins * dvf_ds * dilr
                st_chain_row(Jx, Ju, k, 1, g, dvi, df1_dv, C_L1, df1_dx, 5)
                for j in range(9):       # (a loop: slice assignment costs seconds of compilation)
                    dw1[j] = dvi[j] * dw1_dv
                dw1[C_L1] += dw1_dx
                st_chain_row(Jx, Ju, k, 2, g, dw1, df2_dv, C_L2, df2_dx, 5)
                g = st_chain_row(Jx, Ju, k, 3, g, dw1, dfva_dw * dw2_dv, C_L2, dfva_dw * dw2_dx, 5)
                g[C_VA] += dfva_dva
                Jx[k, 3, 3] = g[C_VA]
                Jx[k, 4, 4] = dfxf_dxf
                Jx[k, 4, 3] = dfxf_ds
                Ju[k, 4, 1] = dfxf_ds * vos2
                Ju[k, 4, 3] = -dfxf_ds * dilr
    keep((g_, dvi_, dw1_))


def initialize(p, sig):
    efd0, vt, ifd0, vs0 = exc_signals(sig)
    vos2 = p[VOS] == 2
    problems = limit_problems(efd0, vt * p[VRMIN], vt * p[VRMAX] - p[KC] * ifd0,
                              "a field voltage EFD0", "[VT·VRMIN, VT·VRMAX - KC·IFD]")
    ilr0 = p[KLR] * np.maximum(0.0, ifd0 - p[ILR])
    va0 = efd0 + ilr0 - np.where(vos2, vs0, 0.0)
    problems += limit_problems(va0, p[VAMIN], p[VAMAX], "a regulator output VA0 = EFD0 + KLR·max(0, IFD0 - ILR)",
                               "[VAMIN, VAMAX]")
    w0 = va0 / p[KA]
    problems += limit_problems(w0, p[VIMIN], p[VIMAX], "a regulator input VA0/KA", "[VIMIN, VIMAX]")
    if problems:
        raise InitError(sorted(problems))
    p[VREF] = w0 + vt - np.where(vos2, 0.0, vs0)
    return np.array([vt.copy(), w0, w0.copy(), va0, efd0.copy()]), {}


def check(p):
    out = []
    for k in range(p.shape[1]):
        for lo, hi, a, b in ((VIMIN, VIMAX, "VIMIN", "VIMAX"), (VAMIN, VAMAX, "VAMIN", "VAMAX"),
                             (VRMIN, VRMAX, "VRMIN", "VRMAX")):
            if not p[lo, k] < p[hi, k]:
                out.append((k, a, f"{a} = {p[lo, k]:g} must be below {b} = {p[hi, k]:g}"))
        if p[VOS, k] not in (1.0, 2.0):
            out.append((k, "VOS", f"VOS must be 1 (stabilizer at the voltage error) or 2 (after VA), "
                                  f"got {p[VOS, k]:g}"))
        if p[KF, k] != 0.0 and not p[TF, k] > 0.0:
            out.append((k, "TF", f"a rate feedback KF = {p[KF, k]:g} needs TF > 0"))
    return out


def algebraic(p):
    return np.array([p[TR] == 0, p[TB] == 0, p[TB1] == 0, p[TA] == 0, p[TF] == 0])


FAMILY = Family(
    name="ESST1A", role="exciter",
    params=(Param("UEL", "-", "UEL input location code (read; no UEL is modelled)", default=1.0, integer=True),
            Param("VOS", "-", "stabilizer input location: 1 voltage error, 2 after VA", default=1.0, integer=True),
            *exc_params(("TR", "VIMAX", "VIMIN", "TC", "TB", "TC1", "TB1", "KA", "TA", "VAMAX", "VAMIN", "VRMAX",
                         "VRMIN", "KC", "KF", "TF"), TC="first lead time constant", TB="first lag time constant (0: bypassed)"),
            Param("KLR", "pu", "field current limiter gain", nonneg=True),
            Param("ILR", "pu", "field current limiter reference (XADIFD)")),
    states=("vm", "xll1", "xll2", "va", "xf"), inputs=("VT", "VS", "DVREF", "IFD"), outputs=("EFD",),
    feedthrough=("VT", "VS", "IFD"), derived=("vref",), n_zc=4, kinks=(0,), nonwindup=(1,),
    n_modes=1, initialize=initialize,
    kernel=kernel, check=check, algebraic=algebraic, doc=__doc__,
    source="PSS/E Model Library ESST1A (via OpenIPSL PSSE.ES.ESST1A, PowerSystems.jl DYR mapping)")
