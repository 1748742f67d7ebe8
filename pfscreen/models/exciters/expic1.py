"""EXPIC1: proportional/integral excitation system, PSS/E's EXPIC1.

DYR record (24 values after ``bus 'EXPIC1' id``)::

    TR KA TA1 VR1 VR2 TA2 TA3 TA4 VRMAX VRMIN KF TF1 TF2 EFDMAX EFDMIN KE TE E1 SE(E1) E2 SE(E2) KP KI KC

Block diagram as equations (pu; EFD and IFD = XADIFD in the machine's field base; V_T, I_T
the terminal voltage and the machine's output current, network frame, pu on MBASE)::

    dVC/dt  = (VT - VC)/TR                                   (TR = 0: VC = VT)
    E       = VREF + DVREF + VS - VC - VF
    VA      = clip(KA·TA1·E + xa, VR2, VR1),  dxa/dt = KA·E  NON-WINDUP PI  KA(1 + sTA1)/s
    VRu     = (1 + sTA3)/((1 + sTA2)(1 + sTA4))·VA           (states x2, x3; a zero TA2 or TA4
                                                              drops that pole; both zero: VRu = VA)
    VR      = clip(VRu, VRMIN, VRMAX)                        windup clip
    VF      = KF·s/((1 + sTF1)(1 + sTF2))·VR                 (states w, z)
    VB      = VE·FEX(KC·IFD/VE),  VE = |KP·V_T + j KI·I_T|   (KP = KI = 0: VB = 1)
    E0      = clip(VR·VB, EFDMIN, EFDMAX)                    windup clip
    dEFD/dt = (E0 - (KE + SE(EFD))·EFD)/TE                   (TE = 0: EFD = E0)

States VC, xa, x2, x3, w, z, EFD. VREF is chosen at initialization (the PI makes the
steady error zero: VREF = VC0 - VS0); DVREF and VS add to it at the summing junction (the
UEL/OEL inputs are open). The exciter saturation SE is PSS/E's scaled quadratic through
(E1, SE(E1)), (E2, SE(E2)), applied to EFD.

Realization of the filters: with Tp1 = TA2 (or TA4 when TA2 = 0) and Tp2 the other one,
x2 is the lead-lag (1 + sTA3)/(1 + sTp1) and x3 the lag 1/(1 + sTp2); a zero time
constant makes its state algebraic (tracking its input). The feedback: w = VR/(1 + sTb),
VF = KF/Ta·(w - z), dz/dt = (w - z)/Ta with Ta = TF1 (or TF2 when TF1 = 0), Tb the other
one; Ta = 0 (both zero) needs KF = 0.

Limits: the PI is non-windup at VR1/VR2 (GridKit's EXPIC1 from PowerWorld's diagram
applies an anti-windup limit to the PI output; OPAL-RT's ePHASORsim EXPIC1 uses a windup
PI — sources disagree, we follow the non-windup reading of PSS/E's block with limits drawn
on it); VRMAX/VRMIN and EFDMAX/EFDMIN are plain clips (separate limiter blocks in the
diagram; OPAL-RT and GridKit agree).

Parameter order: PowerSystems.jl's PSS/E DYR mapping (EXPIC1: Tr Ka Ta Va_lim(4, 5)
Ta_2 Ta_3 Ta_4 Vr_lim(9, 10) Kf Tf_1 Tf_2 Efd_lim(14, 15) Ke Te E_sat(18, 20) Se(19, 21)
Kp Ki Kc); OPAL-RT's ePHASORsim EXPIC1 (TR KA TA1 VR1 VR2 TA2 TA3 TA4 VRMAX VRMIN KF TF1
TF2 EFDMAX EFDMIN KE TE E1 SE_E1 E2 SE_E2 KP KI KC); PowerWorld's EXPIC1 parameter table.
All agree.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, UPDATE, Y, Family, Param
from pfscreen.models.blocks import band_zc, clip, inside, nonwindup_mode
from pfscreen.models.exciters._ac_common import (SATURATION, ST_INPUTS, available_vb, g_lag, g_lin1, g_lin2,
                                                 g_lin3, g_new, g_store, g_zero, lag_res, order_problems,
                                                 params, pi_zc, Problems, sat_product, sat_product_np,
                                                 saturation_problems, source_vb, st_inputs,
                                                 two_point_saturation)
from pfscreen.models.scratch import keep, noref

(TR, KA, TA1, VR1, VR2, TA2, TA3, TA4, VRMAX, VRMIN, KF, TF1, TF2, EFDMAX, EFDMIN, KE, TE,
 E1, SE1, E2, SE2, KP, KI, KC, VREF, SA, SB) = range(27)
NS, NU = 7, 8         # states VC, xa, x2, x3, w, z, EFD; inputs VTR, VTI, VT, ITR, ITI, IFD, VS, DVREF
NR = NS + NU + 15


@njit(inline="always", cache=True)
def _first_nonzero(a, b):
    """(the first nonzero of a, b; the other one) — the pole order of a two-pole block."""
    return (a, b) if a > 0.0 else (b, 0.0)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    G_ = g_new(NR, NS + NU)
    G = noref(G_)                        # models/scratch.py
    for k in range(x.shape[1]):
        vtr, vti, vt, itr, iti, ifd, vs, dvref = st_inputs(u, k)
        vc, xa, x2, x3, w, z, efd = x[0, k], x[1, k], x[2, k], x[3, k], x[4, k], x[5, k], x[6, k]
        tr, te, ka, kf = p[TR, k], p[TE, k], p[KA, k], p[KF, k]
        alo, ahi, rlo, rhi = p[VR2, k], p[VR1, k], p[VRMIN, k], p[VRMAX, k]
        elo, ehi = p[EFDMIN, k], p[EFDMAX, k]
        tp1, tp2 = _first_nonzero(p[TA2, k], p[TA4, k])
        tfa, tfb = _first_nonzero(p[TF1, k], p[TF2, k])
        # regulator chain
        vr = clip(x3, rlo, rhi)
        vf = kf / tfa * (w - z) if tfa > 0.0 else 0.0
        e = p[VREF, k] + dvref + vs - vc - vf
        kp_pi = ka * p[TA1, k]
        ya = kp_pi * e + xa
        raw_a = ka * e
        va = clip(ya, alo, ahi)
        r2 = p[TA3, k] / tp1 if tp1 > 0.0 else 0.0
        y2 = x2 + r2 * (va - x2) if tp1 > 0.0 else x2
        # source and exciter
        _, vb = source_vb(G, jac, 25, 26, NS, p[KP, k], 0.0, p[KI, k], 0.0, p[KC, k], np.inf,
                          vtr, vti, itr, iti, ifd)
        e0u = vr * vb
        e0 = clip(e0u, elo, ehi)
        vsat, dvsat = sat_product(efd, p[SA, k], p[SB, k])
        if flags & UPDATE:
            mode[0, k] = nonwindup_mode(ya, raw_a, alo, ahi)
        if flags & Y:
            y[0, k] = efd
            if jac:
                Yx[k, 0, 6] = 1.0
        if flags & F:
            free = 1.0 if mode[0, k] == 0.0 else 0.0
            f[0, k] = lag_res(vt, vc, tr)
            f[1, k] = raw_a * free
            f[2, k] = lag_res(va, x2, tp1)
            f[3, k] = lag_res(y2, x3, tp2)
            f[4, k] = lag_res(vr, w, tfb)
            f[5, k] = lag_res(w, z, tfa)
            f[6, k] = (e0 - p[KE, k] * efd - vsat) / te if te > 0.0 else e0 - efd
            zc[0, k] = pi_zc(ya, raw_a, alo, ahi, mode[0, k])
            zc[1, k] = band_zc(x3, rlo, rhi)
            zc[2, k] = band_zc(e0u, elo, ehi)
            if jac:
                # rows: 0-6 states, 7 VTR, 8 VTI, 9 VT, 10 ITR, 11 ITI, 12 IFD, 13 VS, 14 DVREF
                g_lin1(G, 15, inside(x3, rlo, rhi), 3)                          # VR
                if tfa > 0.0:                                                   # VF
                    g_lin2(G, 16, kf / tfa, 4, -kf / tfa, 5)
                else:
                    g_zero(G, 16)
                g_lin3(G, 17, 1.0, 13, 1.0, 14, -1.0, 0)                        # E
                g_lin2(G, 17, 1.0, 17, -1.0, 16)
                g_lin1(G, 18, free * ka, 17)                                    # f xa
                ins = inside(ya, alo, ahi)
                g_lin2(G, 19, ins * kp_pi, 17, ins, 1)                          # VA
                if tp1 > 0.0:
                    g_lin2(G, 20, 1.0 - r2, 2, r2, 19)                          # y2
                    g_lin2(G, 21, 1.0 / tp1, 19, -1.0 / tp1, 2)                 # f x2
                else:
                    g_lin1(G, 20, 1.0, 2)
                    g_lin2(G, 21, 1.0, 19, -1.0, 2)
                g_lag(G, 22, tp2, 20, 3)                                            # f x3
                g_lag(G, 23, tfb, 15, 4)                                            # f w
                g_lag(G, 24, tfa, 4, 5)                                             # f z
                # rows 25 VE, 26 VB: filled by source_vb
                ie = inside(e0u, elo, ehi)
                g_lin2(G, 27, ie * vb, 15, ie * vr, 26)                         # E0
                if te > 0.0:
                    g_lin2(G, 28, 1.0 / te, 27, -(p[KE, k] + dvsat) / te, 6)    # f EFD
                else:
                    g_lin2(G, 28, 1.0, 27, -1.0, 6)
                g_lag(G, 29, tr, 9, 0)                                              # f VC
                for s, row in ((0, 29), (1, 18), (2, 21), (3, 22), (4, 23), (5, 24), (6, 28)):
                    g_store(G, row, k, s, Jx, Ju)
    keep(G_)


def initialize(p, sig):
    efd, vt = sig["EFD"], sig["VT"]
    vs = sig.get("VS", np.zeros_like(vt))
    p[SA], p[SB] = two_point_saturation(p[E1], p[SE1], p[E2], p[SE2])
    pr = Problems("EXPIC1")
    vb = available_vb(pr, sig, p[KP], 0.0, p[KI], 0.0, p[KC])
    e0 = np.where(p[TE] > 0, p[KE] * efd + sat_product_np(efd, p[SA], p[SB]), efd)
    pr.outside("E0", e0, p[EFDMIN], p[EFDMAX], "EFDMIN, EFDMAX")
    vr = e0 / vb
    pr.outside("VR = E0/VB", vr, p[VRMIN], p[VRMAX], "VRMIN, VRMAX")
    pr.outside("VA = VR", vr, p[VR2], p[VR1], "VR2, VR1")
    pr.raise_if_any()
    p[VREF] = vt - vs
    return np.array([vt.copy(), vr, vr, vr, vr, vr, efd.copy()]), {}


def algebraic(p):
    tp1 = np.where(p[TA2] > 0, p[TA2], p[TA4])
    tp2 = np.where(p[TA2] > 0, p[TA4], 0.0)
    tfa = np.where(p[TF1] > 0, p[TF1], p[TF2])
    tfb = np.where(p[TF1] > 0, p[TF2], 0.0)
    z = np.zeros(p.shape[1], bool)
    return np.array([p[TR] == 0, z, tp1 == 0, tp2 == 0, tfb == 0, tfa == 0, p[TE] == 0])


def check(p):
    out = order_problems(p, [(VR2, VR1, "VR2", "VR1"), (VRMIN, VRMAX, "VRMIN", "VRMAX"),
                             (EFDMIN, EFDMAX, "EFDMIN", "EFDMAX")])
    for k in range(p.shape[1]):
        if not p[KA, k] > 0:
            out.append((k, "KA", f"KA = {p[KA, k]:g} must be positive (the PI integrates KA·error)"))
        if p[KF, k] != 0 and p[TF1, k] == 0 and p[TF2, k] == 0:
            out.append((k, "TF1", "KF != 0 with TF1 = TF2 = 0: the feedback KF·s would be a pure derivative"))
        out += saturation_problems(p, k, E1, SE1, E2, SE2)
    return out


FAMILY = Family(
    name="EXPIC1", role="exciter",
    params=params(
            "TR",
            Param("KA", "pu", "PI regulator gain", positive=True),
            Param("TA1", "s", "PI regulator lead time constant (KA(1 + sTA1)/s)", nonneg=True),
            Param("VR1", "pu", "PI output upper limit (non-windup)"),
            Param("VR2", "pu", "PI output lower limit (non-windup)"),
            Param("TA2", "s", "regulator filter first lag time constant", nonneg=True),
            Param("TA3", "s", "regulator filter lead time constant", nonneg=True),
            Param("TA4", "s", "regulator filter second lag time constant", nonneg=True),
            Param("VRMAX", "pu", "regulator output upper limit"),
            Param("VRMIN", "pu", "regulator output lower limit"),
            "KF",
            Param("TF1", "s", "rate-feedback first time constant", nonneg=True),
            Param("TF2", "s", "rate-feedback second time constant", nonneg=True),
            Param("EFDMAX", "pu", "exciter input (E0) upper limit"),
            Param("EFDMIN", "pu", "exciter input (E0) lower limit"),
            "KE",
            Param("TE", "s", "exciter time constant (0: EFD = E0)", nonneg=True),
            *SATURATION,
            Param("KP", "pu", "potential source gain (0 with KI = 0: VB = 1)", nonneg=True),
            "KI", "KC"),
    states=("VC", "xa", "x2", "x3", "w", "z", "EFD"),
    inputs=ST_INPUTS, outputs=("EFD",),
    derived=("VREF", "SA", "SB"), n_zc=3, kinks=(1, 2), nonwindup=(0,), n_modes=1,
    initialize=initialize, kernel=kernel, check=check, algebraic=algebraic,
    doc=__doc__, source="PSS/E Model Library EXPIC1; PowerSystems.jl PSS/E DYR mapping; OPAL-RT "
                        "ePHASORsim EXPIC1; GridKit EXPIC1 (PowerWorld diagram)")
