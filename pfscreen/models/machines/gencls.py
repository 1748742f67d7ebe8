"""GENCLS: PSS/E classical generator — a constant voltage behind the generator's ZSORCE.

DYR record ``bus 'GENCLS' id  H D`` (H s on MBASE; D pu power per pu speed deviation).
The internal impedance is the generator's ZSORCE R + jX from the power-flow data (unit
parameters ``r_source``, ``x_source``, pu on MBASE; PSS/E uses ZSORCE for GENCLS, there
is no reactance in the record). States δ (rad, angle of the internal voltage = PSS/E ANGL)
and ω (pu speed); the internal voltage magnitude E' is fixed at its initial value
(derived ``e_p``). Frames and stator as in ``machines/common.py`` with e''d = 0, e''q = E':

    V + (R_s + j X_s) I = E' e^{j δ}
    dδ/dt = ω_b (ω - 1),   dω/dt = (PM - Te - D (ω - 1))/(2H),   Te = E' i_q

Te is the air-gap power. Unlike PSS/E's detailed machines (``common.py``), GENCLS's swing
is a plain power balance: no division of PM by the speed. Evidence: OpenIPSL
``Machines/PSSE/GENCLS.mo`` (der(omega) = (P_0/S_b - P - D omega)/(2H)), PowerSimulations-
Dynamics.jl's GENCLS (BaseMachine + SingleMass with a constant τm: the same to first order),
and PSS/E's own OMIB run (``reference/psse/cases/Test01``, D = 2, H = 3.148): the fitted
decay rate of its swing, 0.15885 1/s, is this form's 0.15883, while the torque form
(PM - D Δω)/ω would add PM to D and give 0.1985. H = 0 is PSS/E's infinite bus: the speed
derivative is 0, so ω stays 1 and δ fixed. Inputs VTR, VTI, PM (no field: EFD is not an
input); outputs ITR, ITI, OMEGA, and IFD = E' (constant, for a caller that reads a field
current). No limits.

Parameter order: PowerSystems.jl's PSS/E mapping (ClsShaft: H 1, D 2; BaseMachine takes
X'd from the generator) and OpenIPSL ``Machines/PSSE/GENCLS.mo`` (H = 0 means an infinite
bus: "in PSS/E setting [H] to zero is equivalent to removing the swing equation").
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, Y, Family, InitError, Param
from pfscreen.models.machines.common import stator, swing
from pfscreen.models.scratch import keep, noref

H, D, OMEGA_B, RS, XS, EP = range(6)
COLS = np.array([0, -1, -2], dtype=np.int64)      # Te primitives: δ, VTR, VTI


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    jac = (flags & JAC) != 0
    g_, dte_ = (np.zeros((4, 5)) if jac else np.zeros((0, 0))), np.zeros(3)
    g, dte = noref(g_), noref(dte_)      # models/scratch.py
    for k in range(x.shape[1]):
        delta, omega = x[0, k], x[1, k]
        vr, vi, pm = u[0, k], u[1, k], u[2, k]
        e = p[EP, k]
        s, c = np.sin(delta), np.cos(delta)
        id_, iq, Ir, Ii = stator(p[RS, k], p[XS, k], s, c, 0.0, e, vr, vi, g)
        if flags & Y:
            y[0, k], y[1, k], y[2, k], y[3, k] = Ir, Ii, omega, e
            if jac:
                for r in range(2):
                    Yx[k, r, 0] = g[2 + r, 0]
                    Yu[k, r, 0], Yu[k, r, 1] = g[2 + r, 3], g[2 + r, 4]
                Yx[k, 2, 1] = 1.0
        if flags & F:
            if jac:
                dte[0], dte[1], dte[2] = e * g[1, 0], e * g[1, 3], e * g[1, 4]
            swing(flags, k, omega, pm, e * iq, dte, p[H, k], p[D, k], p[OMEGA_B, k], f, Jx, Ju, COLS, 2, False)
    keep((g_, dte_))


def initialize(p, sig):
    V = sig["VTR"] + 1j * sig["VTI"]
    I = sig["ITR"] + 1j * sig["ITI"]
    bad = np.flatnonzero(~((p[XS] > 0) | (p[RS] > 0)))
    if len(bad):
        raise InitError([(int(k), "GENCLS needs the generator's ZSORCE (R + jX, pu on MBASE) as its internal "
                                  "impedance; it is zero") for k in bad])
    E = V + (p[RS] + 1j * p[XS]) * I
    p[EP] = np.abs(E)
    one = np.ones(len(V))
    pm = (E * np.conj(I)).real
    return np.array([np.angle(E), one]), {"EFD": p[EP].copy(), "PM": pm, "OMEGA": one, "IFD": p[EP].copy()}


def check(p):
    return [(k, "H", f"GENCLS at a generator without ZSORCE (R = {p[RS, k]:g}, X = {p[XS, k]:g}): its internal "
                     f"impedance is ZSORCE")
            for k in range(p.shape[1]) if p[XS, k] == 0 and p[RS, k] == 0]


FAMILY = Family(
    name="GENCLS", role="machine",
    params=(Param("H", "s", "inertia constant on MBASE (0: an infinite bus)", nonneg=True),
            Param("D", "pu", "speed damping, pu power (MBASE) per pu speed deviation", nonneg=True)),
    states=("delta", "omega"),
    inputs=("VTR", "VTI", "PM"), feedthrough=("VTR", "VTI"),
    outputs=("ITR", "ITI", "OMEGA", "IFD"),
    unit_params=("omega_b", "r_source", "x_source"), derived=("e_p",),
    initialize=initialize, kernel=kernel, check=check, angle_state="delta", doc=__doc__,
    source="PSS/E Model Library GENCLS; OpenIPSL Machines/PSSE/GENCLS.mo; PowerSystems.jl PSS/E mapping")
