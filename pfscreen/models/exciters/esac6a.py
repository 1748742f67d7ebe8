"""ESAC6A: IEEE Type AC6A excitation system (alternator-rectifier with a system-supplied
electronic regulator), PSS/E's ESAC6A.

DYR record (23 values after ``bus 'ESAC6A' id``)::

    TR KA TA TK TB TC VAMAX VAMIN VRMAX VRMIN TE VFELIM KH VHMAX TH TJ KC KD KE E1 SE(E1) E2 SE(E2)

Block diagram as equations (pu; EFD and IFD = XADIFD in the machine's field base)::

    dVC/dt  = (VT - VC)/TR                                   (TR = 0: VC = VT)
    VERR    = VREF + DVREF + VS - VC
    V1      = KA·(1 + sTK)/(1 + sTA)·VERR     (state xa: V1 = xa + TK/TA·(KA·VERR - xa);
                                               TA = 0: V1 = KA·VERR)
    VA      = clip(V1, VAMIN, VAMAX)                         windup clip
    VLL     = (1 + sTC)/(1 + sTB)·VA                         (TB = 0: VLL = VA)
    VFE     = KD·IFD + KE·VE + VE·SE(VE)
    VH      = clip(KH·(1 + sTJ)/(1 + sTH)·(VFE - VFELIM), 0, VHMAX)
                                                (state xh; TH = 0: no lead-lag; KH = 0: VH = 0)
    VR      = clip(VLL - VH, VT·VRMIN, VT·VRMAX)             windup clip, limits ∝ VT
    dVE/dt  = (VR - VFE)/TE,     VE >= 0  NON-WINDUP
    EFD     = VE·FEX(KC·IFD/VE)

States VC, xa, xll, xh, VE. VREF is chosen at initialization; DVREF and VS add to it at
the summing junction (the HV gate with VUEL is open). The regulator's limits are
proportional to the terminal voltage VT (the regulator is supplied from the terminals),
as in IEEE 421.5 AC6A and OPAL-RT's ePHASORsim ESAC6A (``VariableLimiter`` fed with
VT·VRMAX, VT·VRMIN).

Sources disagree on the VA limit: GridKit's AC6A (drawn from PowerWorld's diagram)
clips the output of the first block KA(1 + sTK)/(1 + sTA), as IEEE 421.5 places VAMAX/VAMIN;
OPAL-RT puts a non-windup limit on the second (TC/TB) lead-lag instead. A non-windup
limit on a lead-lag has no unique meaning; we follow the IEEE placement with a plain clip
of the first block's output. The field current limiter: IEEE draws KH(1 + sTJ)/(1 + sTH)
with the [0, VHMAX] limit on its output (followed here); OPAL-RT limits before the lead-lag.
Both choices are marked as unsure in the report.

Zero time constants: TR, TA, TB, TH may be 0 (the state becomes algebraic: xa, xll, xh
track their inputs; the lead-lag is bypassed whatever TK, TC or TJ). TE must be > 0.

Parameter order: PowerSystems.jl's PSS/E DYR mapping (ESAC6A: Tr Ka Ta Tk Tb Tc
Va_lim(7, 8) Vr_lim(9, 10) Te VFE_lim Kh VH_max Th Tj Kc Kd Ke E_sat(20, 22) Se(21, 23));
InterPSS's DYR reader ("ESAC6A: IBUS MODEL ID Tr Ka Ta Tk Tb Tc VaMax VaMin VrMax VrMin
Te VfeLim Kh VhMax Th Tj Kc Kd Ke E1 SE1 E2 SE2"); PowerWorld's ESAC6A parameter table
(the same 23, then an optional SPDMLT that PSS/E's record does not have); OPAL-RT's
ePHASORsim ESAC6A. All agree.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, UPDATE, Y, Family, Param, limit_fix
from pfscreen.models.blocks import band_zc, clip, inside, nonwindup_mode, nonwindup_zc
from pfscreen.models.exciters._ac_common import (SATURATION, g_lag, g_lin1, g_lin2, g_new, g_store, g_zero,
                                                 invert_rectifier, lag_res, order_problems, params, Problems,
                                                 rectified, sat_product, sat_product_np, saturation_problems,
                                                 two_point_saturation)
from pfscreen.models.scratch import keep, noref

(TR, KA, TA, TK, TB, TC, VAMAX, VAMIN, VRMAX, VRMIN, TE, VFELIM, KH, VHMAX, TH, TJ, KC, KD,
 KE, E1, SE1, E2, SE2, VREF, SA, SB) = range(26)
NS, NU = 5, 4                 # states VC, xa, xll, xh, VE; inputs VT, IFD, VS, DVREF
NR = NS + NU + 13


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    G_ = g_new(NR, NS + NU)
    G = noref(G_)                        # models/scratch.py
    for k in range(x.shape[1]):
        vt, ifd, vs, dvref = u[0, k], u[1, k], u[2, k], u[3, k]
        tr, ta, tb, th, te = p[TR, k], p[TA, k], p[TB, k], p[TH, k], p[TE, k]
        ka, kh = p[KA, k], p[KH, k]
        alo, ahi = p[VAMIN, k], p[VAMAX, k]
        rlo, rhi = vt * p[VRMIN, k], vt * p[VRMAX, k]
        npass = 2 if flags & UPDATE else 1
        for it in range(npass):
            vc, xa, xll, xh, ve = x[0, k], x[1, k], x[2, k], x[3, k], x[4, k]
            verr = p[VREF, k] + dvref + vs - vc
            ua = ka * verr
            ra = p[TK, k] / ta if ta > 0.0 else 0.0
            v1 = xa + ra * (ua - xa) if ta > 0.0 else xa
            va = clip(v1, alo, ahi)
            rb = p[TC, k] / tb if tb > 0.0 else 0.0
            vll = xll + rb * (va - xll) if tb > 0.0 else xll
            vsat, dvsat = sat_product(ve, p[SA, k], p[SB, k])
            vfe = p[KD, k] * ifd + p[KE, k] * ve + vsat
            uh = kh * (vfe - p[VFELIM, k])
            rh = p[TJ, k] / th if th > 0.0 else 0.0
            yh = xh + rh * (uh - xh) if th > 0.0 else xh
            vh = clip(yh, 0.0, p[VHMAX, k]) if kh != 0.0 else 0.0
            vr = clip(vll - vh, rlo, rhi)
            raw_e = (vr - vfe) / te
            if it == 0 and npass == 2:
                mode[0, k] = nonwindup_mode(ve, raw_e, 0.0, np.inf)
                if mode[0, k] != 0.0:
                    x[4, k] = 0.0
        efd, defd_ve, defd_ifd = rectified(ve, ifd, p[KC, k])
        if flags & Y:
            y[0, k] = efd
            if jac:
                Yx[k, 0, 4] = defd_ve
                Yu[k, 0, 1] = defd_ifd
        if flags & F:
            free_e = 1.0 if mode[0, k] == 0.0 else 0.0
            f[0, k] = lag_res(vt, vc, tr)
            f[1, k] = lag_res(ua, xa, ta)
            f[2, k] = lag_res(va, xll, tb)
            f[3, k] = lag_res(uh, xh, th)
            f[4, k] = raw_e * free_e
            zc[0, k] = band_zc(v1, alo, ahi)
            zc[1, k] = band_zc(yh, 0.0, p[VHMAX, k]) if kh != 0.0 else 1.0
            zc[2, k] = band_zc(vll - vh, rlo, rhi)
            zc[3, k] = nonwindup_zc(ve, raw_e, 0.0, np.inf, mode[0, k])
            if jac:
                # rows: 0-4 states, 5 VT, 6 IFD, 7 VS, 8 DVREF; 9.. signals
                g_lin2(G, 9, 1.0, 7, 1.0, 8)                                    # VERR
                g_lin2(G, 9, 1.0, 9, -1.0, 0)
                if ta > 0.0:
                    g_lin2(G, 10, 1.0 - ra, 1, ra * ka, 9)                      # V1
                    g_lin2(G, 11, ka / ta, 9, -1.0 / ta, 1)                     # f xa
                else:
                    g_lin1(G, 10, 1.0, 1)
                    g_lin2(G, 11, ka, 9, -1.0, 1)
                g_lin1(G, 12, inside(v1, alo, ahi), 10)                         # VA
                if tb > 0.0:
                    g_lin2(G, 13, 1.0 - rb, 2, rb, 12)                          # VLL
                    g_lin2(G, 14, 1.0 / tb, 12, -1.0 / tb, 2)                   # f xll
                else:
                    g_lin1(G, 13, 1.0, 2)
                    g_lin2(G, 14, 1.0, 12, -1.0, 2)
                g_lin2(G, 15, p[KE, k] + dvsat, 4, p[KD, k], 6)                 # VFE
                if th > 0.0:                                                    # yh, f xh
                    g_lin2(G, 16, 1.0 - rh, 3, rh * kh, 15)
                    g_lin2(G, 17, kh / th, 15, -1.0 / th, 3)
                else:
                    g_lin1(G, 16, 1.0, 3)
                    g_lin2(G, 17, kh, 15, -1.0, 3)
                if kh != 0.0:
                    g_lin1(G, 18, inside(yh, 0.0, p[VHMAX, k]), 16)             # VH
                else:
                    g_zero(G, 18)
                g_lin2(G, 19, 1.0, 13, -1.0, 18)                                # VR
                ins = inside(vll - vh, rlo, rhi)
                g_lin1(G, 19, ins, 19)
                if ins == 0.0:                                                  # VR at VT·limit
                    G[19, 5] = p[VRMAX, k] if vll - vh >= rhi else p[VRMIN, k]
                g_lin2(G, 20, free_e / te, 19, -free_e / te, 15)                # f VE
                g_lag(G, 21, tr, 5, 0)                                              # f VC
                for s, row in ((0, 21), (1, 11), (2, 14), (3, 17), (4, 20)):
                    g_store(G, row, k, s, Jx, Ju)
    keep(G_)


def initialize(p, sig):
    efd, ifd, vt = sig["EFD"], sig["IFD"], sig["VT"]
    vs = sig.get("VS", np.zeros_like(vt))
    p[SA], p[SB] = two_point_saturation(p[E1], p[SE1], p[E2], p[SE2])
    pr = Problems("ESAC6A")
    pr.where(~(efd > 0), lambda k: f"EFD0 = {efd[k]:.5g} pu: a rotating AC exciter with diode "
                                   "rectifiers delivers only EFD > 0")
    ve = invert_rectifier(efd, ifd, p[KC])
    ve = np.where(np.isfinite(ve), ve, 1.0)
    vfe = p[KD] * ifd + p[KE] * ve + sat_product_np(ve, p[SA], p[SB])
    pr.outside("VR = VFE", vfe, vt * p[VRMIN], vt * p[VRMAX], "VT·VRMIN, VT·VRMAX",
               fix=lambda k: limit_fix(vfe[k] / vt[k], p[VRMIN, k], p[VRMAX, k], "VRMIN, VRMAX"))
    uh = p[KH] * (vfe - p[VFELIM])
    vh = np.where(p[KH] != 0, np.clip(uh, 0.0, np.maximum(p[VHMAX], 0.0)), 0.0)
    va = vfe + vh
    pr.outside("VA = VFE + VH", va, p[VAMIN], p[VAMAX], "VAMIN, VAMAX")
    pr.raise_if_any()
    p[VREF] = vt + va / p[KA] - vs
    return np.array([vt.copy(), va.copy(), va.copy(), uh, ve]), {}


def algebraic(p):
    z = np.zeros(p.shape[1], bool)
    return np.array([p[TR] == 0, p[TA] == 0, p[TB] == 0, p[TH] == 0, z])


def check(p):
    out = order_problems(p, [(VAMIN, VAMAX, "VAMIN", "VAMAX"), (VRMIN, VRMAX, "VRMIN", "VRMAX")])
    for k in range(p.shape[1]):
        if not p[KA, k] > 0:
            out.append((k, "KA", f"KA = {p[KA, k]:g} must be positive"))
        if not p[TE, k] > 0:
            out.append((k, "TE", f"TE = {p[TE, k]:g} must be positive (the exciter is an integrator)"))
        if p[KH, k] != 0 and not p[VHMAX, k] > 0:
            out.append((k, "VHMAX", f"VHMAX = {p[VHMAX, k]:g} must be positive when KH != 0"))
        out += saturation_problems(p, k, E1, SE1, E2, SE2)
    return out


FAMILY = Family(
    name="ESAC6A", role="exciter",
    params=params(
            "TR",
            Param("KA", "pu", "voltage-regulator gain", positive=True),
            Param("TA", "s", "regulator lag time constant (0: no lead-lag)", nonneg=True),
            Param("TK", "s", "regulator lead time constant", nonneg=True),
            Param("TB", "s", "second lead-lag denominator (lag) time constant (0: bypassed)", nonneg=True),
            Param("TC", "s", "second lead-lag numerator (lead) time constant", nonneg=True),
            Param("VAMAX", "pu", "regulator (VA) upper limit"),
            Param("VAMIN", "pu", "regulator (VA) lower limit"),
            Param("VRMAX", "pu", "exciter input upper limit, multiplied by VT"),
            Param("VRMIN", "pu", "exciter input lower limit, multiplied by VT"),
            Param("TE", "s", "exciter time constant", positive=True),
            Param("VFELIM", "pu", "exciter field current limit reference"),
            Param("KH", "pu", "exciter field current limiter gain", nonneg=True),
            Param("VHMAX", "pu", "exciter field current limiter maximum output"),
            Param("TH", "s", "field current limiter lag time constant (0: no lead-lag)", nonneg=True),
            Param("TJ", "s", "field current limiter lead time constant", nonneg=True),
            "KC", "KD", "KE", *SATURATION),
    states=("VC", "xa", "xll", "xh", "VE"),
    inputs=("VT", "IFD", "VS", "DVREF"), outputs=("EFD",), feedthrough=("IFD",),
    derived=("VREF", "SA", "SB"), n_zc=4, kinks=(0, 1, 2), nonwindup=(3,), n_modes=1,
    initialize=initialize, kernel=kernel, check=check, algebraic=algebraic,
    doc=__doc__, source="PSS/E Model Library ESAC6A (IEEE Std 421.5 AC6A); PowerSystems.jl PSS/E DYR "
                        "mapping; InterPSS DYR reader; OPAL-RT ePHASORsim ESAC6A; GridKit AC6A")
