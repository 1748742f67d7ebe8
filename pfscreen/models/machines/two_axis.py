"""Two-axis synchronous machine (fourth order), the paper's and PSAT's model.

States δ (rad), ω (pu of synchronous speed), e'q, e'd (pu on MBASE). Park frame
v_d + j v_q = V e^{-j(δ - π/2)}; the stator is algebraic:

    v_q + ra i_q = e'q - x'd i_d,          v_d + ra i_d = e'd + x'q i_q
    pe = v_d i_d + v_q i_q + ra (i_d² + i_q²)        (air-gap power)
    dδ/dt   = ω_b (ω - 1)
    dω/dt   = (PM - pe - D (ω - 1)) / (2H)           (H = ∞: an infinite bus, ω stays 1)
    de'q/dt = (EFD - e'q - (xd - x'd) i_d) / T'd0
    de'd/dt = (-e'd + (xq - x'q) i_q) / T'q0

Torque and power are not distinguished (pe is used as the electrical torque), as in
PSAT's order-IV machine. IFD = e'q + (xd - x'd) i_d is the field current in the EFD base
(equal to EFD at steady state). Source: Sauer & Pai, *Power System Dynamics and
Stability*, §7 (two-axis model); PSAT's machine order IV.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, Y, Family, Param
from pfscreen.models.scratch import keep, noref

H, D, RA, XD, XD1, XQ, XQ1, TD01, TQ01, OMEGA_B = range(10)


@njit(cache=True)
def stator(p, k, delta, eq1, ed1, vr, vi, g):
    """i_d, i_q, the injected current (Ir, Ii) and pe of device k; with g of shape
    (5, 5) (empty: skipped) also their gradients, rows (id, iq, Ir, Ii, pe), columns
    (δ, e'q, e'd, vr, vi). Shared with the classical machine."""
    ra, xd1, xq1 = p[RA, k], p[XD1, k], p[XQ1, k]
    s, c = np.sin(delta), np.cos(delta)
    vd = vr * s - vi * c
    vq = vr * c + vi * s
    a, b = ed1 - vd, eq1 - vq
    det = ra * ra + xd1 * xq1
    id_ = (ra * a + xq1 * b) / det
    iq = (ra * b - xd1 * a) / det
    Ir = id_ * s + iq * c
    Ii = iq * s - id_ * c
    pe = vd * id_ + vq * iq + ra * (id_ * id_ + iq * iq)
    if g.shape[0] > 0:
        # local variables: 0 δ, 1 e'q, 2 e'd, 3 vr, 4 vi
        dvd = (vq, 0.0, 0.0, s, -c)
        dvq = (-vd, 0.0, 0.0, c, s)
        for j in range(5):
            da = (1.0 if j == 2 else 0.0) - dvd[j]
            db = (1.0 if j == 1 else 0.0) - dvq[j]
            did = (ra * da + xq1 * db) / det
            diq = (ra * db - xd1 * da) / det
            g[0, j] = did
            g[1, j] = diq
            g[2, j] = s * did + c * diq
            g[3, j] = s * diq - c * did
            g[4, j] = dvd[j] * id_ + vd * did + dvq[j] * iq + vq * diq + 2.0 * ra * (id_ * did + iq * diq)
        g[2, 0] += id_ * c - iq * s
        g[3, 0] += iq * c + id_ * s
    return id_, iq, Ir, Ii, pe


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    g_ = np.zeros((5, 5)) if jac else np.zeros((0, 0))
    g = noref(g_)                        # models/scratch.py
    for k in range(x.shape[1]):
        delta, omega, eq1, ed1 = x[0, k], x[1, k], x[2, k], x[3, k]
        vr, vi, efd, pm = u[0, k], u[1, k], u[2, k], u[3, k]
        id_, iq, Ir, Ii, pe = stator(p, k, delta, eq1, ed1, vr, vi, g)
        kd = p[XD, k] - p[XD1, k]
        kq = p[XQ, k] - p[XQ1, k]
        if flags & Y:
            y[0, k], y[1, k], y[2, k], y[3, k] = Ir, Ii, omega, eq1 + kd * id_
            if jac:
                # g columns (δ, e'q, e'd, vr, vi) -> states (0, 2, 3) and inputs (0, 1)
                for r in range(2):
                    Yx[k, r, 0], Yx[k, r, 2], Yx[k, r, 3] = g[2 + r, 0], g[2 + r, 1], g[2 + r, 2]
                    Yu[k, r, 0], Yu[k, r, 1] = g[2 + r, 3], g[2 + r, 4]
                Yx[k, 2, 1] = 1.0
                Yx[k, 3, 0], Yx[k, 3, 2], Yx[k, 3, 3] = kd * g[0, 0], 1.0 + kd * g[0, 1], kd * g[0, 2]
                Yu[k, 3, 0], Yu[k, 3, 1] = kd * g[0, 3], kd * g[0, 4]
        if flags & F:
            inv2h = 0.0 if not np.isfinite(p[H, k]) else 0.5 / p[H, k]
            dw = omega - 1.0
            f[0, k] = p[OMEGA_B, k] * dw
            f[1, k] = (pm - pe - p[D, k] * dw) * inv2h
            f[2, k] = (efd - eq1 - kd * id_) / p[TD01, k]
            f[3, k] = (kq * iq - ed1) / p[TQ01, k]
            if jac:
                Jx[k, 0, 1] = p[OMEGA_B, k]
                Jx[k, 1, 1] = -p[D, k] * inv2h
                Ju[k, 1, 3] = inv2h
                Ju[k, 2, 2] = 1.0 / p[TD01, k]
                Jx[k, 2, 2] = -1.0 / p[TD01, k]
                Jx[k, 3, 3] = -1.0 / p[TQ01, k]
                for j, col in ((0, 0), (1, 2), (2, 3)):
                    Jx[k, 1, col] += -g[4, j] * inv2h
                    Jx[k, 2, col] += -kd * g[0, j] / p[TD01, k]
                    Jx[k, 3, col] += kq * g[1, j] / p[TQ01, k]
                for j, col in ((3, 0), (4, 1)):
                    Ju[k, 1, col] += -g[4, j] * inv2h
                    Ju[k, 2, col] += -kd * g[0, j] / p[TD01, k]
                    Ju[k, 3, col] += kq * g[1, j] / p[TQ01, k]
    keep(g_)


def initialize(p, sig):
    """States from the terminal voltage and current (pu on MBASE, network frame)."""
    V = sig["VTR"] + 1j * sig["VTI"]
    I = sig["ITR"] + 1j * sig["ITI"]
    ra, xd, xd1, xq, xq1 = p[RA], p[XD], p[XD1], p[XQ], p[XQ1]
    delta = np.angle(V + (ra + 1j * xq) * I)
    rot = np.exp(-1j * (delta - np.pi / 2))
    vdq, idq = V * rot, I * rot
    vd, vq, id_, iq = vdq.real, vdq.imag, idq.real, idq.imag
    eq1 = vq + ra * iq + xd1 * id_
    ed1 = vd + ra * id_ - xq1 * iq
    pm = vd * id_ + vq * iq + ra * (id_ ** 2 + iq ** 2)
    efd = eq1 + (xd - xd1) * id_
    x0 = np.array([delta, np.ones_like(delta), eq1, ed1])
    return x0, {"EFD": efd, "PM": pm, "OMEGA": np.ones_like(delta), "IFD": efd}


def check(p):
    out = []
    for k in range(p.shape[1]):
        if p[XD1, k] > p[XD, k]:
            out.append((k, "xd_prime", f"x'd = {p[XD1, k]:g} exceeds xd = {p[XD, k]:g}"))
        if p[XQ1, k] > p[XQ, k]:
            out.append((k, "xq_prime", f"x'q = {p[XQ1, k]:g} exceeds xq = {p[XQ, k]:g}"))
    return out


FAMILY = Family(
    name="two_axis", role="machine",
    params=(Param("H", "s", "inertia constant on MBASE (inf: infinite bus)", positive=True, allow_inf=True),
            Param("D", "pu", "damping, pu power per pu speed deviation", default=0.0, nonneg=True),
            Param("ra", "pu", "armature resistance", default=0.0, nonneg=True),
            Param("xd", "pu", "d-axis synchronous reactance", positive=True),
            Param("xd_prime", "pu", "d-axis transient reactance", positive=True),
            Param("xq", "pu", "q-axis synchronous reactance", positive=True),
            Param("xq_prime", "pu", "q-axis transient reactance", positive=True),
            Param("Td0_prime", "s", "d-axis open-circuit transient time constant", positive=True),
            Param("Tq0_prime", "s", "q-axis open-circuit transient time constant", positive=True)),
    states=("delta", "omega", "eq_p", "ed_p"),
    inputs=("VTR", "VTI", "EFD", "PM"), feedthrough=("VTR", "VTI"),
    outputs=("ITR", "ITI", "OMEGA", "IFD"),
    unit_params=("omega_b",),
    initialize=initialize, kernel=kernel, check=check, angle_state="delta",
    doc=__doc__, source="Sauer & Pai §7; PSAT machine order IV")
