"""GGOV1: PSS/E's GE general-purpose governor/turbine (gas, aero-derivative, diesel units).

DYR record (2 integer codes, then 33 constants)::

    IBUS 'GGOV1' ID  Rselect Flag  R Tpelec maxerr minerr Kpgov Kigov Kdgov Tdgov vmax vmin
                     Tact Kturb wfnl Tb Tc Teng Tfload Kpload Kiload Ldref Dm ropen rclose
                     Kimw Aset Ka Ta Trate db Tsa Tsb Rup Rdown /

(35 values, as the 367 ACTIVSg2000 records; PowerSystems.jl's mapping reads the same
order. PSLF's ggov1 differs: Flag after Tc, Pmwset a parameter. In PSS/E Pmwset is a
variable set at initialization.)

Bases. Internal powers are per unit of Trate (MW; MBASE when Trate = 0): PELEC_g =
PE·MBASE/Trate, PM = Pmech_g·Trate/MBASE, DPREF_g = DPREF·MBASE/Trate. Δω = OMEGA - 1.

Governor (PID with droop):
    pelec_m = PELEC_g/(1 + s Tpelec)                                        state 0
    fb      = pelec_m (Rselect = 1), valve stroke xact (-1), governor output fsr (-2), 0 (0)
    err     = Pref + c·DPREF_g + xmw - Δω - R·fb,   c = R (Rselect 1), R/Kturb (-1, -2), 0 (0)
    e       = clip(deadband(err, db), minerr, maxerr)                     (windup clip)
    D       = Kdgov s/(1 + s Tdgov) · e                                    state 1 (xd)
    fsrn    = Kpgov·e + xi + D
    dxi/dt  = (Kigov/Kpgov)(fsr - xi)   (Kpgov != 0: GE's reset form, xi follows the LV
              gate output, so an unselected governor does not wind up); Kigov·e (Kpgov = 0)
    dxmw/dt = Kimw (Pmwset + DPREF_g - pelec_m),  xmw in [-1.1 R, 1.1 R]  (non-windup)    state 7
Load (temperature) limiter:
    wf      = xact·(1 + Δω) (Flag = 1) or xact (Flag = 0)                 fuel flow
    texm    = (1 + s Tsa)/(1 + s Tsb) · 1/(1 + s Tfload) · wf·(1 + Δω)^Dm (Dm < 0 only)  states 9, 5
    fsrt    = min(1, Kpload (Ldref/Kturb + wfnl - texm) + xli)            (windup clip at 1)
    dxli/dt = (Kiload/Kpload)(fsr - xli)   (reset form, Kpload != 0); Kiload (tlim - texm)
              with xli <= 1 non-windup when Kpload = 0                    state 6
Acceleration limiter (Ka > 0 and Ta > 0; otherwise off):
    acc     = s/(1 + s Ta) · Δω                                           state 8 (xa)
    fsra    = fsr(t - DELT) + Ka·DELT·(Aset - acc)
  PSS/E evaluates this with the previous step's gate output; here fsr(t - DELT) is the state
  xfsr, a lag of fsr with time constant DELT = 0.005 s (the time step of the shipped PSS/E
  references). When selected, d(fsr)/dt = Ka (Aset - acc): the limiter caps the rate at which
  the fuel demand may rise, and closes the valve when the unit accelerates faster than Aset.
Low value gate and actuator:
    fsr     = clip(min(fsrn, fsrt, fsra), vmin, vmax)                     (windup clip)
    dxact/dt= clip((fsr - xact)/Tact, rclose, ropen)                     state 3 (windup rate clip)
Turbine:
    Pt      = Kturb (wf - wfnl) · e^(-s Teng)   (first-order Padé (1 - s Teng/2)/(1 + s Teng/2),
              state 10; PSS/E uses a true delay line; exact when Teng = 0, as in all shipped records)
    Pmech_g = (1 + s Tc)/(1 + s Tb) · Pt - Dm·Δω (Dm > 0 only)            state 4 (xll)

Rup/Rdown (rate limits on load-reference changes) are read and not applied (±99 pu/s in
every shipped record; the only reference change here is DPREF). The states 0..9 are PSS/E's
(K .. K+9); 10 (Padé) and 11 (fsr memory) are ours.

Reference. At OMEGA = 1: fsr0 = xact0 = Pmech_g0/Kturb + wfnl (must lie in [vmin, vmax]),
xi0 = xli0 = xfsr0 = fsr0, pelec_m0 = Pmwset = PELEC_g0, xmw0 = 0 and Pref (derived) =
R·fb0 so that err = 0. DPREF enters through Pref (scaled by the droop loop so that in
steady state Pmech_g rises by DPREF_g for Rselect = 1, -1, -2) and through Pmwset (so that a
supervisory load controller, Kimw != 0, settles at the same new power). With Rselect = 0
(isochronous) there is no droop: DPREF then acts only through Pmwset. InitError when fsr0 is
outside [vmin, vmax], when the load limiter would be in control at t = 0 (exhaust
temperature above Ldref's limit, or fsr0 > 1) or when Aset < 0 with the acceleration
limiter on.

Sources: PSS/E Model Library (GGOV1, state list); GridPACK ``ggov1.cpp`` (reset-form
integrators, Trate base, Rselect -1 = valve stroke, -2 = governor output, Dm handling);
OpenIPSL PSSE.TG.GGOV1 (structure, Ka·DELT acceleration limiter, Pref = R·Pe0). OpenIPSL
integrates the load limiter's PI plainly (it has no equilibrium unless texm = tlim), so we
follow GridPACK's reset form there; the two agree while the governor is selected and
Kdgov = 0 (every shipped record).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, UPDATE, Y, Family, InitError, Param
from pfscreen.models.blocks import band_zc, inside, nonwindup_mode, nonwindup_zc
from pfscreen.models.governors.common import (deadband, inv_t, ll_ratio, negative, ordered, problems,
                                              require_within, scatter, zero_tc)
from pfscreen.models.scratch import keep, noref

(RSELECT, FLAG, R, TPELEC, MAXERR, MINERR, KPGOV, KIGOV, KDGOV, TDGOV, VMAX, VMIN, TACT, KTURB, WFNL,
 TB, TC, TENG, TFLOAD, KPLOAD, KILOAD, LDREF, DM, ROPEN, RCLOSE, KIMW, ASET, KA, TA, TRATE, DB, TSA,
 TSB, RUP, RDOWN, MBASE, PREF, PMWSET) = range(38)

NS, NI = 12, 3
NV = NS + NI
DELT = 0.005          # s: the step PSS/E's acceleration limiter assumes (see the module doc)
BIG = 1e30


@njit(inline="always", cache=True)
def _limiter_on(p, k):
    return p[KA, k] > 0.0 and p[TA, k] > 0.0


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    ev_ = np.zeros((NV, NV))
    ev = noref(ev_)                      # models/scratch.py
    for j in range(NV):
        ev[j, j] = 1.0
    rows_ = np.zeros((NS, NV))
    rows = noref(rows_)
    for k in range(x.shape[1]):
        trate = p[TRATE, k]
        ratio = p[MBASE, k] / trate if trate > 0.0 else 1.0
        dw = u[0, k] - 1.0
        pe_g = u[1, k] * ratio
        dp_g = u[2, k] * ratio
        R_ = p[R, k]
        kturb = p[KTURB, k]
        tlim = p[LDREF, k] / kturb + p[WFNL, k]
        kp, kpl = p[KPGOV, k], p[KPLOAD, k]
        lim7 = 1.1 * abs(R_)
        # ---- step start: the two non-windup integrators (their raw rates do not depend on them)
        raw7 = p[KIMW, k] * (p[PMWSET, k] + dp_g - x[0, k])
        raw6 = p[KILOAD, k] * (tlim - x[5, k])
        if flags & UPDATE:
            m = nonwindup_mode(x[7, k], raw7, -lim7, lim7) if p[KIMW, k] != 0.0 else 0.0
            mode[0, k] = m
            if m != 0.0:
                x[7, k] = lim7 if m > 0 else -lim7
            m = nonwindup_mode(x[6, k], raw6, -BIG, 1.0) if kpl == 0.0 else 0.0
            mode[1, k] = m
            if m != 0.0:
                x[6, k] = 1.0
        pelec_m, xd, xi, xact, xll, texm, xli, xmw, xa, xts, xeng, xfsr = (
            x[0, k], x[1, k], x[2, k], x[3, k], x[4, k], x[5, k], x[6, k], x[7, k], x[8, k], x[9, k],
            x[10, k], x[11, k])
        rsel = p[RSELECT, k]
        # ---- governor
        if rsel == 1.0:
            fb, jfb, csel = pelec_m, 0, R_
        elif rsel == -1.0:
            fb, jfb, csel = xact, 3, R_ / kturb
        elif rsel == -2.0:
            fb, jfb, csel = xfsr, 11, R_ / kturb
        else:
            fb, jfb, csel = 0.0, -1, 0.0
        err = p[PREF, k] + csel * dp_g + xmw - dw - R_ * fb
        e1, s1 = deadband(err, p[DB, k])
        e2 = min(p[MAXERR, k], max(p[MINERR, k], e1))
        s2 = s1 * inside(e1, p[MINERR, k], p[MAXERR, k])
        tdg = p[TDGOV, k]
        kdt = p[KDGOV, k] / tdg if tdg > 0.0 else 0.0
        dterm = kdt * (e2 - xd)
        fsrn = kp * e2 + xi + dterm
        # ---- load limiter
        fsrt_raw = (kpl * (tlim - texm) + xli) if kpl != 0.0 else xli
        fsrt = min(1.0, fsrt_raw)
        # ---- acceleration limiter
        acc_on = _limiter_on(p, k)
        if acc_on:
            acc = (dw - xa) / p[TA, k]
            fsra = xfsr + p[KA, k] * DELT * (p[ASET, k] - acc)
        else:
            acc = 0.0
            fsra = BIG
        # ---- low value gate
        sel = 0
        lv = fsrn
        if fsrt < lv:
            sel, lv = 1, fsrt
        if fsra < lv:
            sel, lv = 2, fsra
        vlo, vhi = p[VMIN, k], p[VMAX, k]
        fsr = min(vhi, max(vlo, lv))
        sv = inside(lv, vlo, vhi)
        # ---- turbine
        fl = p[FLAG, k] == 1.0
        wf = xact * (1.0 + dw) if fl else xact
        ut = kturb * (wf - p[WFNL, k])
        teng = p[TENG, k]
        pd = 2.0 * xeng - ut if teng > 0.0 else xeng
        rtb = ll_ratio(p[TC, k], p[TB, k])
        llout = xll + rtb * (pd - xll)
        dm = p[DM, k]
        dmp = dm if dm > 0.0 else 0.0
        if dm < 0.0:
            spd = (1.0 + dw) ** dm
            wt = wf * spd
        else:
            spd = 1.0
            wt = wf
        rts = ll_ratio(p[TSA, k], p[TSB, k])
        lt = xts + rts * (wt - xts)
        tact = p[TACT, k]
        arate = (fsr - xact) / tact if tact > 0.0 else 0.0

        i0, i1, i4, i5, i9 = (inv_t(p[TPELEC, k]), inv_t(tdg), inv_t(p[TB, k]), inv_t(p[TFLOAD, k]),
                              inv_t(p[TSB, k]))
        free6 = 1.0 if mode[1, k] == 0.0 else 0.0
        free7 = 1.0 if mode[0, k] == 0.0 else 0.0
        if flags & Y:
            y[0, k] = (llout - dmp * dw) / ratio
        if flags & F:
            f[0, k] = (pe_g - pelec_m) * i0
            f[1, k] = (e2 - xd) * i1
            f[2, k] = (p[KIGOV, k] / kp) * (fsr - xi) if kp != 0.0 else p[KIGOV, k] * e2
            if tact > 0.0:
                f[3, k] = min(p[ROPEN, k], max(p[RCLOSE, k], arate))
            else:
                f[3, k] = fsr - xact
            f[4, k] = (pd - xll) * i4
            f[5, k] = (lt - texm) * i5
            f[6, k] = (p[KILOAD, k] / kpl) * (fsr - xli) if kpl != 0.0 else raw6 * free6
            f[7, k] = raw7 * free7
            f[8, k] = (dw - xa) * inv_t(p[TA, k])
            f[9, k] = (wt - xts) * i9
            f[10, k] = (ut - xeng) * (2.0 / teng) if teng > 0.0 else ut - xeng
            f[11, k] = (fsr - xfsr) / DELT
            zc[0, k] = nonwindup_zc(xmw, raw7, -lim7, lim7, mode[0, k]) if p[KIMW, k] != 0.0 else 1.0
            zc[1, k] = nonwindup_zc(xli, raw6, -BIG, 1.0, mode[1, k]) if kpl == 0.0 else 1.0
            zc[2, k] = abs(err) - p[DB, k] if p[DB, k] > 0.0 else 1.0
            zc[3, k] = band_zc(e1, p[MINERR, k], p[MAXERR, k])
            zc[4, k] = 1.0 - fsrt_raw
            zc[5, k] = fsrn - fsrt
            zc[6, k] = fsrn - fsra if acc_on else 1.0
            zc[7, k] = fsrt - fsra if acc_on else 1.0
            zc[8, k] = band_zc(lv, vlo, vhi)
            zc[9, k] = band_zc(arate, p[RCLOSE, k], p[ROPEN, k]) if tact > 0.0 else 1.0

        if jac:
            # gradients over (states 0..11, OMEGA, PE, DPREF), one column j at a time (scalar
            # loops instead of array expressions: the same numbers, a fraction of the compile
            # time); ev[r, j] is the gradient of state/input r
            c_acc = p[KA, k] * DELT / p[TA, k] if sel == 2 else 0.0
            c_wt = wf * dm * (1.0 + dw) ** (dm - 1.0) if dm < 0.0 else 0.0
            c2 = p[KIGOV, k] / kp if kp != 0.0 else 0.0
            c3 = inside(arate, p[RCLOSE, k], p[ROPEN, k]) / tact if tact > 0.0 else 1.0
            c6 = p[KILOAD, k] / kpl if kpl != 0.0 else free6 * p[KILOAD, k] * -1.0
            c7 = free7 * p[KIMW, k]
            c8 = inv_t(p[TA, k])
            c10 = (2.0 / teng) if teng > 0.0 else 1.0
            for j in range(NV):
                g_dw = ev[12, j]
                g_err = ev[7, j] - g_dw + (csel * ratio) * ev[14, j]
                if jfb >= 0:
                    g_err = g_err - R_ * ev[jfb, j]
                g_e2 = s2 * g_err
                g_fsrn = kp * g_e2 + ev[2, j] + kdt * (g_e2 - ev[1, j])
                g_fsrt = 0.0
                if fsrt_raw < 1.0:
                    g_fsrt = (-kpl) * ev[5, j] + ev[6, j] if kpl != 0.0 else ev[6, j]
                if sel == 0:
                    g_lv = g_fsrn
                elif sel == 1:
                    g_lv = g_fsrt
                else:
                    g_lv = ev[11, j] - c_acc * (g_dw - ev[8, j])
                g_fsr = sv * g_lv
                g_wf = ((1.0 + dw) * ev[3, j] + xact * g_dw) if fl else ev[3, j]
                g_ut = kturb * g_wf
                g_pd = (2.0 * ev[10, j] - g_ut) if teng > 0.0 else ev[10, j]
                g_ll = ev[4, j] + rtb * (g_pd - ev[4, j])
                g_wt = spd * g_wf + c_wt * g_dw if dm < 0.0 else g_wf
                g_lt = ev[9, j] + rts * (g_wt - ev[9, j])
                rows[0, j] = i0 * (ratio * ev[13, j] - ev[0, j])
                rows[1, j] = i1 * (g_e2 - ev[1, j])
                rows[2, j] = c2 * (g_fsr - ev[2, j]) if kp != 0.0 else p[KIGOV, k] * g_e2
                rows[3, j] = c3 * (g_fsr - ev[3, j]) if tact > 0.0 else g_fsr - ev[3, j]
                rows[4, j] = i4 * (g_pd - ev[4, j])
                rows[5, j] = i5 * (g_lt - ev[5, j])
                rows[6, j] = c6 * (g_fsr - ev[6, j]) if kpl != 0.0 else c6 * ev[5, j]
                rows[7, j] = c7 * (ratio * ev[14, j] - ev[0, j])
                rows[8, j] = c8 * (g_dw - ev[8, j])
                rows[9, j] = i9 * (g_wt - ev[9, j])
                rows[10, j] = c10 * (g_ut - ev[10, j])
                rows[11, j] = (g_fsr - ev[11, j]) / DELT
                if flags & Y:
                    g_pm = (g_ll - dmp * g_dw) / ratio
                    if j < NS:
                        Yx[k, 0, j] = g_pm
                    elif j == NS:
                        Yu[k, 0, 0] = g_pm
            if flags & F:
                scatter(k, rows, NS, NI, Jx, Ju)
    keep((ev_, rows_))


def initialize(p, sig):
    pm0 = np.asarray(sig["PM"], float)
    if "PE" in sig:
        pe0 = np.asarray(sig["PE"], float)
    else:
        pe0 = sig["VTR"] * sig["ITR"] + sig["VTI"] * sig["ITI"]
    n = len(pm0)
    ratio = np.where(p[TRATE] > 0, p[MBASE] / np.where(p[TRATE] > 0, p[TRATE], 1.0), 1.0)
    pm_g, pe_g = pm0 * ratio, pe0 * ratio
    fsr0 = pm_g / p[KTURB] + p[WFNL]
    require_within(fsr0, p[VMIN], p[VMAX], "the fuel demand Pmech/Kturb + wfnl the dispatch needs",
                   unit="pu (Trate)", names="vmin, vmax")
    tlim = p[LDREF] / p[KTURB] + p[WFNL]
    wt0 = fsr0                                          # (1 + Δω)^Dm = 1 at OMEGA = 1
    tol = 1e-9 * np.maximum(1.0, np.abs(fsr0))
    probs = []
    for k in range(n):
        if tlim[k] < wt0[k] - tol[k]:
            probs.append((k, f"the load limiter is in control at t = 0: the fuel flow {wt0[k]:.4g} exceeds "
                             f"Ldref/Kturb + wfnl = {tlim[k]:.4g} (pu Trate): no equilibrium at this dispatch",
                          {"Ldref": float((wt0[k] - p[WFNL, k]) * p[KTURB, k])}))
        elif fsr0[k] > 1.0 + tol[k]:
            # the turbine rating Trate is below the dispatch: raising it to the dispatch is the fix
            probs.append((k, f"the fuel demand {fsr0[k]:.4g} exceeds the load limiter's ceiling 1.0: "
                             "no equilibrium at this dispatch (the turbine rating Trate is below it)",
                          {"Trate": float(pm0[k] * p[MBASE, k] / ((1.0 - p[WFNL, k]) * p[KTURB, k]))}))
        elif p[KA, k] > 0 and p[TA, k] > 0 and p[ASET, k] < 0:
            probs.append((k, f"Aset = {p[ASET, k]:g} < 0: the acceleration limiter closes the valve at rest"))
    if probs:
        raise InitError(probs)
    rsel = p[RSELECT]
    fb0 = np.where(rsel == 1, pe_g, np.where(rsel < 0, fsr0, 0.0))
    p[PREF] = p[R] * fb0
    p[PMWSET] = pe_g
    z = np.zeros(n)
    xli0 = np.where((p[KPLOAD] == 0) & (tlim > wt0 + tol), 1.0, fsr0)
    x0 = np.array([pe_g, z, fsr0, fsr0, pm_g, wt0, xli0, z, z, wt0, pm_g, fsr0])
    return x0, {}


def algebraic(p):
    return zero_tc(p, [TPELEC, TDGOV, None, TACT, TB, TFLOAD, None, None, TA, TSB, TENG, None])


def check(p):
    out = []
    out += problems(p, ~np.isin(p[RSELECT], (1.0, 0.0, -1.0, -2.0)), "Rselect",
                    lambda k: f"Rselect = {p[RSELECT, k]:g} must be 1 (electrical power), 0 (isochronous), "
                              "-1 (valve stroke) or -2 (governor output)")
    out += problems(p, ~np.isin(p[FLAG], (0.0, 1.0)), "Flag", lambda k: f"Flag = {p[FLAG, k]:g} must be 0 or 1")
    out += problems(p, p[KTURB] == 0.0, "Kturb", "Kturb = 0: the turbine delivers no power")
    out += problems(p, p[R] < 0.0, "R", lambda k: f"R = {p[R, k]:g} must not be negative")
    out += ordered(p, VMIN, VMAX, ("vmin", "vmax"))
    out += problems(p, p[MINERR] > 0.0, "minerr", lambda k: f"minerr = {p[MINERR, k]:g} must not be positive")
    out += problems(p, p[MAXERR] < 0.0, "maxerr", lambda k: f"maxerr = {p[MAXERR, k]:g} must not be negative")
    out += problems(p, p[ROPEN] < 0.0, "ropen", lambda k: f"ropen = {p[ROPEN, k]:g} must not be negative")
    out += problems(p, p[RCLOSE] > 0.0, "rclose", lambda k: f"rclose = {p[RCLOSE, k]:g} must not be positive")
    out += problems(p, (p[KDGOV] != 0.0) & (p[TDGOV] == 0.0), "Tdgov",
                    lambda k: f"Tdgov = 0 with Kdgov = {p[KDGOV, k]:g}: an unfiltered derivative")
    out += problems(p, (p[TB] == 0.0) & (p[TC] != 0.0), "Tb",
                    lambda k: f"Tb = 0 with Tc = {p[TC, k]:g}: the turbine lead-lag would be an ideal derivative")
    out += problems(p, (p[TSB] == 0.0) & (p[TSA] != 0.0), "Tsb",
                    lambda k: f"Tsb = 0 with Tsa = {p[TSA, k]:g}: the temperature lead-lag would be an ideal derivative")
    out += problems(p, p[TRATE] < 0.0, "Trate", lambda k: f"Trate = {p[TRATE, k]:g} MW must not be negative")
    out += problems(p, p[DB] < 0.0, "db", lambda k: f"db = {p[DB, k]:g} must not be negative")
    out += negative(p, {"Tpelec": TPELEC, "Tdgov": TDGOV, "Tact": TACT, "Tb": TB, "Tc": TC, "Teng": TENG,
                        "Tfload": TFLOAD, "Ta": TA, "Tsa": TSA, "Tsb": TSB})
    return out


_P = Param
FAMILY = Family(
    name="GGOV1", role="governor",
    params=(_P("Rselect", "-", "droop feedback: 1 electrical power, 0 none, -1 valve stroke, -2 governor output",
               integer=True),
            _P("Flag", "-", "fuel flow: 0 independent of speed, 1 proportional to speed", integer=True),
            _P("R", "pu", "permanent droop (Trate base)", nonneg=True),
            _P("Tpelec", "s", "electrical power transducer time constant", nonneg=True),
            _P("maxerr", "pu", "maximum speed error"),
            _P("minerr", "pu", "minimum speed error"),
            _P("Kpgov", "pu", "governor proportional gain"),
            _P("Kigov", "pu/s", "governor integral gain"),
            _P("Kdgov", "pu·s", "governor derivative gain", default=0.0),
            _P("Tdgov", "s", "governor derivative time constant", nonneg=True),
            _P("vmax", "pu", "maximum valve position (fuel demand)"),
            _P("vmin", "pu", "minimum valve position (fuel demand)"),
            _P("Tact", "s", "actuator time constant", nonneg=True),
            _P("Kturb", "pu", "turbine gain"),
            _P("wfnl", "pu", "no-load fuel flow"),
            _P("Tb", "s", "turbine lag time constant", nonneg=True),
            _P("Tc", "s", "turbine lead time constant", nonneg=True),
            _P("Teng", "s", "diesel engine transport delay", default=0.0, nonneg=True),
            _P("Tfload", "s", "load limiter time constant", nonneg=True),
            _P("Kpload", "pu", "load limiter proportional gain"),
            _P("Kiload", "pu/s", "load limiter integral gain"),
            _P("Ldref", "pu", "load limiter reference (Trate base)"),
            _P("Dm", "pu", "speed sensitivity: > 0 power damping, < 0 fuel-flow exponent", default=0.0),
            _P("ropen", "pu/s", "maximum valve opening rate"),
            _P("rclose", "pu/s", "maximum valve closing rate (< 0)"),
            _P("Kimw", "pu/s", "supervisory load controller gain", default=0.0),
            _P("Aset", "pu/s", "acceleration limiter set point"),
            _P("Ka", "pu", "acceleration limiter gain"),
            _P("Ta", "s", "acceleration limiter time constant", nonneg=True),
            _P("Trate", "MW", "turbine rating (0: MBASE)", default=0.0, nonneg=True),
            _P("db", "pu", "speed governor dead band", default=0.0, nonneg=True),
            _P("Tsa", "s", "temperature detection lead time constant", nonneg=True),
            _P("Tsb", "s", "temperature detection lag time constant", nonneg=True),
            _P("Rup", "pu/s", "maximum rate of load limit increase (not applied)", default=99.0),
            _P("Rdown", "pu/s", "maximum rate of load limit decrease (not applied)", default=-99.0)),
    states=("pelec", "deriv", "gov_int", "valve", "turbine_ll", "texm", "load_int", "load_ctrl", "accel",
            "temp_ll", "engine_delay", "fsr_prev"),
    inputs=("OMEGA", "PE", "DPREF"), outputs=("PM",), feedthrough=("OMEGA",), unit_params=("mbase",),
    derived=("pref", "pmwset"), n_zc=10, kinks=(2, 3, 4, 5, 6, 7, 8, 9), nonwindup=(0, 1),
    n_modes=2, initialize=initialize, kernel=kernel, check=check,
    algebraic=algebraic, doc=__doc__,
    source="PSS/E Model Library (GGOV1); GridPACK ggov1.cpp; OpenIPSL PSSE.TG.GGOV1; IEEE PES-TR1 (2013)")
