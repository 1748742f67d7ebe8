"""Building blocks shared by exciter group A (SEXS, SCRX, IEEET1, IEEEX1, EXDC2, ESDC1A,
ESDC2A, EXST1, ESST1A). Private module (leading underscore: the registry skips it).

Blocks with a time constant PSS/E allows to be zero are realized with one state either
way: with T > 0 the state follows its ODE; with T = 0 the state is flagged algebraic
(``algebraic(p)``) and its residual (input - state) is written in ``f``, so the state
equals the block's instantaneous output. Each helper returns values and partials.

The DC-exciter core (``dc_device``) is the common block diagram of IEEET1, IEEEX1,
EXDC2, ESDC1A and ESDC2A (documented in those modules); ``dc_initialize`` their common
initialization, with PSS/E's rules for KE = 0 and VRMAX = 0.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, UPDATE, Y, InitError, limit_fix
from pfscreen.models.blocks import band_zc, nonwindup_mode, nonwindup_zc

INF = np.inf


# ----------------------------------------------------------------------------- saturation

@njit(inline="always", cache=True)
def dc_sat(efd, a, b):
    """PSS/E exciter saturation SE(EFD) = B (EFD - A)² / EFD for EFD > max(A, 0), else 0,
    and dSE/dEFD. (A, B) from ``dc_sat_coefficients``."""
    if b == 0.0 or efd <= 0.0 or efd <= a:
        return 0.0, 0.0
    d = efd - a
    return b * d * d / efd, b * d * (efd + a) / (efd * efd)


def dc_sat_coefficients(e1, se1, e2, se2):
    """(A, B) of PSS/E's two-point quadratic exciter saturation through SE(E1) = SE1 and
    SE(E2) = SE2: E·SE(E) = B (E - A)². No saturation (A = B = 0) when SE1 or SE2 is 0.
    Arrays; inconsistent data is reported by ``dc_sat_problems`` (not here)."""
    e1, se1, e2, se2 = (np.asarray(v, float) for v in (e1, se1, e2, se2))
    a = np.zeros(np.broadcast(e1, se1, e2, se2).shape)
    b = np.zeros_like(a)
    on = (se1 != 0) & (se2 != 0) & (e1 * se1 > 0) & (e2 * se2 > 0) & (e1 != e2)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.sqrt(e1 * se1 / (e2 * se2))          # = (E1 - A)/(E2 - A)
        on &= np.abs(r - 1.0) > 1e-12
        aa = (e1 - r * e2) / (1.0 - r)
        bb = e2 * se2 / (e2 - aa) ** 2
    a[on] = np.broadcast_to(aa, a.shape)[on]
    b[on] = np.broadcast_to(bb, a.shape)[on]
    return a, b


def dc_sat_value(efd, a, b):
    """numpy SE(EFD) (see ``dc_sat``)."""
    efd = np.asarray(efd, float)
    d = efd - a
    with np.errstate(divide="ignore", invalid="ignore"):
        se = np.where((b != 0) & (efd > 0) & (efd > a), b * d * d / efd, 0.0)
    return se


def dc_sat_problems(p, E1, SE1, E2, SE2):
    out = []
    for k in range(p.shape[1]):
        e1, s1, e2, s2 = p[E1, k], p[SE1, k], p[E2, k], p[SE2, k]
        if s1 == 0 or s2 == 0:
            continue
        if e1 * s1 <= 0 or e2 * s2 <= 0:
            out.append((k, "SE1", f"saturation points (E1, SE1) = ({e1:g}, {s1:g}), (E2, SE2) = ({e2:g}, {s2:g}) "
                                  "must be positive"))
        elif e1 == e2 or abs(np.sqrt(e1 * s1 / (e2 * s2)) - 1.0) <= 1e-12:
            out.append((k, "E2", f"saturation points (E1, SE1) = ({e1:g}, {s1:g}) and (E2, SE2) = ({e2:g}, {s2:g}) "
                                 "do not define a quadratic saturation curve (E1·SE1 = E2·SE2 or E1 = E2)"))
    return out


# ----------------------------------------------------------------------------- linear blocks

@njit(inline="always", cache=True)
def lag_any(x, v, K, T):
    """K/(1 + sT) with state x = output: (f, ∂f/∂x, ∂f/∂v); T = 0: algebraic (f = Kv - x)."""
    if T > 0.0:
        return (K * v - x) / T, -1.0 / T, K / T
    return K * v - x, -1.0, K


@njit(inline="always", cache=True)
def leadlag_any(x, v, Tc, Tb):
    """(1 + sTc)/(1 + sTb): (out, ∂out/∂x, ∂out/∂v, f, ∂f/∂x, ∂f/∂v). Tb = 0: a gain of 1
    (the state is algebraic and equals the input; Tc is then ignored, as PSS/E bypasses
    the block)."""
    if Tb > 0.0:
        r = Tc / Tb
        return x + r * (v - x), 1.0 - r, r, (v - x) / Tb, -1.0 / Tb, 1.0 / Tb
    return x, 1.0, 0.0, v - x, -1.0, 1.0


@njit(inline="always", cache=True)
def washout_any(x, v, K, T):
    """Rate feedback sK/(1 + sT) on v, state x (a lag of v): (out, ∂out/∂x, ∂out/∂v, f,
    ∂f/∂x, ∂f/∂v). T = 0 (allowed only with K = 0): out = 0, x algebraic = v."""
    if T > 0.0:
        g = K / T
        return g * (v - x), -g, g, (v - x) / T, -1.0 / T, 1.0 / T
    return 0.0, 0.0, 0.0, v - x, -1.0, 1.0


@njit(inline="always", cache=True)
def transducer(vm, vt, TR):
    """Voltage transducer 1/(1 + sTR) with state vm: (f, ∂f/∂vm, ∂f/∂VT); TR = 0: algebraic."""
    if TR > 0.0:
        return (vt - vm) / TR, -1.0 / TR, 1.0 / TR
    return vt - vm, -1.0, 1.0


@njit(inline="always", cache=True)
def st_efd_clip(v, vt, ifd, vrmin, vrmax, kc, kc_low):
    """Static exciters' WINDUP field-voltage clip of v to [VT·VRMIN - kc_low·KC·IFD,
    VT·VRMAX - KC·IFD]: (EFD, ∂/∂v, ∂/∂VT, ∂/∂IFD, zc)."""
    klo = kc * kc_low
    lo, hi = vt * vrmin - klo * ifd, vt * vrmax - kc * ifd
    zc = band_zc(v, lo, hi)
    if v >= hi:
        return hi, 0.0, vrmax, -kc, zc
    if v <= lo:
        return lo, 0.0, vrmin, -klo, zc
    return v, 1.0, 0.0, 0.0, zc


@njit(inline="always", cache=True)
def limited_lag(flags, x, v, K, T, lo, hi, dlo, dhi, mode):
    """K/(1 + sT) with a NON-WINDUP limit [lo, hi] on its state (T > 0), or, for T = 0,
    the algebraic clip(Kv, lo, hi) (nothing to wind up). lo/hi may move with an input
    (their partials dlo, dhi on it): while held, the state tracks the moving limit with
    the block's own time constant (exactly still when the limit is still), and UPDATE
    puts it on the limit. UPDATE also brings a state that lies beyond a limit back onto
    it before deciding the mode (the state of a non-windup block never leaves its band;
    a limit moving with VT can jump past it, as at a fault: VT·VRMAX falls from 5.2 to
    0.02 with vr at 2.0). Returns (x, mode, f, ∂f/∂x, ∂f/∂v, ∂f/∂(limit input), zc)."""
    if T > 0.0:
        if flags & UPDATE:
            x = min(max(x, lo), hi)
        raw = (K * v - x) / T
        if flags & UPDATE:
            held = mode
            mode = nonwindup_mode(x, raw, lo, hi)
            # a state held at a moving limit lags it: it stays held while its raw
            # derivative still points outward (what the held switching function says)
            if mode == 0.0 and held != 0.0:
                lim = hi if held > 0.0 else lo
                if (K * v - lim) * held > 0.0:
                    mode = held
            if mode > 0.0:
                x = hi
            elif mode < 0.0:
                x = lo
            raw = (K * v - x) / T
        zc = nonwindup_zc(x, raw, lo, hi, mode)
        if mode == 0.0:
            return x, mode, raw, -1.0 / T, K / T, 0.0, zc
        lim, dlim = (hi, dhi) if mode > 0.0 else (lo, dlo)
        return x, mode, (lim - x) / T, -1.0 / T, 0.0, dlim / T, zc
    w = K * v
    zc = band_zc(w, lo, hi)
    if w >= hi:
        return x, 0.0, hi - x, -1.0, 0.0, dhi, zc
    if w <= lo:
        return x, 0.0, lo - x, -1.0, 0.0, dlo, zc
    return x, 0.0, w - x, -1.0, K, 0.0, zc


# ----------------------------------------------------------------------------- DC exciter core

# Not inlined: inlining copies the callee's IR block by block with its whole scope
# (quadratic in its size: 1.4 s per family); IEEET1 and the DC16 models share this one
# compiled function (typed switches, see ieeet1.kernel).
@njit(cache=True)
def dc_device(flags, k, x, u, f, y, zc, mode, Jx, Ju, Yx,
              has_ll, TR, KA, TA, TB, TC, KE, TE, KF, TF, vref, vrmax, vrmin, vt_scaled, floor0, sa, sb):
    """One device of the DC-exciter family. States: 0 vm, [1 xll], then vr, efd, xf.
    Inputs: 0 VT, 1 VS, 2 DVREF. Output EFD = efd. Modes: 0 amplifier limit, 1 EFD floor.
    zc: 0 amplifier limit, 1 EFD floor (constant 1 without floor)."""
    jac = (flags & JAC) != 0
    il = 1 if has_ll else -1
    ir = 2 if has_ll else 1
    ie, ix = ir + 1, ir + 2
    vt, vs, dvref = u[0, k], u[1, k], u[2, k]
    vm, vr, efd, xf = x[0, k], x[ir, k], x[ie, k], x[ix, k]
    scale = vt if vt_scaled else 1.0
    lo, hi = vrmin * scale, vrmax * scale
    dlo, dhi = (vrmin, vrmax) if vt_scaled else (0.0, 0.0)

    # rate feedback, error, lead-lag
    vf, dvf_dxf, dvf_defd, fxf, dfxf_dxf, dfxf_defd = washout_any(xf, efd, KF, TF)
    e = vref + dvref + vs - vm - vf
    if has_ll:
        w, dw_dll, dw_de, fll, dfll_dll, dfll_de = leadlag_any(x[il, k], e, TC, TB)
    else:
        w, dw_dll, dw_de, fll, dfll_dll, dfll_de = e, 0.0, 1.0, 0.0, 0.0, 0.0

    # amplifier (non-windup limit; VT-scaled for the DC2 types)
    vr, m0, fvr, dfvr_dvr, dfvr_dw, dfvr_dvt, z0 = limited_lag(flags, vr, w, KA, TA, lo, hi, dlo, dhi, mode[0, k])

    # exciter: TE dEFD/dt = VR - (KE + SE(EFD)) EFD; EFD >= 0 (non-windup) for DC1A/DC2A
    se, dse = dc_sat(efd, sa, sb)
    raw = (vr - (KE + se) * efd) / TE
    m1 = 0.0
    if floor0:
        m1 = mode[1, k]
        if flags & UPDATE:
            m1 = nonwindup_mode(efd, raw, 0.0, INF)
            if m1 < 0.0:
                efd = 0.0
                x[ie, k] = 0.0
                se, dse = 0.0, 0.0
                raw = vr / TE
                vf, dvf_dxf, dvf_defd, fxf, dfxf_dxf, dfxf_defd = washout_any(xf, efd, KF, TF)
                e = vref + dvref + vs - vm - vf
                if has_ll:
                    w, dw_dll, dw_de, fll, dfll_dll, dfll_de = leadlag_any(x[il, k], e, TC, TB)
                else:
                    w = e
                vr, m0, fvr, dfvr_dvr, dfvr_dw, dfvr_dvt, z0 = limited_lag(0, vr, w, KA, TA, lo, hi, dlo, dhi, m0)
    if flags & UPDATE:
        mode[0, k] = m0
        mode[1, k] = m1
        x[ir, k] = vr
    if flags & Y:
        y[0, k] = efd
        if jac:
            Yx[k, 0, ie] = 1.0
    if flags & F:
        free = 1.0 if m1 == 0.0 else 0.0
        f[0, k], dfvm_dvm, dfvm_dvt = transducer(vm, vt, TR)
        if has_ll:
            f[il, k] = fll
        f[ir, k] = fvr
        f[ie, k] = raw * free
        f[ix, k] = fxf
        zc[0, k] = z0
        zc[1, k] = nonwindup_zc(efd, raw, 0.0, INF, m1) if floor0 else 1.0
        if jac:
            Jx[k, 0, 0] = dfvm_dvm
            Ju[k, 0, 0] = dfvm_dvt
            # e depends on vm, efd (via vf), xf, VS, DVREF
            de_defd, de_dxf = -dvf_defd, -dvf_dxf
            if has_ll:
                Jx[k, il, il] = dfll_dll
                Jx[k, il, 0] = -dfll_de
                Jx[k, il, ie] = dfll_de * de_defd
                Jx[k, il, ix] = dfll_de * de_dxf
                Ju[k, il, 1] = dfll_de
                Ju[k, il, 2] = dfll_de
                Jx[k, ir, il] = dfvr_dw * dw_dll
            a = dfvr_dw * dw_de
            Jx[k, ir, ir] = dfvr_dvr
            Jx[k, ir, 0] = -a
            Jx[k, ir, ie] = a * de_defd
            Jx[k, ir, ix] = a * de_dxf
            Ju[k, ir, 0] = dfvr_dvt
            Ju[k, ir, 1] = a
            Ju[k, ir, 2] = a
            Jx[k, ie, ir] = free / TE
            Jx[k, ie, ie] = -free * (KE + se + efd * dse) / TE
            Jx[k, ix, ix] = dfxf_dxf
            Jx[k, ix, ie] = dfxf_defd


def exc_signals(sig):
    """(EFD0, VT, IFD0, VS0) of an exciter's operating point, as (n,) arrays (IFD0 and VS0
    default to 0)."""
    efd0, vt = np.asarray(sig["EFD"], float), np.asarray(sig["VT"], float)
    ifd0 = np.broadcast_to(np.asarray(sig.get("IFD", 0.0), float), efd0.shape)
    vs0 = np.broadcast_to(np.asarray(sig.get("VS", 0.0), float), efd0.shape)
    return efd0, vt, ifd0, vs0


def dc_initialize(p, sig, R, has_ll, vt_scaled, floor0):
    """Initialization shared by the DC family. ``R`` maps names to rows of ``p``
    (params: TR KA TA TB TC VRMAX VRMIN KE TE KF TF E1 SE1 E2 SE2; derived: vref ke vrmax
    vrmin sat_a sat_b). Applies PSS/E's rules (PAGV2 §15.2.4, as OpenIPSL's
    calculate_dc_exciter_params states them): VRMAX = 0 -> VRMAX = SE(E2)·E2 (KE <= 0) or
    (KE + SE(E2))·E2, VRMIN = -VRMAX; KE = 0 -> KE = VRMAX/(10 EFD0) - SE(EFD0)."""
    efd0, vt, _ifd0, vs0 = exc_signals(sig)
    n = efd0.shape[0]
    a, b = dc_sat_coefficients(p[R["E1"]], p[R["SE1"]], p[R["E2"]], p[R["SE2"]])
    p[R["sat_a"]], p[R["sat_b"]] = a, b
    ke_in, vrmax, vrmin = p[R["KE"]].copy(), p[R["VRMAX"]].copy(), p[R["VRMIN"]].copy()
    se2 = dc_sat_value(p[R["E2"]], a, b)
    auto = vrmax == 0.0
    vrmax = np.where(auto, np.where(ke_in <= 0, se2 * p[R["E2"]], (ke_in + se2) * p[R["E2"]]), vrmax)
    vrmin = np.where(auto, -vrmax, vrmin)
    se0 = dc_sat_value(efd0, a, b)
    problems = []
    with np.errstate(divide="ignore", invalid="ignore"):
        ke = np.where(ke_in == 0.0, vrmax / (10.0 * efd0) - se0, ke_in)
    for k in np.flatnonzero((ke_in == 0.0) & ~(efd0 > 0)):
        problems.append((int(k), f"KE = 0 asks PSS/E's rule KE = VRMAX/(10·EFD0) - SE(EFD0), which needs EFD0 > 0; "
                                 f"the operating point has EFD0 = {efd0[k]:.4g} pu"))
    vr0 = (ke + se0) * efd0
    scale = vt if vt_scaled else np.ones(n)
    lo, hi = vrmin * scale, vrmax * scale
    tol = 1e-9 * np.maximum(1.0, np.abs(vr0))
    what = "VT·[VRMIN, VRMAX]" if vt_scaled else "[VRMIN, VRMAX]"
    for k in np.flatnonzero(~((vr0 >= lo - tol) & (vr0 <= hi + tol))):
        if not any(k == pr[0] for pr in problems):
            problems.append((int(k), f"the operating point needs a regulator output VR0 = {vr0[k]:.4g} pu "
                                     f"(EFD0 = {efd0[k]:.4g}, KE = {ke[k]:.4g}, SE(EFD0) = {se0[k]:.4g}), outside "
                                     f"{what} = [{lo[k]:.4g}, {hi[k]:.4g}]: no equilibrium",
                             limit_fix(vr0[k] / scale[k], vrmin[k], vrmax[k], "VRMIN, VRMAX")))
    if floor0:
        for k in np.flatnonzero(efd0 < 0):
            problems.append((int(k), f"EFD0 = {efd0[k]:.4g} pu is below the exciter's lower limit 0"))
    if problems:
        raise InitError(sorted(problems))
    p[R["ke"]], p[R["vrmax"]], p[R["vrmin"]] = ke, vrmax, vrmin
    w0 = vr0 / p[R["KA"]]
    p[R["vref"]] = w0 + vt - vs0
    rows = [vt.copy()] + ([w0.copy()] if has_ll else []) + [vr0, efd0.copy(), efd0.copy()]
    return np.array(rows), {}


def dc_algebraic(p, R, has_ll):
    rows = [p[R["TR"]] == 0] + ([p[R["TB"]] == 0] if has_ll else []) + \
        [p[R["TA"]] == 0, np.zeros(p.shape[1], bool), p[R["TF"]] == 0]
    return np.array(rows)


def dc_check(p, R):
    out = []
    for k in range(p.shape[1]):
        if p[R["VRMAX"], k] != 0.0 and not p[R["VRMIN"], k] < p[R["VRMAX"], k]:
            out.append((k, "VRMIN", f"VRMIN = {p[R['VRMIN'], k]:g} must be below VRMAX = {p[R['VRMAX'], k]:g}"))
        if p[R["KF"], k] != 0.0 and not p[R["TF"], k] > 0.0:
            out.append((k, "TF", f"a rate feedback KF = {p[R['KF'], k]:g} needs TF > 0"))
    return out + dc_sat_problems(p, R["E1"], R["SE1"], R["E2"], R["SE2"])


# ----------------------------------------------------------------------------- the 16-parameter DC layout

# One table of the parameters these models share (name: unit, doc, Param options);
# ``exc_params`` builds a model's tuple in its DYR order, with per-model doc overrides.
_PARAM_TABLE = {
    "TR": ("s", "voltage transducer time constant (0: none)", {"nonneg": True}),
    "VIMAX": ("pu", "regulator input maximum", {}),
    "VIMIN": ("pu", "regulator input minimum", {}),
    "TC": ("s", "lead time constant", {"nonneg": True}),
    "TB": ("s", "lag time constant (0: lead-lag bypassed)", {"nonneg": True}),
    "TC1": ("s", "second lead time constant", {"nonneg": True}),
    "TB1": ("s", "second lag time constant (0: bypassed)", {"nonneg": True}),
    "KA": ("pu", "regulator gain", {"positive": True}),
    "TA": ("s", "regulator time constant (0: algebraic)", {"nonneg": True}),
    "VAMAX": ("pu", "regulator output maximum", {}),
    "VAMIN": ("pu", "regulator output minimum", {}),
    "VRMAX": ("pu", "maximum field voltage per unit VT", {}),
    "VRMIN": ("pu", "minimum field voltage per unit VT", {}),
    "KC": ("pu", "rectifier regulation factor", {"nonneg": True}),
    "KF": ("pu", "rate feedback gain", {"nonneg": True}),
    "TF": ("s", "rate feedback time constant", {"nonneg": True}),
    "TF1": ("s", "rate feedback time constant", {"nonneg": True}),
    "KE": ("pu", "exciter field constant (0: PSS/E computes it at initialization)", {}),
    "TE": ("s", "exciter time constant", {"positive": True}),
    "SWITCH": ("-", "PSS/E option flag, read for the record order and not used (PowerWorld: "
                    "'not used'); real records carry 0", {"default": 0.0}),
    "E1": ("pu", "exciter voltage of the first saturation point", {"default": 0.0}),
    "SE1": ("pu", "saturation SE(E1)", {"default": 0.0, "nonneg": True}),
    "E2": ("pu", "exciter voltage of the second saturation point", {"default": 0.0}),
    "SE2": ("pu", "saturation SE(E2)", {"default": 0.0, "nonneg": True}),
}


def exc_params(names, **docs):
    """Param tuple for ``names`` (DYR order) from the shared table; ``docs`` overrides a doc."""
    from pfscreen.models.base import Param
    out = []
    for n in names:
        unit, doc, opts = _PARAM_TABLE[n]
        out.append(Param(n, unit, docs.get(n, doc), **opts))
    return tuple(out)


def dc_params(with_ll: bool, tf_name: str = "TF"):
    """Parameters of the DC family in PSS/E DYR order: IEEEX1, EXDC2, ESDC1A, ESDC2A
    (TR KA TA TB TC VRMAX VRMIN KE TE KF TF1 SWITCH E1 SE(E1) E2 SE(E2)); IEEET1 lacks
    TB and TC."""
    names = ["TR", "KA", "TA"] + (["TB", "TC"] if with_ll else []) + \
        ["VRMAX", "VRMIN", "KE", "TE", "KF", tf_name, "SWITCH", "E1", "SE1", "E2", "SE2"]
    return exc_params(names, VRMAX="regulator maximum output (0: PSS/E computes it from E2, SE(E2))",
                      VRMIN="regulator minimum output")


DC_DERIVED = ("vref", "ke", "vrmax_eff", "vrmin_eff", "sat_a", "sat_b", "vt_scaled", "floor0")


def dc_rows(params):
    names = [p.name for p in params] + list(DC_DERIVED)
    R = {n: i for i, n in enumerate(names)}
    R["TF"] = R.get("TF", R.get("TF1"))
    R.update(vrmax=R["vrmax_eff"], vrmin=R["vrmin_eff"])
    return R


DC16 = dc_params(True, "TF1")
_R16 = dc_rows(DC16)
(_TR, _KA, _TA, _TB, _TC, _VRMAX, _VRMIN, _KE, _TE, _KF, _TF, _SW, _E1, _SE1, _E2, _SE2,
 _VREF, _KEF, _VRMAXF, _VRMINF, _SA, _SB, _VTS, _FL0) = range(24)


@njit(cache=True)
def dc16_kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    """Kernel of IEEEX1, EXDC2, ESDC1A, ESDC2A (their layout; the two switches in the
    derived rows vt_scaled and floor0)."""
    for k in range(x.shape[1]):
        dc_device(flags, k, x, u, f, y, zc, mode, Jx, Ju, Yx, bool(True),
                  p[_TR, k], p[_KA, k], p[_TA, k], p[_TB, k], p[_TC, k], p[_KEF, k], p[_TE, k], p[_KF, k],
                  p[_TF, k], p[_VREF, k], p[_VRMAXF, k], p[_VRMINF, k], p[_VTS, k] != 0.0, p[_FL0, k] != 0.0,
                  p[_SA, k], p[_SB, k])


def dc16_family(name, vt_scaled, floor0, doc, source):
    from pfscreen.models.base import Family

    def initialize(p, sig):
        p[_VTS], p[_FL0] = float(vt_scaled), float(floor0)
        return dc_initialize(p, sig, _R16, True, vt_scaled, floor0)

    return Family(
        name=name, role="exciter", params=DC16,
        states=("vm", "xll", "vr", "efd", "xf"), inputs=("VT", "VS", "DVREF"), outputs=("EFD",),
        derived=DC_DERIVED, n_zc=2, nonwindup=(0, 1), n_modes=2, initialize=initialize, kernel=dc16_kernel,
        check=lambda p: dc_check(p, _R16), algebraic=lambda p: dc_algebraic(p, _R16, True),
        doc=doc, source=source, min_params=12)


# ----------------------------------------------------------------------------- SEXS / SCRX core

@njit(inline="always", cache=True)
def st_sexs_device(flags, k, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu,
                   ratio, TB, K, TE, EMIN, EMAX, vref, scrx, cswitch, rc_rfd):
    """One SEXS (scrx False) or SCRX device. States 0 xll, 1 xe. Inputs 0 VT, 1 VS,
    2 DVREF, [3 IFD]. zc: 0 the EMIN/EMAX limit, 1 the sign of IFD (SCRX with rc/rfd > 0;
    else constant 1)."""
    jac = (flags & JAC) != 0
    vt, vs, dvref = u[0, k], u[1, k], u[2, k]
    err = vref + dvref + vs - vt
    w, dw_dll, dw_de, fll, dfll_dll, dfll_de = leadlag_any(x[0, k], err, ratio * TB, TB)
    xe, m0, fxe, dfxe_dxe, dfxe_dw, _d, z0 = limited_lag(flags, x[1, k], w, K, TE, EMIN, EMAX, 0.0, 0.0, mode[0, k])
    if flags & UPDATE:
        mode[0, k] = m0
        x[1, k] = xe
    if flags & Y:
        if not scrx:
            y[0, k] = xe
            if jac:
                Yx[k, 0, 1] = 1.0
        else:
            ifd = u[3, k]
            bus = cswitch == 0.0
            if rc_rfd > 0.0 and ifd < 0.0:
                y[0, k] = -rc_rfd * ifd
                if jac:
                    Yu[k, 0, 3] = -rc_rfd
            else:
                y[0, k] = xe * vt if bus else xe
                if jac:
                    Yx[k, 0, 1] = vt if bus else 1.0
                    if bus:
                        Yu[k, 0, 0] = xe
    if flags & F:
        f[0, k] = fll
        f[1, k] = fxe
        zc[0, k] = z0
        zc[1, k] = u[3, k] if (scrx and rc_rfd > 0.0) else 1.0
        if jac:
            Jx[k, 0, 0] = dfll_dll
            Ju[k, 0, 0] = -dfll_de
            Ju[k, 0, 1] = dfll_de
            Ju[k, 0, 2] = dfll_de
            a = dfxe_dw * dw_de
            Jx[k, 1, 1] = dfxe_dxe
            Jx[k, 1, 0] = dfxe_dw * dw_dll
            Ju[k, 1, 0] = -a
            Ju[k, 1, 1] = a
            Ju[k, 1, 2] = a


def limit_problems(value, lo, hi, what, name):
    """InitError entries for devices whose required initial ``value`` lies outside
    [lo, hi] (a small tolerance admits an operating point exactly at a limit)."""
    tol = 1e-9 * np.maximum(1.0, np.abs(value))
    return [(int(k), f"the operating point needs {what} = {value[k]:.4g} pu, outside {name} = "
                     f"[{lo[k]:.4g}, {hi[k]:.4g}]: no equilibrium", limit_fix(value[k], lo[k], hi[k], name))
            for k in np.flatnonzero(~((value >= lo - tol) & (value <= hi + tol)))]


@njit(inline="always", cache=True)
def st_chain_row(Jx, Ju, k, row, g, dv, a, col, b, ns):
    """Equation ``row`` = h(v, x_col): its gradient a·∇v + b·e_col (∇v = dv over the
    columns) is built in g and written; g is returned for further use."""
    for j in range(g.shape[0]):         # (a loop: slice assignment costs seconds of compilation)
        g[j] = dv[j] * a
    g[col] += b
    st_put_row(Jx, Ju, k, row, g, ns)
    return g


@njit(inline="always", cache=True)
def st_put_row(Jx, Ju, k, row, g, ns):
    """Write the gradient g over (states..., inputs...) of equation ``row`` into Jx, Ju."""
    for j in range(ns):
        if g[j] != 0.0:
            Jx[k, row, j] = g[j]
    for j in range(ns, g.shape[0]):
        if g[j] != 0.0:
            Ju[k, row, j - ns] = g[j]
