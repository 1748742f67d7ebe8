"""One kernel for the PSS/E rotating AC exciters with a rate feedback of the exciter field
current: ESAC1A, EXAC1 and EXAC2 (see their modules for the block diagrams). (Leading
underscore: not a model of its own.)

Each of those families keeps its parameters in its own DYR order and copies them, at
initialization, into a block of *canonical* rows at the end of ``p`` (its ``derived``
rows, ``CANON`` below), which is all the kernel reads. The general diagram::

    dVC/dt  = (VT - VC)/TR                                   (TR = 0: VC = VT)
    VFE     = KD·IFD + KE·VE + VE·SE(VE)
    VF      = sKF/(1 + sTF)·VFE      (state xf: VF = KF/TF·(VFE - xf), dxf/dt = (VFE - xf)/TF)
    VIN     = VREF + DVREF + VS - VC - VF
    VLL     = (1 + sTC)/(1 + sTB)·VIN                        (TB = 0: VLL = VIN)
    dVA/dt  = (KA·VLL - VA)/TA,  VA in [VAMIN, VAMAX] non-windup  (TA = 0: VA = clip(KA·VLL))
    VR      = clip(KB·min(VA - KH·VFE, KL·(VLR - VFE)), VRMIN, VRMAX)      (windup clip)
    dVE/dt  = (VR - VFE)/TE,     VE >= 0 non-windup
    EFD     = VE·FEX(KC·IFD/VE)

ESAC1A is KB = 1, KH = 0 and an open LV gate (KL = 1, VLR = 1e30); EXAC1 is that with
the static VR clip open (±1e30); EXAC2 uses all of it.

States VC, xll, VA, VE, xf. Modes: 0 the VA lag, 1 the VE floor. Switching functions:
0 VA limit, 1 VR clip, 2 VE floor, 3 the LV gate (KL branch minus VA branch).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, UPDATE, Y, Param
from pfscreen.models.blocks import band_zc, clip, inside, nonwindup_mode, nonwindup_zc
from pfscreen.models.exciters._ac_common import (SATURATION, g_lag, g_lin1, g_lin2, g_lin3, g_new, g_store,
                                                 g_zero, invert_rectifier, lag_res, order_problems, params,
                                                 Problems, rectified, sat_product, sat_product_np,
                                                 saturation_problems, two_point_saturation)
from pfscreen.models.scratch import keep, noref

CANON = ("C_TR", "C_TB", "C_TC", "C_KA", "C_TA", "C_VAMAX", "C_VAMIN", "C_VRMAX", "C_VRMIN",
         "C_TE", "C_KF", "C_TF", "C_KC", "C_KD", "C_KE", "C_KB", "C_KH", "C_KL", "C_VLR",
         "SA", "SB", "VREF")
(TR, TB, TC, KA, TA, VAMAX, VAMIN, VRMAX, VRMIN, TE, KF, TF, KC, KD, KE, KB, KH, KL, VLR,
 SA, SB, VREF) = range(len(CANON))
NC = len(CANON)
NS, NU = 5, 4                 # states VC, xll, VA, VE, xf; inputs VT, IFD, VS, DVREF
NR = NS + NU + 12
OPEN = 1e30                   # an open limit (a clip or gate that never acts)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    b = p.shape[0] - NC       # the canonical rows are the last NC rows of p
    G_ = g_new(NR, NS + NU)
    G = noref(G_)                        # models/scratch.py
    for k in range(x.shape[1]):
        vt, ifd, vs, dvref = u[0, k], u[1, k], u[2, k], u[3, k]
        tr, tb, ta, te, tf = p[b + TR, k], p[b + TB, k], p[b + TA, k], p[b + TE, k], p[b + TF, k]
        ka, kf, kb, kh, kl = p[b + KA, k], p[b + KF, k], p[b + KB, k], p[b + KH, k], p[b + KL, k]
        alo, ahi = p[b + VAMIN, k], p[b + VAMAX, k]
        rlo, rhi = p[b + VRMIN, k], p[b + VRMAX, k]
        npass = 2 if flags & UPDATE else 1
        for it in range(npass):
            vc, xll, va, ve, xf = x[0, k], x[1, k], x[2, k], x[3, k], x[4, k]
            vsat, dvsat = sat_product(ve, p[b + SA, k], p[b + SB, k])
            vfe = p[b + KD, k] * ifd + p[b + KE, k] * ve + vsat
            vf = kf / tf * (vfe - xf) if tf > 0.0 else 0.0
            vin = p[b + VREF, k] + dvref + vs - vc - vf
            r = p[b + TC, k] / tb if tb > 0.0 else 0.0
            vll = xll + r * (vin - xll) if tb > 0.0 else xll
            uu = ka * vll
            raw_a = (uu - va) / ta if ta > 0.0 else 0.0
            vh = va - kh * vfe
            vl = kl * (p[b + VLR, k] - vfe)
            low = vh <= vl
            g = vh if low else vl
            vr = clip(kb * g, rlo, rhi)
            raw_e = (vr - vfe) / te
            if it == 0 and npass == 2:
                if ta > 0.0:
                    mode[0, k] = nonwindup_mode(va, raw_a, alo, ahi)
                    if mode[0, k] != 0.0:
                        x[2, k] = ahi if mode[0, k] > 0 else alo
                else:
                    mode[0, k] = 0.0
                mode[1, k] = nonwindup_mode(ve, raw_e, 0.0, np.inf)
                if mode[1, k] != 0.0:
                    x[3, k] = 0.0
        efd, defd_ve, defd_ifd = rectified(ve, ifd, p[b + KC, k])
        if flags & Y:
            y[0, k] = efd
            if jac:
                Yx[k, 0, 3] = defd_ve
                Yu[k, 0, 1] = defd_ifd
        if flags & F:
            free_a = 1.0 if mode[0, k] == 0.0 else 0.0
            free_e = 1.0 if mode[1, k] == 0.0 else 0.0
            f[0, k] = lag_res(vt, vc, tr)
            f[1, k] = lag_res(vin, xll, tb)
            f[2, k] = raw_a * free_a if ta > 0.0 else clip(uu, alo, ahi) - va
            f[3, k] = raw_e * free_e
            f[4, k] = lag_res(vfe, xf, tf)
            zc[0, k] = nonwindup_zc(va, raw_a, alo, ahi, mode[0, k]) if ta > 0.0 else band_zc(uu, alo, ahi)
            zc[1, k] = band_zc(kb * g, rlo, rhi)
            zc[2, k] = nonwindup_zc(ve, raw_e, 0.0, np.inf, mode[1, k])
            zc[3, k] = vl - vh
            if jac:
                # rows: 0-4 states, 5 VT, 6 IFD, 7 VS, 8 DVREF; 9.. signals
                g_lin2(G, 9, p[b + KE, k] + dvsat, 3, p[b + KD, k], 6)           # VFE
                if tf > 0.0:
                    g_lin2(G, 10, kf / tf, 9, -kf / tf, 4)                       # VF
                else:
                    g_zero(G, 10)
                g_lin3(G, 11, 1.0, 7, 1.0, 8, -1.0, 0)                           # VIN
                g_lin2(G, 11, 1.0, 11, -1.0, 10)
                if tb > 0.0:
                    g_lin2(G, 12, 1.0 - r, 1, r, 11)                             # VLL
                    g_lin2(G, 13, 1.0 / tb, 11, -1.0 / tb, 1)                    # f xll
                else:
                    g_lin1(G, 12, 1.0, 1)
                    g_lin2(G, 13, 1.0, 11, -1.0, 1)
                if ta > 0.0:
                    g_lin2(G, 14, free_a * ka / ta, 12, -free_a / ta, 2)         # f VA
                else:
                    g_lin2(G, 14, inside(uu, alo, ahi) * ka, 12, -1.0, 2)
                if low:
                    g_lin2(G, 19, 1.0, 2, -kh, 9)                                # gate output
                else:
                    g_lin1(G, 19, -kl, 9)
                g_lin1(G, 15, inside(kb * g, rlo, rhi) * kb, 19)                 # VR
                g_lin2(G, 16, free_e / te, 15, -free_e / te, 9)                  # f VE
                g_lag(G, 17, tf, 9, 4)                                              # f xf
                g_lag(G, 18, tr, 5, 0)                                              # f VC
                for s, row in ((0, 18), (1, 13), (2, 14), (3, 16), (4, 17)):
                    g_store(G, row, k, s, Jx, Ju)
    keep(G_)


def initialize(p, sig, model, npar, sat_rows, va_label, va_names, vr_names):
    """States from EFD0, IFD0, VT (and VS). The family has filled the canonical rows (its
    ``fill``); this fills SA, SB and VREF. ``sat_rows`` = the family's rows of (E1,
    SE(E1), E2, SE(E2)); the names label the InitError messages (``vr_names`` None where
    the family has no static VR clip)."""
    assert p.shape[0] == npar + NC, (p.shape, npar)
    c = p[npar:]
    efd, ifd, vt = sig["EFD"], sig["IFD"], sig["VT"]
    vs = sig.get("VS", np.zeros_like(vt))
    c[SA], c[SB] = two_point_saturation(*(p[r] for r in sat_rows))
    pr = Problems(model)
    pr.where(~(efd > 0), lambda k: f"EFD0 = {efd[k]:.5g} pu: a rotating AC exciter with diode "
                                   "rectifiers delivers only EFD > 0")
    ve = invert_rectifier(efd, ifd, c[KC])
    ve = np.where(np.isfinite(ve), ve, 1.0)
    vfe = c[KD] * ifd + c[KE] * ve + sat_product_np(ve, c[SA], c[SB])
    if vr_names:
        pr.outside("VR = VFE", vfe, c[VRMIN], c[VRMAX], vr_names)
    gate = vfe / c[KB]
    va = gate + c[KH] * vfe
    pr.outside(va_label, va, c[VAMIN], c[VAMAX], va_names)
    vl = c[KL] * (c[VLR] - vfe)
    pr.where(~(vl > gate), lambda k: f"the exciter field current limiter is active at t = 0 "
                                     f"(KL·(VLR - VFE) = {vl[k]:.5g} below VR/KB = {gate[k]:.5g}): "
                                     "no equilibrium at the required EFD")
    pr.raise_if_any()
    vll = va / c[KA]
    c[VREF] = vt + vll - vs
    return np.array([vt.copy(), vll, va, ve, vfe.copy()]), {}


def algebraic(p):
    c = p[p.shape[0] - NC:]
    z = np.zeros(p.shape[1], bool)
    return np.array([c[TR] == 0, c[TB] == 0, c[TA] == 0, z, c[TF] == 0])


def check(p, npar, pairs, sat_rows):
    """Parameter problems of a family whose canonical rows are filled; ``pairs`` = (lo
    row, hi row, lo name, hi name) in the family's own rows."""
    out = order_problems(p, pairs)
    c = p[npar:]
    for k in range(p.shape[1]):
        if not c[TE, k] > 0:
            out.append((k, "TE", f"TE = {c[TE, k]:g} must be positive (the exciter is an integrator)"))
        if c[TF, k] == 0 and c[KF, k] != 0:
            out.append((k, "TF", "TF = 0 with KF != 0: the rate feedback sKF/(1 + sTF) would be a pure derivative"))
        if not c[KB, k] > 0:
            out.append((k, "KB", f"KB = {c[KB, k]:g} must be positive"))
        if not c[KA, k] > 0:
            out.append((k, "KA", f"KA = {c[KA, k]:g} must be positive"))
        out += saturation_problems(p, k, *sat_rows)
    return out


def fill(p, npar, rows, consts=()):
    """Copy a family's parameters into the canonical rows: ``rows`` maps canonical index ->
    the family's row, ``consts`` canonical index -> value (for what the family lacks)."""
    c = p[npar:]
    for ci, r in rows.items():
        c[ci] = p[r]
    for ci, v in dict(consts).items():
        c[ci] = v


def ac_params(amax, amin, amax_doc, amin_doc):
    """The first seven DYR parameters shared by ESAC1A, EXAC1 and EXAC2."""
    return params("TR",
                  Param("TB", "s", "lead-lag denominator (lag) time constant (0: bypassed)", nonneg=True),
                  Param("TC", "s", "lead-lag numerator (lead) time constant", nonneg=True),
                  Param("KA", "pu", "voltage-regulator gain", positive=True),
                  Param("TA", "s", "voltage-regulator time constant (0: algebraic)", nonneg=True),
                  Param(amax, "pu", amax_doc),
                  Param(amin, "pu", amin_doc))


def exciter_params():
    """TE ... SE(E2) as ESAC1A/EXAC1 order them (EXAC2 interleaves its own)."""
    return params(Param("TE", "s", "exciter time constant", positive=True),
                  "KF",
                  Param("TF", "s", "rate-feedback time constant (0 only with KF = 0)", nonneg=True),
                  "KC", "KD", "KE", *SATURATION)
