"""ESST4B: IEEE Type ST4B potential- or compound-source controlled-rectifier exciter,
PSS/E's ESST4B.

DYR record (17 values after ``bus 'ESST4B' id``)::

    TR KPR KIR VRMAX VRMIN TA KPM KIM VMMAX VMMIN KG KP KI VBMAX KC XL THETAP

Block diagram as equations (pu; EFD and IFD = XADIFD in the machine's field base; V_T, I_T
the terminal voltage and the machine's output current, network frame, pu on MBASE)::

    dVC/dt  = (VT - VC)/TR                                   (TR = 0: VC = VT)
    VERR    = VREF + DVREF + VS - VC
    VR      = clip(KPR·VERR + xr, VRMIN, VRMAX), dxr/dt = KIR·VERR    NON-WINDUP PI
    dVA/dt  = (VR - VA)/TA                                   (TA = 0: VA = VR)
    VM      = clip(KPM·(VA - KG·EFD) + xm, VMMIN, VMMAX), dxm/dt = KIM·(VA - KG·EFD)
                                                             NON-WINDUP PI
    VE      = |K_P e^{jθ_P} V_T + j (K_I + K_P e^{jθ_P} X_L) I_T|    (θ_P = THETAP, degrees)
    VB      = min(VE·FEX(KC·IFD/VE), VBMAX)
    EFD     = VM·VB

States VC, xr, VA, xm. VREF is chosen at initialization; DVREF and VS add to it at the
summing junction (the UEL input and the LV gate with VOEL are open).

The inner loop EFD = VB·clip(KPM·(VA - KG·EFD) + xm) is algebraic when KG != 0; it is
solved exactly: VM = clip((KPM·VA + xm)/(1 + KPM·KG·VB), VMMIN, VMMAX) (monotone, so the
clip of the unclipped solution is the solution). PSS/E's explicit scheme may lag this
loop by a step; at steady state the two are identical.

Limits: both PI blocks are non-windup (IEEE 421.5-2005 ST4B; PSS/E draws the limits on
the PI blocks; the integrator stops while the output is held and the input pushes
outward); with KIR = 0 or KIM = 0 the block is proportional and its limit a plain clip
(the integrator state then stays 0). VBMAX caps VB (a static min). Sources differ here:
OPAL-RT's ePHASORsim ESST4B uses windup-limited PIs, OpenIPSL clamps the integrator at
VRMAX/KPR; we follow IEEE 421.5's non-windup PI.

Initialization: VM0 = EFD0/VB0; with KIM != 0, VA0 = KG·EFD0 and xm0 = VM0; with
KIM = 0, xm0 = 0 and VA0 = VM0/KPM + KG·EFD0; VR0 = VA0. With KIR != 0 the error is 0
(VREF = VC0) and xr0 = VR0; with KIR = 0, xr0 = 0 and VREF = VC0 + VR0/KPR.

Parameter order: PowerSystems.jl's PSS/E DYR mapping (ESST4B: Tr K_pr K_ir Vr_lim(4, 5)
Ta K_pm K_im Vm_lim(9, 10) Kg Kp Ki VB_max Kc Xl θp); OPAL-RT's ePHASORsim ESST4B (TR KPR
KIR VRMAX VRMIN TA KPM KIM VMMAX VMMIN KG KP KI VBMAX KC XL THETAP); OpenIPSL's PSSE ESST4B
(same). All agree. THETAP: PSS/E gives it in degrees (OpenIPSL's Modelica parameter is
in radians; the ACTIVSg records all have 0).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, UPDATE, Y, Family, Param
from pfscreen.models.blocks import clip, inside, nonwindup_mode
from pfscreen.models.exciters._ac_common import (ST_INPUTS, g_lag, g_lin1, g_lin2, g_lin3, g_new, g_store,
                                                 g_store_y, lag_res, order_problems, params, pi_zc, source_vb,
                                                 st_inputs, st_start)
from pfscreen.models.scratch import keep, noref

(TR, KPR, KIR, VRMAX, VRMIN, TA, KPM, KIM, VMMAX, VMMIN, KG, KP, KI, VBMAX, KC, XL, THETAP,
 VREF) = range(18)
NS, NU = 4, 8         # states VC, xr, VA, xm; inputs VTR, VTI, VT, ITR, ITI, IFD, VS, DVREF
NR = NS + NU + 12


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    G_ = g_new(NR, NS + NU)
    G = noref(G_)                        # models/scratch.py
    for k in range(x.shape[1]):
        vtr, vti, vt, itr, iti, ifd, vs, dvref = st_inputs(u, k)
        vc, xr, va, xm = x[0, k], x[1, k], x[2, k], x[3, k]
        tr, ta = p[TR, k], p[TA, k]
        kpr, kir, kpm, kim, kg = p[KPR, k], p[KIR, k], p[KPM, k], p[KIM, k], p[KG, k]
        rlo, rhi, mlo, mhi = p[VRMIN, k], p[VRMAX, k], p[VMMIN, k], p[VMMAX, k]
        vbr, vb = source_vb(G, jac, 12, 13, NS, p[KP, k], p[THETAP, k], p[KI, k], p[XL, k], p[KC, k],
                            p[VBMAX, k], vtr, vti, itr, iti, ifd)
        verr = p[VREF, k] + dvref + vs - vc
        yr = kpr * verr + xr
        raw_r = kir * verr
        vr = clip(yr, rlo, rhi)
        den = 1.0 + kpm * kg * vb
        vmu = (kpm * va + xm) / den
        vm = clip(vmu, mlo, mhi)
        efd = vm * vb
        um = va - kg * efd
        raw_m = kim * um
        if flags & UPDATE:
            mode[0, k] = nonwindup_mode(yr, raw_r, rlo, rhi)
            mode[1, k] = nonwindup_mode(vmu, raw_m, mlo, mhi)
        if jac:
            # rows: 0-3 states, 4 VTR, 5 VTI, 6 VT, 7 ITR, 8 ITI, 9 IFD, 10 VS, 11 DVREF; 12 VE, 13 VB, ...
            # VM = clip((KPM·VA + xm)/den): d vmu = (KPM dVA + dxm - vmu·KPM·KG dVB)/den
            g_lin3(G, 14, kpm / den, 2, 1.0 / den, 3, -vmu * kpm * kg / den, 13)
            g_lin1(G, 14, inside(vmu, mlo, mhi), 14)                            # VM
            g_lin2(G, 15, vb, 14, vm, 13)                                       # EFD
        if flags & Y:
            y[0, k] = efd
            if jac:
                g_store_y(G, 15, k, 0, Yx, Yu)
        if flags & F:
            free_r = 1.0 if mode[0, k] == 0.0 else 0.0
            free_m = 1.0 if mode[1, k] == 0.0 else 0.0
            f[0, k] = lag_res(vt, vc, tr)
            f[1, k] = raw_r * free_r
            f[2, k] = lag_res(vr, va, ta)
            f[3, k] = raw_m * free_m
            zc[0, k] = pi_zc(yr, raw_r, rlo, rhi, mode[0, k])
            zc[1, k] = pi_zc(vmu, raw_m, mlo, mhi, mode[1, k])
            zc[2, k] = p[VBMAX, k] - vbr
            if jac:
                g_lin3(G, 16, 1.0, 10, 1.0, 11, -1.0, 0)                        # VERR
                g_lin1(G, 17, free_r * kir, 16)                                 # f xr
                g_lin2(G, 18, inside(yr, rlo, rhi) * kpr, 16, inside(yr, rlo, rhi), 1)   # VR
                g_lag(G, 19, ta, 18, 2)                                             # f VA
                g_lin2(G, 20, free_m * kim, 2, -free_m * kim * kg, 15)          # f xm
                g_lag(G, 21, tr, 6, 0)                                              # f VC
                for s, row in ((0, 21), (1, 17), (2, 19), (3, 20)):
                    g_store(G, row, k, s, Jx, Ju)
    keep(G_)


def initialize(p, sig):
    pr, efd, vt, vs, vb, vm = st_start("ESST4B", p, sig, (KP, THETAP, KI, XL, KC, VBMAX, VMMIN, VMMAX))
    with np.errstate(divide="ignore", invalid="ignore"):
        va = np.where(p[KIM] != 0, p[KG] * efd, vm / p[KPM] + p[KG] * efd)
    xm = np.where(p[KIM] != 0, vm, 0.0)
    pr.outside("VR = VA", va, p[VRMIN], p[VRMAX], "VRMIN, VRMAX")
    pr.raise_if_any()
    with np.errstate(divide="ignore", invalid="ignore"):
        verr = np.where(p[KIR] != 0, 0.0, va / p[KPR])
    xr = np.where(p[KIR] != 0, va, 0.0)
    p[VREF] = vt + verr - vs
    return np.array([vt.copy(), xr, va, xm]), {}


def algebraic(p):
    z = np.zeros(p.shape[1], bool)
    return np.array([p[TR] == 0, z, p[TA] == 0, z])


def check(p):
    out = order_problems(p, [(VRMIN, VRMAX, "VRMIN", "VRMAX"), (VMMIN, VMMAX, "VMMIN", "VMMAX")])
    for k in range(p.shape[1]):
        if p[KPR, k] == 0 and p[KIR, k] == 0:
            out.append((k, "KPR", "KPR = KIR = 0: the voltage regulator has no gain"))
        if p[KIM, k] == 0 and p[KPM, k] == 0:
            out.append((k, "KPM", "KPM = KIM = 0: the inner field regulator has no gain"))
        if not p[VBMAX, k] > 0:
            out.append((k, "VBMAX", f"VBMAX = {p[VBMAX, k]:g} must be positive"))
        if p[KP, k] == 0 and p[KI, k] == 0:
            out.append((k, "KP", "KP = KI = 0: the potential/compound source delivers no voltage"))
    return out


FAMILY = Family(
    name="ESST4B", role="exciter",
    params=params(
            "TR",
            Param("KPR", "pu", "voltage regulator proportional gain", nonneg=True),
            Param("KIR", "pu/s", "voltage regulator integral gain", nonneg=True),
            Param("VRMAX", "pu", "voltage regulator upper limit (non-windup)"),
            Param("VRMIN", "pu", "voltage regulator lower limit (non-windup)"),
            Param("TA", "s", "thyristor bridge firing time constant (0: none)", nonneg=True),
            Param("KPM", "pu", "field current regulator proportional gain", nonneg=True),
            Param("KIM", "pu/s", "field current regulator integral gain", nonneg=True),
            Param("VMMAX", "pu", "field current regulator upper limit (non-windup)"),
            Param("VMMIN", "pu", "field current regulator lower limit (non-windup)"),
            Param("KG", "pu", "field voltage feedback gain of the inner loop", nonneg=True),
            "KP", "KI", "VBMAX", "KC", "XL", "THETAP"),
    states=("VC", "xr", "VA", "xm"),
    inputs=ST_INPUTS, outputs=("EFD",),
    feedthrough=("VTR", "VTI", "ITR", "ITI", "IFD"),
    derived=("VREF",), n_zc=3, kinks=(2,), nonwindup=(0, 1), n_modes=2,
    initialize=initialize, kernel=kernel, check=check, algebraic=algebraic,
    doc=__doc__, source="PSS/E Model Library ESST4B (IEEE Std 421.5-2005 ST4B); OpenIPSL PSSE.ES.ESST4B; "
                        "PowerSystems.jl PSS/E DYR mapping; OPAL-RT ePHASORsim ESST4B")
