"""What the PSS/E synchronous-machine models share: the network interface, the swing
equation, saturation, the subtransient rotor core of GENROU/GENROE/GENSAL/GENSAE, their
initialization and parameter checks. (The registry skips this module: no model here.)

Frames and signs. Rotor angle δ is the angle of the q axis in the network frame (PSS/E's
ANGL channel); the Park frame is v_d + j v_q = V e^{-j(δ - π/2)}, so
v_d = vr sin δ - vi cos δ, v_q = vr cos δ + vi sin δ, and the current injected into the
network is I = (i_d + j i_q) e^{j(δ - π/2)}. Generator convention: i flows out of the
machine. Everything per unit on MBASE.

Network interface (stator, algebraic). PSS/E represents a generator in the network by a
Norton source behind its ZSORCE, so the stator impedance the network sees is ZSORCE:

    V + (R_s + j X_s) I = E'' = e''_d + j e''_q           (speed not applied: ψ'' = E'')

with R_s + j X_s = ZSORCE (unit parameters ``r_source``, ``x_source``, pu on MBASE).
That is also why GENROU/GENSAL have no armature-resistance parameter: PSS/E takes R_a
from ZSORCE R. PSS/E requires ZSORCE X = X''d; ``check`` reports a record whose X''d
differs from its generator's ZSORCE X (the stator then uses ZSORCE X, as PSS/E's
network does, and X''d enters only the rotor equations: our reading of PSS/E's Norton
interface, not checked against a PSS/E run with mismatched data; OpenIPSL and
PowerSimulationsDynamics.jl use X''d throughout). Without a known ZSORCE X (``x_source``
<= 0 or NaN) the stator uses X''d.

Swing equation of PSS/E's detailed machines (GENROU, GENROE, GENSAL, GENSAE): mechanical
power converted to torque by the speed, the damping D (pu power per pu speed) on the
speed deviation inside that conversion, the electrical torque the air-gap torque of the
subtransient flux, no speed factor in the stator:

    dδ/dt = ω_b (ω - 1)
    dω/dt = ((PM - D (ω - 1)) / ω - Te) / (2H),      Te = e''_d i_d + e''_q i_q

Te equals the air-gap power P + R_s |I|². Evidence: OpenIPSL ``Electrical/Machines/PSSE/
BaseClasses/baseMachine.mo`` (der(w) = ((PMECH - D w)/(w + 1) - Te)/(2H), Te = ψ_d i_q -
ψ_q i_d, ud = -ψ_q - R_a i_d without speed); PowerSimulationsDynamics.jl (``SingleMass``:
(τm - τe - D (ω - 1)/ω)/(2H), its PSS/E governors TGOV1/GAST/HYGOV supplying τm = Pm/ω,
τe the air-gap power); and PSS/E's own runs of the three-bus GENROU and GENSAL cases
(``reference/psse``), which this form reproduces to 0.004° / 0.002° over 20 s while the
form without the speed factor (PM - D Δω - Te) misses them by 0.045° / 0.017°
(``tests/models/test_machines.py``). GENCLS is different: a plain power balance
(PM - Te - D Δω)/(2H) (see ``gencls.py`` for the evidence), ``swing(per_speed=False)``.
H = 0 makes an infinite bus (the speed derivative is 0).

Saturation (PSS/E): Se(ψ) fitted through S(1.0) and S(1.2):
  quadratic (GENROU, GENSAL)    Se = B (ψ - A)² / ψ for ψ > A, else 0
  exponential (GENROE, GENSAE)  Se = S(1.0) ψ^X, X = ln(S(1.2)/S(1.0)) / ln 1.2
Saturation is off unless both S(1.0) > 0 and S(1.2) > 0 (OpenIPSL, PowerSystems.jl).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import F, JAC, Y
from pfscreen.models.blocks import quadratic_saturation, quadratic_saturation_coefficients, quadratic_saturation_valid
from pfscreen.models.scratch import keep, noref

QUADRATIC, EXPONENTIAL = 0, 1
# what the saturation function is evaluated on (and what its d-axis term multiplies)
SAT_PSI, SAT_EQP = 0, 1       # |ψ''| (times ψ''d; and the q axis), or E'q (times E'q; d axis only)

# standard constant layout handed to the core (filled per device by each model's kernel)
C_TDO1, C_TDO2, C_TQO1, C_TQO2, C_H, C_D, C_XD, C_XQ, C_XD1, C_XQ1, C_X2, C_XL, C_SA, C_SB, C_RS, C_XS, C_WB = range(17)
NC = 17
# primitive variables of the electrical part: δ, E'q, ψkd, q1, q2, vr, vi
P_DELTA, P_EQ1, P_PSIKD, P_Q1, P_Q2, P_VR, P_VI = range(7)
NP = 7


@njit(inline="always", cache=True)
def saturation(kind, psi, a, b):
    """Se(ψ) and dSe/dψ; ``a``, ``b`` from ``saturation_coefficients``."""
    if b == 0.0 or psi <= 0.0:
        return 0.0, 0.0
    if kind == EXPONENTIAL:
        se = b * psi ** a
        return se, a * se / psi
    return quadratic_saturation(psi, a, b)


def saturation_coefficients(kind, s10, s12):
    """(a, b) rows for ``saturation``: quadratic (A, B); exponential (X, S(1.0))."""
    s10 = np.asarray(s10, float)
    s12 = np.asarray(s12, float)
    if kind == QUADRATIC:
        return quadratic_saturation_coefficients(s10, s12)
    on = (s10 > 0) & (s12 > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(on, np.log(s12 / s10) / np.log(1.2), 0.0)
    return x, np.where(on, s10, 0.0)


def stator_impedance(ra, xs, x2):
    """The stator impedance R_s + j X_s: ZSORCE, or R + j X''d where ZSORCE X is unknown."""
    xs = np.asarray(xs, float)
    return np.asarray(ra, float) + 1j * np.where(np.isfinite(xs) & (xs > 0), xs, x2)


@njit(inline="always", cache=True)
def stator_x(xs, x2):
    return xs if xs > 0.0 else x2


@njit(inline="always", cache=True)
def stator(ra, xs, s, c, ed, eq, vr, vi, g):
    """i_d, i_q and the injected current (Ir, Ii) of V + (ra + j xs) I = e''_d + j e''_q;
    with g of shape (4, 5) (else empty) their gradients, rows (id, iq, Ir, Ii), columns
    (δ, e''_d, e''_q, vr, vi)."""
    vd = vr * s - vi * c
    vq = vr * c + vi * s
    det = ra * ra + xs * xs
    a, b = ed - vd, eq - vq
    id_ = (ra * a + xs * b) / det
    iq = (ra * b - xs * a) / det
    Ir = id_ * s + iq * c
    Ii = iq * s - id_ * c
    if g.shape[0] > 0:
        dvd = (vq, 0.0, 0.0, s, -c)
        dvq = (-vd, 0.0, 0.0, c, s)
        for j in range(5):
            da = (1.0 if j == 1 else 0.0) - dvd[j]
            db = (1.0 if j == 2 else 0.0) - dvq[j]
            did = (ra * da + xs * db) / det
            diq = (ra * db - xs * da) / det
            g[0, j] = did
            g[1, j] = diq
            g[2, j] = s * did + c * diq
            g[3, j] = s * diq - c * did
        g[2, 0] += id_ * c - iq * s
        g[3, 0] += iq * c + id_ * s
    return id_, iq, Ir, Ii


@njit(inline="always", cache=True)
def swing(flags, k, omega, pm, te, dte, H, D, wb, f, Jx, Ju, cols, pm_input, per_speed):
    """dδ/dt, dω/dt into f[0:2, k]: with ``per_speed`` PSS/E's detailed-machine form
    ((PM - D Δω)/ω - Te)/(2H), else GENCLS's power balance (PM - Te - D Δω)/(2H); H = 0
    is an infinite bus (ω stays put). With JAC their partials: ``dte`` is ∂Te over the
    primitives whose columns (state index, or -1 - input index) are ``cols``; PM is
    input ``pm_input``."""
    inv2h = 0.5 / H if H > 0.0 else 0.0
    dw = omega - 1.0
    f[0, k] = wb * dw
    if per_speed:
        f[1, k] = ((pm - D * dw) / omega - te) * inv2h
    else:
        f[1, k] = (pm - te - D * dw) * inv2h
    if flags & JAC:
        Jx[k, 0, 1] = wb
        if per_speed:
            Jx[k, 1, 1] = -(pm + D) / (omega * omega) * inv2h
            Ju[k, 1, pm_input] = inv2h / omega
        else:
            Jx[k, 1, 1] = -D * inv2h
            Ju[k, 1, pm_input] = inv2h
        for j in range(len(cols)):
            add(Jx, Ju, k, 1, cols[j], -dte[j] * inv2h)


@njit(inline="always", cache=True)
def add(Ax, Au, k, row, col, v):
    """Accumulate v into the partial of row ``row`` by column ``col``: ∂/∂state ``col``
    (in Ax: Jx or Yx) for col >= 0, ∂/∂input ``-1 - col`` (in Au: Ju or Yu) for
    -100 < col < 0; col <= -100: no such variable."""
    if col >= 0:
        Ax[k, row, col] += v
    elif col > -100:
        Au[k, row, -1 - col] += v


@njit(cache=True, inline="always")
def subtransient(flags, k, C, x, u, f, y, Jx, Ju, Yx, Yu, salient, sat_kind, sat_arg, W, cols, per_speed):
    """One device of GENROU/GENROE (salient = False; states δ, ω, E'q, E'd, ψkd, ψkq) or
    GENSAL/GENSAE (salient = True; states δ, ω, E'q, ψkd, ψ''q); inputs VTR, VTI, EFD, PM;
    outputs ITR, ITI, OMEGA, IFD. ``C`` holds the device's constants (C_* layout), ``W`` a
    (12, NP) work array, ``cols`` the state/input column of each primitive; ``per_speed``
    selects PSS/E's swing ((PM - D Δω)/ω - Te) (True, every shipped family) or the
    torque-equals-power form PM - Te - D Δω (False: what ANDES's GENROU does; the
    validation tests use it to show the difference)."""
    jac = (flags & JAC) != 0
    Tdo1, Tdo2, Tqo1, Tqo2 = C[C_TDO1], C[C_TDO2], C[C_TQO1], C[C_TQO2]
    Xd, Xq, Xd1, Xq1, X2, Xl = C[C_XD], C[C_XQ], C[C_XD1], C[C_XQ1], C[C_X2], C[C_XL]
    ra, xs = C[C_RS], stator_x(C[C_XS], C[C_X2])
    k3d = (X2 - Xl) / (Xd1 - Xl)
    k4d = (Xd1 - X2) / (Xd1 - Xl)
    g2d = (Xd1 - X2) / ((Xd1 - Xl) * (Xd1 - Xl))
    gqd = (Xq - Xl) / (Xd - Xl)
    delta, omega, eq1, psikd = x[0, k], x[1, k], x[2, k], 0.0
    if salient:
        psikd, q1, q2 = x[3, k], x[4, k], 0.0
        k3q, k4q, g2q = -1.0, 0.0, 0.0          # q1 = ψ''q = -e''d
    else:
        q1, psikd, q2 = x[3, k], x[4, k], x[5, k]
        k3q = (X2 - Xl) / (Xq1 - Xl)
        k4q = (Xq1 - X2) / (Xq1 - Xl)
        g2q = (Xq1 - X2) / ((Xq1 - Xl) * (Xq1 - Xl))
    vr, vi, efd, pm = u[0, k], u[1, k], u[2, k], u[3, k]
    s, c = np.sin(delta), np.cos(delta)
    eq2 = k3d * eq1 + k4d * psikd
    ed2 = k3q * q1 + k4q * q2
    g = W[8:12, 0:5] if jac else W[0:0, 0:0]
    id_, iq, Ir, Ii = stator(ra, xs, s, c, ed2, eq2, vr, vi, g)
    # saturation
    if sat_arg == SAT_PSI:
        arg = np.sqrt(ed2 * ed2 + eq2 * eq2)
        md = eq2
    else:
        arg = eq1
        md = eq1
    se, dse = saturation(sat_kind, arg, C[C_SA], C[C_SB])
    satq = 1.0 if sat_arg == SAT_PSI else 0.0
    tdd = eq1 - psikd - (Xd1 - Xl) * id_
    xad = eq1 + (Xd - Xd1) * (id_ + g2d * tdd) + se * md
    te = ed2 * id_ + eq2 * iq
    if salient:
        fq1 = (-(Xq - X2) * iq - q1 - satq * se * gqd * q1) / Tqo2
        tqq, xaq = 0.0, 0.0
    else:
        tqq = q1 - q2 + (Xq1 - Xl) * iq
        xaq = q1 + (Xq - Xq1) * (g2q * tqq - iq) + satq * se * gqd * ed2
        fq1 = -xaq / Tqo1
    if jac:
        # W rows: 0 e''q, 1 e''d, 2 id, 3 iq, 4 Ir, 5 Ii, 6 Se, 7 Te (gradients over primitives)
        for j in range(NP):
            W[0, j] = k3d if j == P_EQ1 else (k4d if j == P_PSIKD else 0.0)
            W[1, j] = k3q if j == P_Q1 else (k4q if j == P_Q2 else 0.0)
        for r in range(4):
            for j in range(NP):
                W[2 + r, j] = 0.0
            W[2 + r, P_DELTA] = g[r, 0]
            W[2 + r, P_VR] = g[r, 3]
            W[2 + r, P_VI] = g[r, 4]
            for j in range(NP):
                W[2 + r, j] += g[r, 1] * W[1, j] + g[r, 2] * W[0, j]
        for j in range(NP):
            if sat_arg == SAT_PSI:
                darg = (ed2 * W[1, j] + eq2 * W[0, j]) / arg if arg > 0.0 else 0.0
            else:
                darg = 1.0 if j == P_EQ1 else 0.0
            W[6, j] = dse * darg
            W[7, j] = W[1, j] * id_ + ed2 * W[2, j] + W[0, j] * iq + eq2 * W[3, j]
    if flags & Y:
        y[0, k], y[1, k], y[2, k], y[3, k] = Ir, Ii, omega, xad
        if jac:
            Yx[k, 2, 1] = 1.0
    if jac:
        for j in range(NP):
            col = cols[j]
            u1 = 1.0 if j == P_EQ1 else 0.0
            dmd = W[0, j] if sat_arg == SAT_PSI else u1
            dtdd = u1 - (1.0 if j == P_PSIKD else 0.0) - (Xd1 - Xl) * W[2, j]
            dxad = u1 + (Xd - Xd1) * (W[2, j] + g2d * dtdd) + W[6, j] * md + se * dmd
            if flags & Y:
                for r in range(2):
                    add(Yx, Yu, k, r, col, W[4 + r, j])
                add(Yx, Yu, k, 3, col, dxad)
            if flags & F:
                uq1 = 1.0 if j == P_Q1 else 0.0
                add(Jx, Ju, k, 2, col, -dxad / Tdo1)
                add(Jx, Ju, k, 4 if not salient else 3, col, dtdd / Tdo2)
                if salient:
                    dfq = (-(Xq - X2) * W[3, j] - uq1 - satq * gqd * (W[6, j] * q1 + se * uq1)) / Tqo2
                    add(Jx, Ju, k, 4, col, dfq)
                else:
                    dtqq = uq1 - (1.0 if j == P_Q2 else 0.0) + (Xq1 - Xl) * W[3, j]
                    dxaq = uq1 + (Xq - Xq1) * (g2q * dtqq - W[3, j]) + satq * gqd * (W[6, j] * ed2 + se * W[1, j])
                    add(Jx, Ju, k, 3, col, -dxaq / Tqo1)
                    add(Jx, Ju, k, 5, col, dtqq / Tqo2)
    if flags & F:
        swing(flags, k, omega, pm, te, W[7], C[C_H], C[C_D], C[C_WB], f, Jx, Ju, cols, 3, per_speed)
        f[2, k] = (efd - xad) / Tdo1
        if jac:
            Ju[k, 2, 2] = 1.0 / Tdo1
        if salient:
            f[3, k] = tdd / Tdo2
            f[4, k] = fq1
        else:
            f[3, k] = fq1
            f[4, k] = tdd / Tdo2
            f[5, k] = tqq / Tqo2


# primitive -> column (state index; -1 - input index for VTR, VTI; -100: none)
COLS_ROUND = np.array([0, 2, 4, 3, 5, -1, -2], dtype=np.int64)
COLS_SALIENT = np.array([0, 2, 3, 4, -100, -1, -2], dtype=np.int64)


def initialize_subtransient(c, sig, salient, sat_kind, sat_arg):
    """States, EFD and PM at the operating point (V, I), exactly: the saturation
    argument (|ψ''| = |V + Z_s I|, or E'q) is known before the rotor angle is, so the
    saturated equilibrium is in closed form. ``c`` maps C_* names to rows (arrays)."""
    V = sig["VTR"] + 1j * sig["VTI"]
    I = sig["ITR"] + 1j * sig["ITI"]
    Xd, Xq, Xd1, X2, Xl = c[C_XD], c[C_XQ], c[C_XD1], c[C_X2], c[C_XL]
    a, b = c[C_SA], c[C_SB]
    E2 = V + stator_impedance(c[C_RS], c[C_XS], X2) * I
    psi = np.abs(E2)
    gqd = (Xq - Xl) / (Xd - Xl)
    se_psi = sat_np(sat_kind, psi, a, b) if sat_arg == SAT_PSI else 0.0
    # q-axis equilibrium e''d (1 + Se γqd) = (Xq - X''d) i_q  <=>  δ = arg((1 + Se γqd) E'' + j(Xq - X''d) I)
    delta = np.angle((1.0 + se_psi * gqd) * E2 + 1j * (Xq - X2) * I)
    rot = np.exp(-1j * (delta - np.pi / 2))
    e2, i2 = E2 * rot, I * rot
    ed2, eq2, id_, iq = e2.real, e2.imag, i2.real, i2.imag
    eq1 = eq2 + (Xd1 - X2) * id_
    psikd = eq1 - (Xd1 - Xl) * id_
    if sat_arg == SAT_PSI:
        efd = eq1 + (Xd - Xd1) * id_ + se_psi * eq2
    else:
        efd = eq1 * (1.0 + sat_np(sat_kind, eq1, a, b)) + (Xd - Xd1) * id_
    pm = ed2 * id_ + eq2 * iq
    one = np.ones_like(delta)
    if salient:
        x0 = np.array([delta, one, eq1, psikd, -ed2])
    else:
        Xq1 = c[C_XQ1]
        ed1 = (Xq - Xq1) * iq - se_psi * gqd * ed2
        x0 = np.array([delta, one, eq1, ed1, psikd, ed1 + (Xq1 - Xl) * iq])
    return x0, {"EFD": efd, "PM": pm, "OMEGA": one, "IFD": efd.copy()}


def sat_np(kind, psi, a, b):
    """numpy Se(ψ) (see ``saturation``)."""
    psi = np.asarray(psi, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        if kind == EXPONENTIAL:
            se = b * np.where(psi > 0, psi, 1.0) ** a
        else:
            se = b * (psi - a) ** 2 / np.where(psi > 0, psi, 1.0)
            se = np.where(psi > a, se, 0.0)
    return np.where((b != 0) & (psi > 0), se, 0.0)


def check_subtransient(c, name, salient, sat_kind):
    """(device, parameter, message) problems of a subtransient machine's data (PSS/E's
    conditions: Xl <= X''d <= X'd <= Xd with Xl < X'd, X''d <= X'q <= Xq with Xl < X'q
    (round rotor), X''d <= Xq, T''do < T'do where X''d < X'd (PSS/E's own EXST1 case runs
    GENSAL with X''d = X'd and T''do = 999), likewise T''qo < T'qo, saturation data on a
    valid curve) and a ZSORCE X that differs from X''d where ZSORCE is known."""
    # (smaller, larger, strict, parameter blamed, round rotor only)
    order = [(C_XL, C_X2, False, "Xl", False), (C_XL, C_XD1, True, "Xl", False), (C_X2, C_XD1, False, "Xd_pp", False),
             (C_XD1, C_XD, False, "Xd_p", False), (C_XL, C_XD, True, "Xl", False), (C_X2, C_XQ, False, "Xq", False),
             (C_X2, C_XQ1, False, "Xq_p", True), (C_XQ1, C_XQ, False, "Xq_p", True), (C_XL, C_XQ1, True, "Xl", True)]
    label = {C_XL: "Xl", C_X2: "X''d", C_XD1: "X'd", C_XD: "Xd", C_XQ: "Xq", C_XQ1: "X'q", C_TDO1: "T'do",
             C_TDO2: "T''do", C_TQO1: "T'qo", C_TQO2: "T''qo"}
    # subtransient time constants below transient ones, where the subtransient circuit exists
    times = [(C_TDO2, C_TDO1, "Tdo_pp", C_XD1), (C_TQO2, C_TQO1, "Tqo_pp", C_XQ1)]
    out = []
    for k in range(len(c[C_XD])):
        v = {key: float(c[key][k]) for key in label}
        v[C_XS] = float(c[C_XS][k])
        for lo, hi, strict, param, round_only in order:
            if (round_only and salient) or (v[lo] < v[hi] or (not strict and v[lo] == v[hi])):
                continue
            out.append((k, param, f"{label[lo]} = {v[lo]:g} must be {'below' if strict else 'at most'} "
                                  f"{label[hi]} = {v[hi]:g}"))
        for lo, hi, param, x1 in times:
            if (salient and hi == C_TQO1) or v[lo] < v[hi] or not v[C_X2] < v[x1]:
                continue
            out.append((k, param, f"{label[lo]} = {v[lo]:g} must be below {label[hi]} = {v[hi]:g}"))
        xs = v[C_XS]
        if np.isfinite(xs) and xs > 0 and abs(xs - v[C_X2]) > 1e-3 * max(v[C_X2], 1e-3):
            out.append((k, "Xd_pp", f"X''d = {v[C_X2]:g} differs from the generator's ZSORCE X = {xs:g}; PSS/E "
                                    f"requires them equal (the network sees ZSORCE: the stator would use "
                                    f"X = {xs:g} and the rotor X''d = {v[C_X2]:g}); set ZSORCE X to X''d"))
    s10, s12 = np.asarray(c["S10"], float), np.asarray(c["S12"], float)
    if sat_kind == QUADRATIC:
        bad = ~quadratic_saturation_valid(s10, s12)
        why = "a quadratic curve through both points needs 1.2·S(1.2) > S(1.0) >= 0"
    else:
        bad = (s10 < 0) | (s12 < 0) | ((s10 > 0) & (s12 > 0) & (s12 < s10))
        why = "the exponential curve needs S(1.2) >= S(1.0) >= 0"
    for k in np.flatnonzero(bad):
        out.append((int(k), "S12", f"{name}: S(1.0) = {s10[k]:g}, S(1.2) = {s12[k]:g}: {why}"))
    return out


# --- the four subtransient families: parameter lists (DYR order) and p-row maps ----------

def _params(round_rotor):
    from pfscreen.models.base import Param
    t = [Param("Tdo_p", "s", "T'do, d-axis transient open-circuit time constant", positive=True),
         Param("Tdo_pp", "s", "T''do, d-axis subtransient open-circuit time constant", positive=True)]
    if round_rotor:
        t.append(Param("Tqo_p", "s", "T'qo, q-axis transient open-circuit time constant", positive=True))
    t.append(Param("Tqo_pp", "s", "T''qo, q-axis subtransient open-circuit time constant", positive=True))
    t += [Param("H", "s", "inertia constant on MBASE", positive=True),
          Param("D", "pu", "speed damping, pu power (MBASE) per pu speed deviation", nonneg=True),
          Param("Xd", "pu", "d-axis synchronous reactance", positive=True),
          Param("Xq", "pu", "q-axis synchronous reactance", positive=True),
          Param("Xd_p", "pu", "X'd, d-axis transient reactance", positive=True)]
    if round_rotor:
        t.append(Param("Xq_p", "pu", "X'q, q-axis transient reactance", positive=True))
    t += [Param("Xd_pp", "pu", "X''d = X''q, subtransient reactance (= ZSORCE X)", positive=True),
          Param("Xl", "pu", "stator leakage reactance", nonneg=True),
          Param("S10", "pu", "S(1.0), saturation factor at 1.0 pu flux", nonneg=True),
          Param("S12", "pu", "S(1.2), saturation factor at 1.2 pu flux", nonneg=True)]
    return tuple(t)


ROUND_PARAMS = _params(True)
SALIENT_PARAMS = _params(False)
UNIT = ("omega_b", "r_source", "x_source")
DERIVED = ("sat_a", "sat_b")


def _rows(params):
    names = [q.name for q in params] + list(UNIT) + list(DERIVED)
    want = ("Tdo_p", "Tdo_pp", "Tqo_p", "Tqo_pp", "H", "D", "Xd", "Xq", "Xd_p", "Xq_p", "Xd_pp", "Xl",
            "sat_a", "sat_b", "r_source", "x_source", "omega_b")
    return np.array([names.index(w) if w in names else -1 for w in want], dtype=np.int64)


ROUND_ROWS = _rows(ROUND_PARAMS)        # C_* -> row of p (-1: not a parameter of the model)
SALIENT_ROWS = _rows(SALIENT_PARAMS)


@njit(cache=True)
def subtransient_kernel(flags, p, x, u, f, y, Jx, Ju, Yx, Yu, rows, salient, sat_kind, sat_arg, per_speed=True):
    """The kernel of GENROU/GENROE (salient False) or GENSAL/GENSAE (True): a loop over
    devices around ``subtransient``."""
    C_, W_ = np.zeros(NC), np.zeros((12, NP))
    C, W = noref(C_), noref(W_)          # models/scratch.py
    cols = COLS_SALIENT if salient else COLS_ROUND
    # The families call this with literal switches, so numba compiles it, with the inlined
    # subtransient core, once per family (GENROU 4.8 s, GENSAL 4.7 s CPU on a cold cache),
    # and LLVM folds the switches and the constant column arrays into each. Passing them
    # as an array shares one compile (GENSAL 0.2 s after GENROU) but made ACTIVSg2000
    # line-fault runs 13-24 % slower (three contingencies, alternating runs): kept per family.
    sal, kind, arg, ps = bool(salient), int(sat_kind), int(sat_arg), bool(per_speed)
    for k in range(x.shape[1]):
        for j in range(NC):
            C[j] = p[rows[j], k] if rows[j] >= 0 else 1.0
        subtransient(flags, k, C, x, u, f, y, Jx, Ju, Yx, Yu, sal, kind, arg, W, cols, ps)
    keep((C_, W_))


def constants(p, rows, fam_params):
    """{C_*: row of p} plus the saturation data, for the numpy initializer and check."""
    c = {j: (p[r] if r >= 0 else np.ones(p.shape[1])) for j, r in enumerate(rows)}
    names = [q.name for q in fam_params]
    c["S10"], c["S12"] = p[names.index("S10")], p[names.index("S12")]
    return c


def make_initialize(rows, fam_params, salient, sat_kind, sat_arg):
    """The family's ``initialize``: fills sat_a, sat_b, then the closed-form equilibrium;
    refuses a dead terminal (V = 0) or non-finite data."""
    from pfscreen.models.base import InitError

    def initialize(p, sig):
        c = constants(p, rows, fam_params)
        p[rows[C_SA]], p[rows[C_SB]] = saturation_coefficients(sat_kind, c["S10"], c["S12"])
        c = constants(p, rows, fam_params)
        x0, extra = initialize_subtransient(c, sig, salient, sat_kind, sat_arg)
        bad = np.flatnonzero(~np.all(np.isfinite(x0), axis=0) | (np.hypot(sig["VTR"], sig["VTI"]) <= 0))
        if len(bad):
            raise InitError([(int(k), "no finite initial state: the terminal voltage is zero or the data "
                                      "are inconsistent (see check)") for k in bad])
        return x0, extra

    return initialize


def make_check(rows, fam_params, name, salient, sat_kind):
    def check(p):
        return check_subtransient(constants(p, rows, fam_params), name, salient, sat_kind)
    return check


def make_family(name, salient, sat_kind, sat_arg, kernel, doc, source):
    """The Family of one of the four subtransient models (their shared contract data)."""
    from pfscreen.models.base import Family
    params, rows = (SALIENT_PARAMS, SALIENT_ROWS) if salient else (ROUND_PARAMS, ROUND_ROWS)
    states = (("delta", "omega", "Eq_p", "psi_kd", "psi_q_pp") if salient
              else ("delta", "omega", "Eq_p", "Ed_p", "psi_kd", "psi_kq"))
    return Family(
        name=name, role="machine", params=params, states=states,
        inputs=("VTR", "VTI", "EFD", "PM"), feedthrough=("VTR", "VTI"),
        outputs=("ITR", "ITI", "OMEGA", "IFD"), unit_params=UNIT, derived=DERIVED,
        initialize=make_initialize(rows, params, salient, sat_kind, sat_arg), kernel=kernel,
        check=make_check(rows, params, name, salient, sat_kind), angle_state="delta", doc=doc,
        source=source)
