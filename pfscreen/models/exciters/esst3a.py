"""ESST3A: IEEE Type ST3A potential- or compound-source controlled-rectifier exciter with
an inner field-voltage loop, PSS/E's ESST3A.

DYR record (21 values after ``bus 'ESST3A' id``)::

    TR VIMAX VIMIN KM TC TB KA TA VRMAX VRMIN KG KP KI VBMAX KC XL VGMAX THETAP TM VMMAX VMMIN

Block diagram as equations (pu; EFD and IFD = XADIFD in the machine's field base; V_T, I_T
the terminal voltage and the machine's output current, network frame, pu on MBASE)::

    dVC/dt  = (VT - VC)/TR                                   (TR = 0: VC = VT)
    VI      = clip(VREF + DVREF + VS - VC, VIMIN, VIMAX)     windup (static) clip
    VLL     = (1 + sTC)/(1 + sTB)·VI                         (TB = 0: VLL = VI)
    dVR/dt  = (KA·VLL - VR)/TA,  VR in [VRMIN, VRMAX]  NON-WINDUP  (TA = 0: VR = clip(KA·VLL))
    VG      = min(KG·EFD, VGMAX)
    dVM/dt  = (KM·(VR - VG) - VM)/TM,  VM in [VMMIN, VMMAX]  NON-WINDUP
                                                   (TM = 0, only with KG = 0: VM = clip(KM·VR))
    VE      = |K_P e^{jθ_P} V_T + j (K_I + K_P e^{jθ_P} X_L) I_T|    (θ_P = THETAP, degrees)
    VB      = min(VE·FEX(KC·IFD/VE), VBMAX)
    EFD     = VM·VB

States VC, xll (lead-lag), VR, VM. VREF is chosen at initialization; DVREF and VS add to
it at the summing junction (the HV gate with VUEL is open). TM = 0 with KG != 0 would
close an algebraic loop through KG·EFD and is refused by ``check``.

Limits: VIMAX/VIMIN clip the regulator input; VRMAX/VRMIN non-windup on the KA lag and
VMMAX/VMMIN non-windup on the KM lag (IEEE 421.5 ST3A; OPAL-RT's ePHASORsim ESST3A:
``Lag_NonWindupLimit`` for both); VGMAX caps the feedback and VBMAX the rectifier output
(static mins).

Parameter order: OPAL-RT's ePHASORsim ESST3A (TR VIMAX VIMIN KM TC TB KA TA VRMAX VRMIN
KG KP KI VBMAX KC XL VGMAX THETAP TM VMMAX VMMIN); the ieee14 record of ANDES' test cases
(TR 0.02, VIMAX 0.2, VIMIN -0.2, KM 8, TC 1, TB 5, KA 20, TA 0, VRMAX 99, VRMIN -99, KG 1,
KP 3.67, KI 0.435, VBMAX 5.48, KC 0.01, XL 0.0098, VGMAX 3.86, THETAP 3.33, TM 0.4,
VMMAX 99, VMMIN 0: the IEEE 421.5 ST3A sample data in this order). THETAP in degrees.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, UPDATE, Y, Family, Param
from pfscreen.models.blocks import band_zc, clip, inside, nonwindup_mode, nonwindup_zc
from pfscreen.models.exciters._ac_common import (ST_INPUTS, g_lag, g_lin1, g_lin2, g_lin3, g_new, g_store,
                                                 g_store_y, g_zero, lag_res, order_problems, params,
                                                 source_vb, st_inputs, st_start)
from pfscreen.models.scratch import keep, noref

(TR, VIMAX, VIMIN, KM, TC, TB, KA, TA, VRMAX, VRMIN, KG, KP, KI, VBMAX, KC, XL, VGMAX, THETAP,
 TM, VMMAX, VMMIN, VREF) = range(22)
NS, NU = 4, 8         # states VC, xll, VR, VM; inputs VTR, VTI, VT, ITR, ITI, IFD, VS, DVREF
NR = NS + NU + 12


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    G_ = g_new(NR, NS + NU)
    G = noref(G_)                        # models/scratch.py
    for k in range(x.shape[1]):
        vtr, vti, vt, itr, iti, ifd, vs, dvref = st_inputs(u, k)
        tr, tb, ta, tm = p[TR, k], p[TB, k], p[TA, k], p[TM, k]
        ka, km, kg = p[KA, k], p[KM, k], p[KG, k]
        rlo, rhi, mlo, mhi = p[VRMIN, k], p[VRMAX, k], p[VMMIN, k], p[VMMAX, k]
        vbr, vb = source_vb(G, jac, 12, 13, NS, p[KP, k], p[THETAP, k], p[KI, k], p[XL, k], p[KC, k],
                            p[VBMAX, k], vtr, vti, itr, iti, ifd)
        npass = 2 if flags & UPDATE else 1
        for it in range(npass):
            vc, xll, vr, vm = x[0, k], x[1, k], x[2, k], x[3, k]
            vi_raw = p[VREF, k] + dvref + vs - vc
            vi = clip(vi_raw, p[VIMIN, k], p[VIMAX, k])
            r = p[TC, k] / tb if tb > 0.0 else 0.0
            vll = xll + r * (vi - xll) if tb > 0.0 else xll
            ur = ka * vll
            raw_r = (ur - vr) / ta if ta > 0.0 else 0.0
            efd = vm * vb
            gcap = kg * efd > p[VGMAX, k]
            vg = p[VGMAX, k] if gcap else kg * efd
            um = km * (vr - vg)
            raw_m = (um - vm) / tm if tm > 0.0 else 0.0
            if it == 0 and npass == 2:
                for j, xv, raw, lo, hi, t in ((0, vr, raw_r, rlo, rhi, ta), (1, vm, raw_m, mlo, mhi, tm)):
                    mode[j, k] = nonwindup_mode(xv, raw, lo, hi) if t > 0.0 else 0.0
                    if mode[j, k] != 0.0:
                        x[2 + j, k] = hi if mode[j, k] > 0 else lo
        if jac:
            # rows: 0-3 states, 4 VTR, 5 VTI, 6 VT, 7 ITR, 8 ITI, 9 IFD, 10 VS, 11 DVREF; 12 VE, 13 VB, ...
            g_lin2(G, 14, vb, 3, vm, 13)                                        # EFD
        if flags & Y:
            y[0, k] = efd
            if jac:
                g_store_y(G, 14, k, 0, Yx, Yu)
        if flags & F:
            free_r = 1.0 if mode[0, k] == 0.0 else 0.0
            free_m = 1.0 if mode[1, k] == 0.0 else 0.0
            f[0, k] = lag_res(vt, vc, tr)
            f[1, k] = lag_res(vi, xll, tb)
            f[2, k] = raw_r * free_r if ta > 0.0 else clip(ur, rlo, rhi) - vr
            f[3, k] = raw_m * free_m if tm > 0.0 else clip(um, mlo, mhi) - vm
            zc[0, k] = band_zc(vi_raw, p[VIMIN, k], p[VIMAX, k])
            zc[1, k] = nonwindup_zc(vr, raw_r, rlo, rhi, mode[0, k]) if ta > 0.0 else band_zc(ur, rlo, rhi)
            zc[2, k] = nonwindup_zc(vm, raw_m, mlo, mhi, mode[1, k]) if tm > 0.0 else band_zc(um, mlo, mhi)
            zc[3, k] = p[VBMAX, k] - vbr
            zc[4, k] = p[VGMAX, k] - kg * efd if kg != 0.0 else 1.0
            if jac:
                g_lin3(G, 15, 1.0, 10, 1.0, 11, -1.0, 0)                        # VI
                g_lin1(G, 15, inside(vi_raw, p[VIMIN, k], p[VIMAX, k]), 15)
                if tb > 0.0:
                    g_lin2(G, 16, 1.0 - r, 1, r, 15)                            # VLL
                    g_lin2(G, 17, 1.0 / tb, 15, -1.0 / tb, 1)                   # f xll
                else:
                    g_lin1(G, 16, 1.0, 1)
                    g_lin2(G, 17, 1.0, 15, -1.0, 1)
                if ta > 0.0:
                    g_lin2(G, 18, free_r * ka / ta, 16, -free_r / ta, 2)        # f VR
                else:
                    g_lin2(G, 18, inside(ur, rlo, rhi) * ka, 16, -1.0, 2)
                if gcap:                                                        # VG
                    g_zero(G, 19)
                else:
                    g_lin1(G, 19, kg, 14)
                if tm > 0.0:
                    g_lin3(G, 20, free_m * km / tm, 2, -free_m * km / tm, 19, -free_m / tm, 3)   # f VM
                else:
                    g_lin3(G, 20, inside(um, mlo, mhi) * km, 2, -inside(um, mlo, mhi) * km, 19, -1.0, 3)
                g_lag(G, 21, tr, 6, 0)                                              # f VC
                for s, row in ((0, 21), (1, 17), (2, 18), (3, 20)):
                    g_store(G, row, k, s, Jx, Ju)
    keep(G_)


def initialize(p, sig):
    pr, efd, vt, vs, vb, vm = st_start("ESST3A", p, sig, (KP, THETAP, KI, XL, KC, VBMAX, VMMIN, VMMAX))
    vr = vm / p[KM] + np.minimum(p[KG] * efd, p[VGMAX])
    pr.outside("VR = VM/KM + VG", vr, p[VRMIN], p[VRMAX], "VRMIN, VRMAX")
    vll = vr / p[KA]
    pr.outside("VI = VR/KA", vll, p[VIMIN], p[VIMAX], "VIMIN, VIMAX")
    pr.raise_if_any()
    p[VREF] = vt + vll - vs
    return np.array([vt.copy(), vll, vr, vm]), {}


def algebraic(p):
    return np.array([p[TR] == 0, p[TB] == 0, p[TA] == 0, p[TM] == 0])


def check(p):
    out = order_problems(p, [(VIMIN, VIMAX, "VIMIN", "VIMAX"), (VRMIN, VRMAX, "VRMIN", "VRMAX"),
                             (VMMIN, VMMAX, "VMMIN", "VMMAX")])
    for k in range(p.shape[1]):
        for r, name in ((KA, "KA"), (KM, "KM"), (VBMAX, "VBMAX")):
            if not p[r, k] > 0:
                out.append((k, name, f"{name} = {p[r, k]:g} must be positive"))
        if p[TM, k] == 0 and p[KG, k] != 0:
            out.append((k, "TM", "TM = 0 with KG != 0: an algebraic loop through KG·EFD (not supported)"))
        if p[KG, k] != 0 and not p[VGMAX, k] > 0:
            out.append((k, "VGMAX", f"VGMAX = {p[VGMAX, k]:g} must be positive"))
        if p[KP, k] == 0 and p[KI, k] == 0:
            out.append((k, "KP", "KP = KI = 0: the potential/compound source delivers no voltage"))
    return out


FAMILY = Family(
    name="ESST3A", role="exciter",
    params=params(
            "TR",
            Param("VIMAX", "pu", "regulator input upper limit"),
            Param("VIMIN", "pu", "regulator input lower limit"),
            Param("KM", "pu", "forward gain of the inner loop field regulator", positive=True),
            Param("TC", "s", "lead-lag numerator (lead) time constant", nonneg=True),
            Param("TB", "s", "lead-lag denominator (lag) time constant (0: bypassed)", nonneg=True),
            Param("KA", "pu", "voltage regulator gain", positive=True),
            Param("TA", "s", "voltage regulator time constant (0: algebraic)", nonneg=True),
            Param("VRMAX", "pu", "voltage regulator upper limit (non-windup)"),
            Param("VRMIN", "pu", "voltage regulator lower limit (non-windup)"),
            Param("KG", "pu", "feedback gain of the inner loop field regulator", nonneg=True),
            "KP", "KI", "VBMAX", "KC", "XL",
            Param("VGMAX", "pu", "maximum inner loop feedback voltage"),
            "THETAP",
            Param("TM", "s", "forward time constant of the inner loop (0 only with KG = 0)", nonneg=True),
            Param("VMMAX", "pu", "inner loop upper limit (non-windup)"),
            Param("VMMIN", "pu", "inner loop lower limit (non-windup)")),
    states=("VC", "xll", "VR", "VM"),
    inputs=ST_INPUTS, outputs=("EFD",),
    feedthrough=("VTR", "VTI", "ITR", "ITI", "IFD"),
    derived=("VREF",), n_zc=5, kinks=(0, 3, 4), nonwindup=(1, 2), n_modes=2,
    initialize=initialize, kernel=kernel, check=check, algebraic=algebraic,
    doc=__doc__, source="PSS/E Model Library ESST3A (IEEE Std 421.5 ST3A); OPAL-RT ePHASORsim ESST3A; "
                        "ANDES ieee14 test case (parameter order)")
