"""EXST1: the 1981 IEEE ST1 static (potential-source, controlled-rectifier) excitation
system, PSS/E's model.

DYR record (PSS/E order): ``TR VIMAX VIMIN TC TB KA TA VRMAX VRMIN KC KF TF``.
States vm (measured voltage), xll (lead-lag), va (regulator output), xf (rate-feedback
lag), pu on the machine's field base:

    TR dvm/dt = VT - vm                                         (TR = 0: vm = VT)
    VF        = KF/TF (va - xf),   TF dxf/dt = va - xf          (rate feedback of the regulator output)
    vi        = clip(VREF + DVREF + VS - vm - VF, VIMIN, VIMAX) (input limiter, static)
    w         = (1 + s TC)/(1 + s TB) vi                        (TB = 0: w = vi)
    TA dva/dt = KA w - va                                       (TA = 0: va = KA w; no state limit)
    EFD       = clip(va, VT·VRMIN - KC·IFD, VT·VRMAX - KC·IFD)  (WINDUP output limit)

Both limits are windup: the input limiter is a static clip, and the field-voltage
limit clips the output while va runs on (as OpenIPSL's PSSE.ES.EXST1 and the PSS/E
diagram place it after the TA lag; the rectifier-regulation term KC·IFD lowers both
bounds in OpenIPSL's transcription and in PowerSimulationsDynamics.jl's EXST1). IFD is
XADIFD. VS enters at the summing point with the reference; DVREF offsets VREF.

Parameter order from PowerSystems.jl's PSS/E dynamic mapping (EXST1: TR, (VIMIN,VIMAX)
from positions 3,2, TC, TB, KA, TA, (VRMIN, VRMAX) from 9,8, KC, KF, TF), OpenIPSL's
parameter list and PSID's PSS/E reference TVC_System.dyr (0.01 5 -5 10 20 200 0.1 6 0 0 0 0.1).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, Y, Family, InitError
from pfscreen.models.blocks import band_zc, clip, inside
from pfscreen.models.exciters._dc_common import (exc_params, exc_signals, lag_any, leadlag_any, limit_problems, st_chain_row,
                                                  st_efd_clip, transducer, washout_any)
from pfscreen.models.scratch import keep, noref

TR, VIMAX, VIMIN, TC, TB, KA, TA, VRMAX, VRMIN, KC, KF, TF, VREF = range(13)
# gradient columns: states vm xll va xf, then inputs VT VS DVREF IFD
C_VM, C_LL, C_VA, C_XF, C_VT, C_VS, C_DV, C_IFD = range(8)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    g_ = np.zeros(8)
    g = noref(g_)                        # models/scratch.py
    for k in range(x.shape[1]):
        vm, xll, va, xf = x[0, k], x[1, k], x[2, k], x[3, k]
        vt, vs, dvref, ifd = u[0, k], u[1, k], u[2, k], u[3, k]
        efd, dy_dva, dy_dvt, dy_difd, zefd = st_efd_clip(va, vt, ifd, p[VRMIN, k], p[VRMAX, k], p[KC, k], 1.0)
        if flags & Y:
            y[0, k] = efd
            if jac:
                Yx[k, 0, 2], Yu[k, 0, 0], Yu[k, 0, 3] = dy_dva, dy_dvt, dy_difd
        if flags & F:
            vf, dvf_dxf, dvf_dva, fxf, dfxf_dxf, dfxf_dva = washout_any(xf, va, p[KF, k], p[TF, k])
            e = p[VREF, k] + dvref + vs - vm - vf
            vi = clip(e, p[VIMIN, k], p[VIMAX, k])
            w, dw_dll, dw_dvi, fll, dfll_dll, dfll_dvi = leadlag_any(xll, vi, p[TC, k], p[TB, k])
            fva, dfva_dva, dfva_dw = lag_any(va, w, p[KA, k], p[TA, k])
            f[0, k], dfvm_dvm, dfvm_dvt = transducer(vm, vt, p[TR, k])
            f[1, k] = fll
            f[2, k] = fva
            f[3, k] = fxf
            zc[0, k] = band_zc(e, p[VIMIN, k], p[VIMAX, k])
            zc[1, k] = zefd
            if jac:
                Jx[k, 0, 0], Ju[k, 0, 0] = dfvm_dvm, dfvm_dvt
                ins = inside(e, p[VIMIN, k], p[VIMAX, k])
                # ∂vi over the columns
                g[:] = 0.0
                g[C_VM], g[C_VA], g[C_XF], g[C_VS], g[C_DV] = -ins, -ins * dvf_dva, -ins * dvf_dxf, ins, ins
                dvi = g.copy()
                st_chain_row(Jx, Ju, k, 1, g, dvi, dfll_dvi, C_LL, dfll_dll, 4)
                g = st_chain_row(Jx, Ju, k, 2, g, dvi, dfva_dw * dw_dvi, C_LL, dfva_dw * dw_dll, 4)
                g[C_VA] += dfva_dva
                Jx[k, 2, 2] = g[C_VA]
                Jx[k, 3, 3] = dfxf_dxf
                Jx[k, 3, 2] = dfxf_dva
    keep(g_)


def initialize(p, sig):
    efd0, vt, ifd0, vs0 = exc_signals(sig)
    problems = limit_problems(efd0, vt * p[VRMIN] - p[KC] * ifd0, vt * p[VRMAX] - p[KC] * ifd0,
                              "a field voltage EFD0", "VT·[VRMIN, VRMAX] - KC·IFD")
    w0 = efd0 / p[KA]
    problems += limit_problems(w0, p[VIMIN], p[VIMAX], "a regulator input EFD0/KA", "[VIMIN, VIMAX]")
    if problems:
        raise InitError(sorted(problems))
    p[VREF] = w0 + vt - vs0
    return np.array([vt.copy(), w0, efd0.copy(), efd0.copy()]), {}


def check(p):
    out = []
    for k in range(p.shape[1]):
        if not p[VIMIN, k] < p[VIMAX, k]:
            out.append((k, "VIMIN", f"VIMIN = {p[VIMIN, k]:g} must be below VIMAX = {p[VIMAX, k]:g}"))
        if not p[VRMIN, k] < p[VRMAX, k]:
            out.append((k, "VRMIN", f"VRMIN = {p[VRMIN, k]:g} must be below VRMAX = {p[VRMAX, k]:g}"))
        if p[KF, k] != 0.0 and not p[TF, k] > 0.0:
            out.append((k, "TF", f"a rate feedback KF = {p[KF, k]:g} needs TF > 0"))
    return out


def algebraic(p):
    return np.array([p[TR] == 0, p[TB] == 0, p[TA] == 0, p[TF] == 0])


FAMILY = Family(
    name="EXST1", role="exciter",
    params=exc_params(("TR", "VIMAX", "VIMIN", "TC", "TB", "KA", "TA", "VRMAX", "VRMIN", "KC", "KF", "TF")),
    states=("vm", "xll", "va", "xf"), inputs=("VT", "VS", "DVREF", "IFD"), outputs=("EFD",),
    feedthrough=("VT", "IFD"), derived=("vref",), n_zc=2, kinks=(0,), n_modes=0, initialize=initialize, kernel=kernel,
    check=check, algebraic=algebraic, doc=__doc__,
    source="PSS/E Model Library EXST1 (via OpenIPSL PSSE.ES.EXST1, PowerSystems.jl DYR mapping)")
