"""Classical synchronous machine: a constant voltage e' behind the transient reactance.

States δ (rad), ω (pu). e' = e'q (rotor q axis, e'd = 0) is fixed at its initial value
(a derived parameter); the stator is the two-axis one with x'q = x'd:

    v_q + ra i_q = e'q - x'd i_d,     v_d + ra i_d = x'd i_q
    dδ/dt = ω_b (ω - 1),    dω/dt = (PM - pe - D (ω - 1)) / (2H)

H = ∞ makes an infinite bus. pe is the air-gap power, used as the torque. It takes no
exciter (EFD is unused; IFD = e'q). Source: Kundur, *Power System Stability and
Control*, §13.3 (the classical model); Sauer & Pai §7.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, Y, Family, Param
from pfscreen.models.machines.two_axis import stator
from pfscreen.models.scratch import keep, noref

H, D, RA, XD1, OMEGA_B, EQ1 = range(6)


@njit(cache=True)
def _stator(p, k, delta, vr, vi, g, q):
    # two_axis.stator reads ra, x'd, x'q from its own rows: pass them in a small array q (9, 1)
    q[2, 0], q[4, 0], q[6, 0] = p[RA, k], p[XD1, k], p[XD1, k]
    return stator(q, 0, delta, p[EQ1, k], 0.0, vr, vi, g)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    g_, q_ = (np.zeros((5, 5)) if jac else np.zeros((0, 0))), np.zeros((9, 1))
    g, q = noref(g_), noref(q_)          # models/scratch.py
    for k in range(x.shape[1]):
        delta, omega = x[0, k], x[1, k]
        vr, vi, pm = u[0, k], u[1, k], u[2, k]
        id_, iq, Ir, Ii, pe = _stator(p, k, delta, vr, vi, g, q)
        if flags & Y:
            y[0, k], y[1, k], y[2, k], y[3, k] = Ir, Ii, omega, p[EQ1, k]
            if jac:
                for r in range(2):
                    Yx[k, r, 0] = g[2 + r, 0]
                    Yu[k, r, 0], Yu[k, r, 1] = g[2 + r, 3], g[2 + r, 4]
                Yx[k, 2, 1] = 1.0
        if flags & F:
            inv2h = 0.0 if not np.isfinite(p[H, k]) else 0.5 / p[H, k]
            dw = omega - 1.0
            f[0, k] = p[OMEGA_B, k] * dw
            f[1, k] = (pm - pe - p[D, k] * dw) * inv2h
            if jac:
                Jx[k, 0, 1] = p[OMEGA_B, k]
                Jx[k, 1, 1] = -p[D, k] * inv2h
                Jx[k, 1, 0] = -g[4, 0] * inv2h
                Ju[k, 1, 0], Ju[k, 1, 1] = -g[4, 3] * inv2h, -g[4, 4] * inv2h
                Ju[k, 1, 2] = inv2h
    keep((g_, q_))


def initialize(p, sig):
    V = sig["VTR"] + 1j * sig["VTI"]
    I = sig["ITR"] + 1j * sig["ITI"]
    E = V + (p[RA] + 1j * p[XD1]) * I
    delta = np.angle(E)
    p[EQ1] = np.abs(E)
    pm = (V * np.conj(I)).real + p[RA] * np.abs(I) ** 2
    one = np.ones_like(delta)
    return np.array([delta, one]), {"EFD": p[EQ1].copy(), "PM": pm, "OMEGA": one, "IFD": p[EQ1].copy()}


FAMILY = Family(
    name="classical", role="machine",
    params=(Param("H", "s", "inertia constant on MBASE (inf: infinite bus)", positive=True, allow_inf=True),
            Param("D", "pu", "damping, pu power per pu speed deviation", default=0.0, nonneg=True),
            Param("ra", "pu", "armature resistance", default=0.0, nonneg=True),
            Param("xd_prime", "pu", "transient reactance", positive=True)),
    states=("delta", "omega"),
    inputs=("VTR", "VTI", "PM"), feedthrough=("VTR", "VTI"),
    outputs=("ITR", "ITI", "OMEGA", "IFD"),
    unit_params=("omega_b",), derived=("e_p",),
    initialize=initialize, kernel=kernel, angle_state="delta",
    doc=__doc__, source="Kundur §13.3; Sauer & Pai §7")
