"""HYGOV: PSS/E's hydro turbine-governor (temporary-droop governor, nonlinear penstock).

DYR record ``IBUS 'HYGOV' ID  R r Tr Tf Tg VELM GMAX GMIN TW At Dturb qNL /``. States,
as PSS/E numbers them: e (filter output), c (desired gate), g (gate opening), q (turbine
flow), pu; Δω = OMEGA - 1:

    de/dt = (nref + R·DPREF/At - Δω - R·c - e) / Tf
    v     = (1 + s Tr)/(r Tr s) acting on e, as a rate:  v = e/(r Tr) + (de/dt)/r
    dc/dt = clip(v, -VELM, VELM),      c in [GMIN, GMAX]      (non-windup)
    dg/dt = (c - g) / Tg
    h     = (q/g)²                                            (head at the turbine)
    dq/dt = (1 - h) / TW
    PM    = At·h·(q - qNL) - Dturb·g·Δω

Limits: the governor block (1 + s Tr)/(r Tr s) carries the gate velocity limit VELM (a
windup clip of dc/dt) and the gate position limits GMAX/GMIN (non-windup: c is held),
following PSS/E's state list (K+1 = desired gate c) and OpenIPSL PSSE.TG.HYGOV
(Velocity_Limiter + Position_Limiter on the integrator of the lead's output).
PowerSimulationsDynamics instead keeps the PI integrator as the state (c = e/r + x_i)
and rate-limits x_i only; the two agree whenever VELM is not reached. We follow PSS/E's
state definition (c itself is rate limited).

Reference. At OMEGA = 1 with h = 1: q0 = PM0/At + qNL, g0 = c0 = q0, e0 = 0 and nref
(derived) = R·c0. In steady state PM = At (c - qNL), c = nref/R, so DPREF enters as
nref + R·DPREF/At and PM rises by exactly DPREF within the gate limits. A gate position
c0 outside [GMIN, GMAX] raises InitError.

Singularity: h = (q/g)² is evaluated with g floored at G_FLOOR = 1e-4 (a fully closed
gate, GMIN = 0, would otherwise divide by zero). Zero time constants: Tg = 0 makes the
gate follow c; TW = 0 makes the flow algebraic (q = g, h = 1). Tf, r, Tr must be
positive (the governor needs de/dt).

Parameter order checked against PowerSystems.jl's PSS/E mapping (HydroTurbineGov: R, r,
Tr, Tf, Tg, VELM, (GMIN, GMAX) = (8, 7), Tw, At, D_T, q_nl), OpenIPSL PSSE.TG.HYGOV and
the shipped records (WECC 240, ACTIVSg2000, the PSS/E EXST1 reference with HYGOV).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, UPDATE, Y, Family, Param
from pfscreen.models.blocks import band_zc, inside, nonwindup_mode, nonwindup_zc
from pfscreen.models.governors.common import inv_t, negative, ordered, positive, problems, require_within, zero_tc

R, RT, TR, TF, TG, VELM, GMAX, GMIN, TW, AT, DTURB, QNL, NREF = range(13)
G_FLOOR = 1e-4


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    for k in range(x.shape[1]):
        e, c, g, q = x[0, k], x[1, k], x[2, k], x[3, k]
        dw, dpref = u[0, k] - 1.0, u[1, k]
        tf, r, tr, velm = p[TF, k], p[RT, k], p[TR, k], p[VELM, k]
        lo, hi = p[GMIN, k], p[GMAX, k]
        de = (p[NREF, k] + p[R, k] * dpref / p[AT, k] - dw - p[R, k] * c - e) / tf
        v = e / (r * tr) + de / r
        raw = min(velm, max(-velm, v))
        if flags & UPDATE:
            mode[0, k] = nonwindup_mode(c, raw, lo, hi)
            if mode[0, k] != 0.0:
                x[1, k] = c = hi if mode[0, k] > 0 else lo
                de = (p[NREF, k] + p[R, k] * dpref / p[AT, k] - dw - p[R, k] * c - e) / tf
                v = e / (r * tr) + de / r
                raw = min(velm, max(-velm, v))
        gf = g if g > G_FLOOR else G_FLOOR
        dgf = 1.0 if g > G_FLOOR else 0.0
        h = (q / gf) ** 2
        dh_dq = 2.0 * q / (gf * gf)
        dh_dg = -2.0 * q * q / (gf * gf * gf) * dgf
        if p[TW, k] == 0.0:            # no water inertia: flow algebraic, q = g (h = 1)
            h, dh_dq, dh_dg = 1.0, 0.0, 0.0
        if flags & Y:
            at, qn = p[AT, k], p[QNL, k]
            y[0, k] = at * h * (q - qn) - p[DTURB, k] * g * dw
            if jac:
                Yx[k, 0, 3] = at * (dh_dq * (q - qn) + h)
                Yx[k, 0, 2] = at * dh_dg * (q - qn) - p[DTURB, k] * dw
                Yu[k, 0, 0] = -p[DTURB, k] * g
        if flags & F:
            free = 1.0 if mode[0, k] == 0.0 else 0.0
            f[0, k] = de
            f[1, k] = raw * free
            ig = inv_t(p[TG, k])
            f[2, k] = (c - g) * ig
            if p[TW, k] > 0.0:
                f[3, k] = (1.0 - h) / p[TW, k]
            else:
                f[3, k] = g - q
            zc[0, k] = nonwindup_zc(c, raw, lo, hi, mode[0, k])
            zc[1, k] = band_zc(v, -velm, velm)
            if jac:
                # de/dt partials
                a_e, a_c, a_w, a_d = -1.0 / tf, -p[R, k] / tf, -1.0 / tf, p[R, k] / (p[AT, k] * tf)
                Jx[k, 0, 0], Jx[k, 0, 1] = a_e, a_c
                Ju[k, 0, 0], Ju[k, 0, 1] = a_w, a_d
                gv = free * inside(v, -velm, velm)
                Jx[k, 1, 0] = gv * (1.0 / (r * tr) + a_e / r)
                Jx[k, 1, 1] = gv * a_c / r
                Ju[k, 1, 0] = gv * a_w / r
                Ju[k, 1, 1] = gv * a_d / r
                Jx[k, 2, 1], Jx[k, 2, 2] = ig, -ig
                if p[TW, k] > 0.0:
                    Jx[k, 3, 2] = -dh_dg / p[TW, k]
                    Jx[k, 3, 3] = -dh_dq / p[TW, k]
                else:
                    Jx[k, 3, 2], Jx[k, 3, 3] = 1.0, -1.0


def initialize(p, sig):
    pm0 = np.asarray(sig["PM"], float)
    q0 = pm0 / p[AT] + p[QNL]
    require_within(q0, p[GMIN], p[GMAX], "the gate opening PM0/At + qNL the dispatch needs", names="GMIN, GMAX")
    p[NREF] = p[R] * q0
    return np.array([np.zeros_like(q0), q0.copy(), q0.copy(), q0.copy()]), {}


def algebraic(p):
    return zero_tc(p, [None, None, TG, TW])


def check(p):
    out = ordered(p, GMIN, GMAX, ("GMIN", "GMAX")) + negative(p, {"Tg": TG, "TW": TW})
    out += positive(p, {"r": RT, "Tr": TR, "Tf": TF, "At": AT})
    out += problems(p, p[VELM] < 0.0, "VELM", lambda k: f"VELM = {p[VELM, k]:g}: the gate velocity limit must not be negative")
    return out


FAMILY = Family(
    name="HYGOV", role="governor",
    params=(Param("R", "pu", "permanent droop", positive=True),
            Param("r", "pu", "temporary droop", positive=True),
            Param("Tr", "s", "governor (reset) time constant", positive=True),
            Param("Tf", "s", "filter time constant", positive=True),
            Param("Tg", "s", "gate servo time constant", nonneg=True),
            Param("VELM", "pu/s", "gate velocity limit"),
            Param("GMAX", "pu", "maximum gate opening"),
            Param("GMIN", "pu", "minimum gate opening"),
            Param("TW", "s", "water inertia time constant", nonneg=True),
            Param("At", "pu", "turbine gain", positive=True),
            Param("Dturb", "pu", "turbine damping", default=0.0),
            Param("qNL", "pu", "no-load water flow", default=0.0)),
    states=("filter", "desired_gate", "gate", "flow"), inputs=("OMEGA", "DPREF"), outputs=("PM",),
    feedthrough=("OMEGA",), derived=("nref",), n_zc=2, kinks=(1,), nonwindup=(0,),
    n_modes=1, initialize=initialize, kernel=kernel,
    check=check, algebraic=algebraic, doc=__doc__,
    source="PSS/E Model Library (HYGOV); OpenIPSL PSSE.TG.HYGOV; PowerSimulationsDynamics HydroTurbineGov")
