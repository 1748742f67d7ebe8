"""IEEEG1: the 1981 IEEE type 1 speed-governing and steam turbine model (PSS/E).

DYR record ``IBUS 'IEEEG1' ID JBUS M  K T1 T2 T3 Uo Uc PMAX PMIN T4 K1 K2 T5 K3 K4 T6
K5 K6 T7 K7 K8 /``: JBUS and M (integer codes, first in the record) name the
low-pressure machine of a cross-compound unit; 0 0 means one shaft. Δω = OMEGA - 1.

    speed signal  w    = K (1 + s T2)/(1 + s T1) · Δω        (state xs, lead-lag on T1)
    valve rate    v    = clip((P0 + DPREF/ΣK - w - GV) / T3, Uc, Uo)     (windup clip)
    valve         dGV/dt = v,        GV in [PMIN, PMAX]       (non-windup integrator)
    turbine       x4 = GV/(1 + s T4), x5 = x4/(1 + s T5), x6 = x5/(1 + s T6), x7 = x6/(1 + s T7)
    PMECH_HP      = K1 x4 + K3 x5 + K5 x6 + K7 x7
    PMECH_LP      = K2 x4 + K4 x5 + K6 x6 + K8 x7
    PM            = PMECH_HP + PMECH_LP                      (one machine: both on its shaft)

ΣK = K1 + ... + K8 (usually 1; the ACTIVSg2000 records have ΣK up to 1.66, which PSS/E
accepts: the steady-state PM is ΣK·GV). States xs, GV, x4, x5, x6, x7 (pu MBASE).

Limits: the rate limits Uo (opening, > 0) and Uc (closing, < 0) clip the integrator
input (the integrator keeps integrating the clipped rate); PMAX/PMIN hold GV itself
(non-windup), as in the PSS/E diagram, OpenIPSL (Limiter + LimIntegrator) and STEPS
(``NON_WINDUP_LIMITER`` servo).

Reference. P0 (derived) = GV0 = PM0/ΣK at OMEGA = 1. DPREF (the steady-state change of
mechanical power, pu MBASE) enters as P0 + DPREF/ΣK, so within limits PM rises by DPREF.

Zero time constants: T1 = 0 (with T2 = 0) makes the speed lead-lag a gain K; T4..T7 = 0
make their lags pass-throughs (states algebraic). T3 must be positive. A dispatch whose
valve position PM0/ΣK lies outside [PMIN, PMAX] raises InitError; JBUS != 0 (a second,
low-pressure machine on another shaft) is refused by ``check``.

Parameter order checked against STEPS (``IEEEG1.cpp``, PSS/E string reader),
PowerSystems.jl's PSS/E mapping (IEEETurbineGov1) and OpenIPSL PSSE.TG.IEEEG1, and the
ieee14 / ACTIVSg2000 records (JBUS = M = 0 in all of them). OpenIPSL exposes PMECH_HP and
PMECH_LP separately; STEPS applies only the HP fractions (K1 + K3 + K5 + K7) to the
machine. With no LP machine both outputs act on the one shaft, so PM is their sum and P0 =
PM0/ΣK over all eight fractions (this matters for records with K2..K8 != 0).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, UPDATE, Y, Family, Param
from pfscreen.models.blocks import band_zc, inside, nonwindup_mode, nonwindup_zc
from pfscreen.models.governors.common import (improper_leadlag, inv_t, ll_ratio, negative, ordered, positive,
                                              problems, require_within, zero_tc)

(JBUS, M, K, T1, T2, T3, UO, UC, PMAX, PMIN, T4, K1, K2, T5, K3, K4, T6, K5, K6, T7, K7, K8,
 P0) = range(23)
_KS = (K1, K2, K3, K4, K5, K6, K7, K8)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    for k in range(x.shape[1]):
        xs, gv = x[0, k], x[1, k]
        dw, dpref = u[0, k] - 1.0, u[1, k]
        ksum = p[K1, k] + p[K2, k] + p[K3, k] + p[K4, k] + p[K5, k] + p[K6, k] + p[K7, k] + p[K8, k]
        r = ll_ratio(p[T2, k], p[T1, k])
        w = p[K, k] * (xs + r * (dw - xs))
        t3 = p[T3, k]
        v = (p[P0, k] + dpref / ksum - w - gv) / t3
        uo, uc = p[UO, k], p[UC, k]
        raw = min(uo, max(uc, v))
        lo, hi = p[PMIN, k], p[PMAX, k]
        if flags & UPDATE:
            mode[0, k] = nonwindup_mode(gv, raw, lo, hi)
            if mode[0, k] != 0.0:
                x[1, k] = gv = hi if mode[0, k] > 0 else lo
                v = (p[P0, k] + dpref / ksum - w - gv) / t3
                raw = min(uo, max(uc, v))
        if flags & Y:
            a = (p[K1, k] + p[K2, k], p[K3, k] + p[K4, k], p[K5, k] + p[K6, k], p[K7, k] + p[K8, k])
            y[0, k] = a[0] * x[2, k] + a[1] * x[3, k] + a[2] * x[4, k] + a[3] * x[5, k]
            if jac:
                for j in range(4):
                    Yx[k, 0, 2 + j] = a[j]
        if flags & F:
            i1 = inv_t(p[T1, k])
            f[0, k] = (dw - xs) * i1
            free = 1.0 if mode[0, k] == 0.0 else 0.0
            f[1, k] = raw * free
            zc[0, k] = nonwindup_zc(gv, raw, lo, hi, mode[0, k])
            zc[1, k] = band_zc(v, uc, uo)
            tl = (p[T4, k], p[T5, k], p[T6, k], p[T7, k])
            src = gv
            for j in range(4):
                ij = inv_t(tl[j])
                f[2 + j, k] = (src - x[2 + j, k]) * ij
                if jac:
                    Jx[k, 2 + j, 2 + j] = -ij
                    Jx[k, 2 + j, 1 + j] = ij
                src = x[2 + j, k]
            if jac:
                Jx[k, 0, 0] = -i1
                Ju[k, 0, 0] = i1
                g = free * inside(v, uc, uo) / t3          # d(rate)/dv · dv/d(...)
                dw_dxs = p[K, k] * (1.0 - r)
                dw_ddw = p[K, k] * r
                Jx[k, 1, 0] = -g * dw_dxs
                Jx[k, 1, 1] = -g
                Ju[k, 1, 0] = -g * dw_ddw
                Ju[k, 1, 1] = g / ksum


def initialize(p, sig):
    pm0 = np.asarray(sig["PM"], float)
    ksum = sum(p[j] for j in _KS)
    gv0 = pm0 / ksum
    require_within(gv0, p[PMIN], p[PMAX], "the valve position PM0/(K1+...+K8) the dispatch needs",
                   names="PMIN, PMAX")
    p[P0] = gv0
    n = len(pm0)
    return np.array([np.zeros(n), gv0, gv0, gv0, gv0, gv0]), {}


def algebraic(p):
    return zero_tc(p, [T1, None, T4, T5, T6, T7])


def check(p):
    ksum = sum(p[j] for j in _KS)
    out = problems(p, p[JBUS] != 0.0, "JBUS",
                   lambda k: f"JBUS = {p[JBUS, k]:g}: a cross-compound unit (the low-pressure output on machine "
                             f"M = {p[M, k]:g} at another bus) is not supported; PM would need two shafts")
    out += problems(p, ksum == 0.0, "K1", "K1 + ... + K8 = 0: the turbine delivers no power")
    out += positive(p, {"T3": T3})
    out += problems(p, p[UO] < 0.0, "Uo", lambda k: f"Uo = {p[UO, k]:g}: the opening rate limit must not be negative")
    out += problems(p, p[UC] > 0.0, "Uc", lambda k: f"Uc = {p[UC, k]:g}: the closing rate limit must not be positive")
    out += ordered(p, PMIN, PMAX, ("PMIN", "PMAX"))
    out += negative(p, {"T1": T1, "T2": T2, "T4": T4, "T5": T5, "T6": T6, "T7": T7})
    out += improper_leadlag(p, T2, T1, ("T2", "T1"))
    return out


FAMILY = Family(
    name="IEEEG1", role="governor",
    params=(Param("JBUS", "-", "bus of the low-pressure machine (0: single shaft)", default=0.0, integer=True),
            Param("M", "-", "machine identifier of the low-pressure unit (0: none)", default=0.0, integer=True),
            Param("K", "pu", "governor gain (1/droop), pu power per pu speed", nonneg=True),
            Param("T1", "s", "governor lag time constant", nonneg=True),
            Param("T2", "s", "governor lead time constant", nonneg=True),
            Param("T3", "s", "valve positioning time constant", positive=True),
            Param("Uo", "pu/s", "maximum valve opening velocity"),
            Param("Uc", "pu/s", "maximum valve closing velocity (< 0)"),
            Param("PMAX", "pu", "maximum valve opening (MBASE)"),
            Param("PMIN", "pu", "minimum valve opening (MBASE)"),
            Param("T4", "s", "inlet piping / steam bowl time constant", nonneg=True),
            Param("K1", "pu", "fraction of HP shaft power after the first bowl"),
            Param("K2", "pu", "fraction of LP shaft power after the first bowl", default=0.0),
            Param("T5", "s", "time constant of the second boiler pass (reheater)", nonneg=True),
            Param("K3", "pu", "fraction of HP shaft power after the second pass"),
            Param("K4", "pu", "fraction of LP shaft power after the second pass", default=0.0),
            Param("T6", "s", "time constant of the third boiler pass", nonneg=True),
            Param("K5", "pu", "fraction of HP shaft power after the third pass"),
            Param("K6", "pu", "fraction of LP shaft power after the third pass", default=0.0),
            Param("T7", "s", "time constant of the fourth boiler pass", nonneg=True),
            Param("K7", "pu", "fraction of HP shaft power after the fourth pass"),
            Param("K8", "pu", "fraction of LP shaft power after the fourth pass", default=0.0)),
    states=("speed_ll", "valve", "x4", "x5", "x6", "x7"), inputs=("OMEGA", "DPREF"), outputs=("PM",),
    derived=("P0",), n_zc=2, kinks=(1,), nonwindup=(0,),
    n_modes=1, initialize=initialize, kernel=kernel, check=check, algebraic=algebraic,
    doc=__doc__, source="PSS/E Model Library (IEEEG1); IEEE Committee Report 1973/1981; STEPS IEEEG1; OpenIPSL")
