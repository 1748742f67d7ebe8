"""IEEE DC1-type exciter with a voltage-measurement lag (the paper's and PSAT's AVR
type II).

States vm (measured voltage), vr (amplifier output), rf (rate feedback), vf (= EFD),
all pu. With kf = Kf/Tf:

    dvm/dt = (VT - vm) / Tr
    dvr/dt = (Ka (vref + DVREF + VS - vm - rf - kf vf) - vr) / Ta     vr in [vrmin, vrmax]
    drf/dt = -(kf vf + rf) / Tf
    dvf/dt = (vr - (Ke + Se(vf)) vf) / Te,        Se(vf) = Ae exp(Be |vf|)

The amplifier limit is non-windup (vr is held at the limit while its derivative points
outward). vref is chosen at initialization so that the operating point is an
equilibrium. Source: IEEE Std 421.5 (DC1A, simplified), PSAT's AVR type II.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, UPDATE, Y, Family, InitError, Param, limit_fix
from pfscreen.models.blocks import nonwindup_mode, nonwindup_zc

KA, TA, KF, TF, KE, TE, TR, AE, BE, VRMAX, VRMIN, VREF = range(12)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    for k in range(x.shape[1]):
        vm, vr, rf, vf = x[0, k], x[1, k], x[2, k], x[3, k]
        vt, vs, dvref = u[0, k], u[1, k], u[2, k]
        kf = p[KF, k] / p[TF, k]
        lo, hi = p[VRMIN, k], p[VRMAX, k]
        raw = (p[KA, k] * (p[VREF, k] + dvref + vs - vm - rf - kf * vf) - vr) / p[TA, k]
        if flags & UPDATE:
            mode[0, k] = nonwindup_mode(vr, raw, lo, hi)
            if mode[0, k] != 0.0:
                x[1, k] = vr = hi if mode[0, k] > 0 else lo
        if flags & Y:
            y[0, k] = vf
            if jac:
                Yx[k, 0, 3] = 1.0
        if flags & F:
            free = 1.0 if mode[0, k] == 0.0 else 0.0
            se = p[AE, k] * np.exp(p[BE, k] * abs(vf))
            f[0, k] = (vt - vm) / p[TR, k]
            f[1, k] = raw * free
            f[2, k] = -(kf * vf + rf) / p[TF, k]
            f[3, k] = (vr - (p[KE, k] + se) * vf) / p[TE, k]
            zc[0, k] = nonwindup_zc(vr, raw, lo, hi, mode[0, k])
            if jac:
                Jx[k, 0, 0] = -1.0 / p[TR, k]
                Ju[k, 0, 0] = 1.0 / p[TR, k]
                g = free * p[KA, k] / p[TA, k]
                Jx[k, 1, 0], Jx[k, 1, 2], Jx[k, 1, 3] = -g, -g, -g * kf
                Jx[k, 1, 1] = -free / p[TA, k]
                Ju[k, 1, 1], Ju[k, 1, 2] = g, g
                Jx[k, 2, 3], Jx[k, 2, 2] = -kf / p[TF, k], -1.0 / p[TF, k]
                Jx[k, 3, 1] = 1.0 / p[TE, k]
                Jx[k, 3, 3] = -(p[KE, k] + se * (1.0 + p[BE, k] * abs(vf))) / p[TE, k]


def initialize(p, sig):
    vf0, vt = sig["EFD"], sig["VT"]
    vr0 = (p[KE] + p[AE] * np.exp(p[BE] * np.abs(vf0))) * vf0
    bad = np.flatnonzero((vr0 > p[VRMAX] + 1e-12) | (vr0 < p[VRMIN] - 1e-12))
    if len(bad):
        raise InitError([(int(k), f"the operating point needs an amplifier output vr0 = {vr0[k]:.4g} pu, "
                                   f"outside [vrmin, vrmax] = [{p[VRMIN, k]:g}, {p[VRMAX, k]:g}]",
                          limit_fix(vr0[k], p[VRMIN, k], p[VRMAX, k], "vrmin, vrmax")) for k in bad])
    p[VREF] = vt + vr0 / p[KA] - sig.get("VS", 0.0)
    return np.array([vt.copy(), vr0, -p[KF] / p[TF] * vf0, vf0.copy()]), {}


def check(p):
    return [(k, "vrmin", f"vrmin = {p[VRMIN, k]:g} must be below vrmax = {p[VRMAX, k]:g}")
            for k in range(p.shape[1]) if not p[VRMIN, k] < p[VRMAX, k]]


FAMILY = Family(
    name="ieee_dc1", role="exciter",
    params=(Param("Ka", "pu", "amplifier gain", positive=True),
            Param("Ta", "s", "amplifier time constant", positive=True),
            Param("Kf", "pu", "rate-feedback gain", nonneg=True),
            Param("Tf", "s", "rate-feedback time constant", positive=True),
            Param("Ke", "pu", "exciter self-excitation constant", nonneg=True),
            Param("Te", "s", "exciter time constant", positive=True),
            Param("Tr", "s", "voltage-measurement time constant", positive=True),
            Param("Ae", "pu", "saturation coefficient", default=0.0, nonneg=True),
            Param("Be", "1/pu", "saturation exponent", default=0.0, nonneg=True),
            Param("vrmax", "pu", "amplifier upper limit"),
            Param("vrmin", "pu", "amplifier lower limit")),
    states=("vm", "vr", "rf", "efd"),
    inputs=("VT", "VS", "DVREF"), outputs=("EFD",), derived=("vref",),
    n_zc=1, nonwindup=(0,), n_modes=1, initialize=initialize, kernel=kernel, check=check,
    doc=__doc__, source="IEEE Std 421.5 DC1A (simplified); PSAT AVR type II")
