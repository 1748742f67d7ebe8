"""Exciters of group A (SEXS, SCRX, IEEET1, IEEEX1, EXDC2, ESDC1A, ESDC2A, EXST1, ESST1A):
real DYR parameter sets, equilibrium at initialization, analytic partials against
central differences (limits free and held), each limit acting as PSS/E specifies,
zero time constants, InitError and check paths, and the DYR parameter order.

Real records are read from /work/shared/cases/psse (and the PSS/E reference cases) by
the tiny splitter below; tests that need a file skip when it is absent.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from pfscreen.models import registry, testing
from pfscreen.models.base import F, JAC, Y, InitError
from pfscreen.models.exciters._dc_common import dc_sat_coefficients, dc_sat_value
from tests.shared_data import PSSE_CASES, PSSE_REFERENCE

CASES = PSSE_CASES
REF = PSSE_REFERENCE

GROUP = ("SEXS", "SCRX", "IEEET1", "IEEEX1", "EXDC2", "ESDC1A", "ESDC2A", "EXST1", "ESST1A")

# ------------------------------------------------------------------------------ DYR records


def dyr_records(path: Path, model: str) -> list[list[float]]:
    """The numeric values of every record of ``model`` in a DYR file (bus 'MODEL' id v1 v2 ... /)."""
    out = []
    for rec in path.read_text(errors="replace").split("/"):
        tok = re.findall(r"'[^']*'|\S+", rec)
        if len(tok) >= 3 and tok[1].strip("'").strip().upper() == model:
            out.append([float(v) for v in tok[3:]])
    return out


# A few real records kept here in case shared/ is absent: ACTIVSg2000 (TAMU, CC BY 4.0,
# github.com/... PowerSystemsTestData; bus numbers 4045, 3106, 6216, 3105), the NREL/GridPACK
# WECC 240-bus case (BSD-style) and PSID's PSS/E reference cases (BSD-3).
FALLBACK = {
    "IEEET1": [[0, 25, 0.2, 1, -1, 0, 0.646, 0.103, 1, 0, 2.9479, 0.0822, 3.9306, 0.3766]],
    "ESDC1A": [[0.06, 40, 0.05, 0, 0, 10, -10, 0, 0.9, 0.0378, 1, 0, 2.3636, 0.127, 3.1515, 0.381]],
    "ESDC2A": [[0.025, 9.3, 0.05, 0.11, 0.75, 1.17, -1.17, 1, 1, 0, 1, 0, 0.2246, 2.36, 2.36, 3.1467]],
    "SCRX": [[0.1, 10.01, 100, 0, -4, 5, 0, 0]],
    "SEXS": [[0.1, 10.0, 100.0, 0.1, 0.0, 3.0], [0.4, 5.0, 20.0, 1.0, -50.0, 50.0]],
    "EXST1": [[0.01, 5.0, -5.0, 10, 20, 200.0, 0.1, 6.0, 0.0, 0.0, 0.0, 0.1]],
}


def real_records(model: str, files: list[Path], n: int = 5) -> list[list[float]]:
    recs = []
    for fpath in files:
        if fpath.exists():
            for r in dyr_records(fpath, model):
                if r not in recs:
                    recs.append(r)
    if not recs:
        if model in FALLBACK:
            return FALLBACK[model]
        pytest.skip(f"no {model} record found in {[str(f) for f in files]}")
    return recs[:n]


ACTIVSG = CASES / "activsg2000" / "ACTIVSg2000_dynamics.dyr"
SOURCES = {
    "SEXS": [CASES / "wecc240" / "240busWECC_2018_PSS_mod.dyr", REF / "SEXS" / "ThreeBus_SEXS.dyr",
             REF / "IEEEST" / "ThreeBus_IEEEST.dyr"],
    "SCRX": [ACTIVSG],
    "IEEET1": [ACTIVSG],
    "ESDC1A": [ACTIVSG],
    "ESDC2A": [ACTIVSG],
    "EXDC2": [CASES / "kundur" / "kundur_full.dyr"],
    "EXST1": [CASES / "ieee14" / "ieee14.dyr", REF / "EXST1" / "TVC_System.dyr"],
}

# records written here, in PSS/E DYR order, for models without a real record in the
# shared cases (IEEEX1, ESST1A) and for extra coverage (non-zero time constants)
TYPICAL = {
    "SEXS": [[0.4, 5.0, 20.0, 1.0, -50.0, 50.0]],
    "SCRX": [[0.4, 5.0, 20.0, 1.0, -50.0, 50.0, 0, 1.0], [0.4, 5.0, 20.0, 1.0, -50.0, 50.0, 1, 0.0]],
    "IEEET1": [[0.02, 40, 0.04, 7.3, -7.3, 1, 0.8, 0.03, 1, 0, 2.4, 0.03, 5.0, 0.5]],
    "IEEEX1": [[0.02, 40, 0.04, 0.5, 1.0, 7.3, -7.3, 1, 0.8, 0.03, 1, 0, 2.4, 0.03, 5.0, 0.5],
               [0.0, 400, 0.02, 0, 0, 9, -5.43, 0, 0.8, 0.03, 1, 0, 5.25, 0.03, 7, 0.1]],
    "EXDC2": [[0.02, 40, 0.04, 0.5, 1.0, 3.5, -3.5, 1, 0.8, 0.03, 1, 0, 2.4, 0.03, 5.0, 0.5]],
    "ESDC1A": [[0.02, 400, 0.02, 0.5, 1.0, 9, -5.43, 1, 0.8, 0.03, 1, 0, 5.25, 0.03, 7, 0.1]],
    "ESDC2A": [[0.02, 400, 0.02, 0.5, 1.0, 4.95, -4.9, 1, 1.33, 0.03, 0.675, 0, 3.05, 0.279, 2.29, 0.117]],
    "EXST1": [[0.0, 0.2, -0.2, 1.0, 0.0, 80, 0.0, 8, -3, 0.2, 0.1, 1]],
    "ESST1A": [[1, 1, 0.0, 99, -99, 0, 0, 0, 0, 400, 0.02, 9, -5.43, 9, -5.43, 0.2, 0.03, 1, 4.54, 4.4],
               [1, 2, 0.01, 0.2, -0.2, 1, 10, 0.5, 2, 200, 0.05, 7, -6, 6, -5, 0.08, 0.05, 1, 4.54, 1.9],
               [3, 1, 0.02, 0.1, -0.1, 0.5, 1.0, 0, 0, 300, 0.0, 8, -8, 6.5, -6, 0.1, 0, 0, 0, 3]],
}


def fam(name):
    f = registry.family(name)
    assert f is not None and f.name == name and f.role == "exciter"
    return f


def as_dict(name, values):
    """A DYR record's values by position -> parameter dict (defaults fill omitted tails)."""
    names = fam(name).param_names
    assert len(values) <= len(names), f"{name}: {len(values)} values for {len(names)} parameters"
    return dict(zip(names, values))


def all_records(name):
    recs = list(TYPICAL.get(name, []))
    if name in SOURCES:
        recs = real_records(name, SOURCES[name]) + recs
    return recs


# operating points (VT, EFD0, IFD0): IFD in the exciter base, about EFD at steady state
POINTS = [(1.0, 1.5, 1.5), (1.04, 2.2, 2.25), (0.96, 1.1, 1.05)]

# ESDC2A's only real record (ACTIVSg2000 bus 6216) carries E1 = 0.2246, SE(E1) = 2.36,
# E2 = 2.36, SE(E2) = 3.1467: so much saturation that no EFD0 above about 0.35 pu has an
# equilibrium within VT·VRMAX = 1.17 VT -- a data problem (shown by test_esdc2a_real_record).
LOW_EFD = {"ESDC2A": [(1.0, 0.3, 0.3)]}


def setup(name, records, points):
    """Kernel on every (record, point) pair, initialized: (kernel, x0, u, sig)."""
    f = fam(name)
    recs, vt, efd, ifd = [], [], [], []
    for r in records:
        for (v, e, i) in points:
            recs.append(as_dict(name, r))
            vt.append(v), efd.append(e), ifd.append(i)
    K = testing.Kernel(f, recs)
    sig = {"VT": np.array(vt), "EFD": np.array(efd), "IFD": np.array(ifd), "VS": np.zeros(len(vt)),
           "DVREF": np.zeros(len(vt))}
    x0, _ = K.initialize(sig)
    return K, x0, K.inputs(sig), sig


def real_points(name):
    return LOW_EFD.get(name, POINTS)


# ------------------------------------------------------------------------------ registry, docs


def test_registry_has_the_group_and_skips_private_module():
    names = registry.names()
    for n in GROUP:
        assert n in names
    assert registry.family("_dc_common") is None
    for n in GROUP:
        f = fam(n)
        assert f.doc and "DYR record" in f.doc and f.source
        assert len(set(f.param_names)) == len(f.param_names)


# ------------------------------------------------------------------------------ equilibrium, Jacobian


@pytest.mark.parametrize("name", GROUP)
def test_equilibrium_and_jacobian_real_and_typical_records(name):
    recs = all_records(name)
    real = recs[:len(recs) - len(TYPICAL.get(name, []))]
    typ = TYPICAL.get(name, [])
    worst_eq, worst_j = 0.0, 0.0
    for group, pts in ((real, real_points(name)), (typ, POINTS)):
        if not group:
            continue
        K, x0, u, _ = setup(name, group, pts)
        worst_eq = max(worst_eq, K.check_equilibrium(x0, u))
        worst_j = max(worst_j, K.check_jacobian(x0, u))
        rng = np.random.default_rng(7)
        for _ in range(3):
            xp = x0 * (1 + 0.05 * rng.standard_normal(x0.shape)) + 0.02 * rng.standard_normal(x0.shape)
            up = u + 0.01 * rng.standard_normal(u.shape)
            xp = K.update(xp, up)
            worst_j = max(worst_j, K.check_jacobian(xp, up))
    assert worst_eq < 1e-10, worst_eq
    assert worst_j < 1e-6, worst_j


@pytest.mark.parametrize("name", GROUP)
def test_jacobian_with_limits_held(name):
    """Drive every device far outside its regulator range (states pushed up, then down),
    let the step-start update hold the limits, and check the partials there."""
    K, x0, u, _ = setup(name, TYPICAL[name], POINTS)
    for sign in (+1, -1):
        xp = x0 + sign * 100.0                 # beyond any limit (the measurement kept)
        if K.fam.states[0] == "vm":
            xp[0] = x0[0]
        du = u.copy()
        du[list(K.fam.inputs).index("DVREF")] += sign * 300.0
        du[list(K.fam.inputs).index("VT")] *= 1.003    # off the kinks where two limits coincide
        xp = K.update(xp, du)
        if K.fam.n_modes:
            assert np.any(K.mode != 0), f"{name}: no limit held"
        assert K.check_jacobian(xp, du) < 1e-6


# ------------------------------------------------------------------------------ open-loop simulation


def simulate(K, x0, u_of_t, t_end, dt=1e-3):
    """RK4 with fixed steps; every step starts with the kernel's UPDATE (modes re-decided,
    held states clipped), as the engine does. Algebraic states are solved by Newton on the
    residual at each stage. Returns times, states and outputs."""
    alg = K.fam.algebraic(K.p) if K.fam.algebraic else np.zeros(x0.shape, bool)
    x = x0.copy()
    ts, xs, ys = [0.0], [x.copy()], [K.call(Y, x, u_of_t(0.0))[1]]

    def deriv(xx, uu):
        for _ in range(20):                      # algebraic states: f = 0 (linear or clipped)
            fval, _y = K.call(F | JAC, xx, uu)
            if not alg.any():
                break
            res = np.where(alg, fval, 0.0)
            if np.max(np.abs(res)) < 1e-13:
                break
            for k in range(xx.shape[1]):
                idx = np.flatnonzero(alg[:, k])
                if len(idx):
                    J = K.Jx[k][np.ix_(idx, idx)]
                    xx[idx, k] -= np.linalg.solve(J, res[idx, k])
        fval, _y = K.call(F, xx, uu)
        return np.where(alg, 0.0, fval), xx

    t = 0.0
    while t < t_end - 1e-12:
        uu = u_of_t(t)
        x = K.update(x, uu)
        k1, x = deriv(x, uu)
        k2, _ = deriv(x + 0.5 * dt * k1, u_of_t(t + 0.5 * dt))
        k3, _ = deriv(x + 0.5 * dt * k2, u_of_t(t + 0.5 * dt))
        k4, _ = deriv(x + dt * k3, u_of_t(t + dt))
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        _, x = deriv(x, u_of_t(t))
        x = K.update(x, u_of_t(t))               # record what the next step starts from
        ts.append(t), xs.append(x.copy()), ys.append(K.call(Y, x, u_of_t(t))[1])
    return np.array(ts), np.array(xs), np.array(ys)


def inputs_fn(K, u0, **steps):
    """u(t): u0 plus piecewise-constant offsets {signal: [(t_on, value), ...]}."""
    names = list(K.fam.inputs)

    def u(t):
        uu = u0.copy()
        for sname, segs in steps.items():
            for t_on, val in segs:
                if t >= t_on:
                    uu[names.index(sname)] = u0[names.index(sname)] + val
        return np.ascontiguousarray(uu)
    return u


def one(name, rec, point=(1.0, 1.5, 1.5)):
    K, x0, u, sig = setup(name, [rec], [point])
    return K, x0, u


def test_sexs_step_gain_and_nonwindup_emax():
    """SEXS (0.4 5 20 1 -50 50 with EMAX lowered to 3): steady gain K on a DVREF step;
    a big step drives EFD to EMAX, where it is held (non-windup) and leaves it the moment
    the error reverses."""
    K, x0, u = one("SEXS", [0.4, 5.0, 20.0, 1.0, -50.0, 50.0])
    t, xs, ys = simulate(K, x0, inputs_fn(K, u, DVREF=[(0.0, 0.01)]), 80.0, dt=1e-2)
    assert ys[-1, 0, 0] - 1.5 == pytest.approx(20.0 * 0.01, rel=1e-4)     # K in position 3
    # initial jump of the lead-lag: TA/TB·DVREF feeds the TE lag at once
    K2, x0b, ub = one("SEXS", [0.4, 5.0, 20.0, 1.0, -50.0, 3.0])
    uf = inputs_fn(K2, ub, DVREF=[(0.0, 1.0), (1.0, -1.0)])
    t, xs, ys = simulate(K2, x0b, uf, 2.0, dt=1e-3)
    efd = ys[:, 0, 0]
    assert efd.max() == pytest.approx(3.0, abs=1e-9)                      # held at EMAX
    at_max = np.flatnonzero(np.abs(efd - 3.0) < 1e-9)
    assert t[at_max[0]] < 0.5 and t[at_max[-1]] == pytest.approx(1.0, abs=2e-3)   # leaves at once
    assert efd[np.searchsorted(t, 1.05)] < 3.0 - 0.1


def test_sexs_lead_lag_ratio_and_te_positions():
    """TA/TB first, then TB, K, TE: ∂(defd/dt)/∂DVREF = K·(TA/TB)/TE and the lead-lag
    state's ∂f/∂x = -1/TB -- both fail if two of these parameters are swapped."""
    v = [0.1, 10.0, 100.0, 0.5, 0.0, 3.0]
    K, x0, u = one("SEXS", v)
    K.call(F | JAC, x0, u)
    assert K.Ju[0, 1, 2] == pytest.approx(v[2] * v[0] / v[3])
    assert K.Jx[0, 0, 0] == pytest.approx(-1 / v[1])


def test_sexs_zero_te_and_tb_are_algebraic():
    K, x0, u = one("SEXS", [0.1, 0.0, 100.0, 0.0, 0.0, 3.0])
    assert K.fam.algebraic(K.p).all()
    assert K.check_equilibrium(x0, u) < 1e-12
    assert K.check_jacobian(x0, u) < 1e-6
    t, xs, ys = simulate(K, x0, inputs_fn(K, u, DVREF=[(0.0, 0.001)]), 0.01)
    assert ys[-1, 0, 0] == pytest.approx(1.5 + 0.1, abs=1e-9)              # K·ΔVREF at once
    t, xs, ys = simulate(K, x0, inputs_fn(K, u, DVREF=[(0.0, 1.0)]), 0.01)
    assert ys[-1, 0, 0] == pytest.approx(3.0)                              # clipped at EMAX


def test_scrx_bus_fed_solid_fed_and_negative_current_logic():
    rec = [0.1, 10.01, 100, 0, -4, 5, 0, 0]                                # ACTIVSg2000 SCRX (TE = 0)
    K, x0, u = one("SCRX", rec, (0.9, 1.8, 1.8))
    assert x0[1, 0] == pytest.approx(1.8 / 0.9)                            # E0 = EFD0/VT (bus fed)
    _, y = K.call(Y, x0, u)
    assert y[0, 0] == pytest.approx(1.8)
    uu = u.copy()
    uu[0] = 0.8                                                            # VT multiplies the output
    _, y = K.call(Y, x0, uu)
    assert y[0, 0] == pytest.approx(2.0 * 0.8)
    uu[3] = -0.5                                                           # IFD < 0, rc/rfd = 0: passes
    _, y = K.call(Y, x0, uu)
    assert y[0, 0] == pytest.approx(1.6)
    K2, x2, u2 = one("SCRX", [0.1, 10.01, 100, 0, -4, 5, 1, 2.5], (0.9, 1.8, 1.8))
    assert x2[1, 0] == pytest.approx(1.8)                                  # solid fed
    u2[3] = -0.4
    _, y = K2.call(Y | JAC, x2, u2)
    assert y[0, 0] == pytest.approx(2.5 * 0.4)                             # crowbar: -rc/rfd·IFD
    assert K2.Yu[0, 0, 3] == pytest.approx(-2.5)
    assert K2.check_jacobian(x2, u2) < 1e-6
    K2.call(F, x2, u2)
    assert K2.zc[1, 0] == pytest.approx(-0.4)                              # IFD's sign located
    with pytest.raises(InitError, match="negative initial field current"):
        setup("SCRX", [[0.1, 10.01, 100, 0, -4, 5, 1, 2.5]], [(1.0, 1.0, -0.1)])


def test_scrx_parameter_positions():
    v = [0.2, 8.0, 50.0, 0.05, -4.0, 5.0, 0, 0]
    K, x0, u = one("SCRX", v)
    K.call(F | JAC, x0, u)
    assert K.Ju[0, 1, 2] == pytest.approx(v[2] * v[0] / v[3])
    assert K.Jx[0, 0, 0] == pytest.approx(-1 / v[1])
    K.call(Y | JAC, x0, u)
    assert K.Yu[0, 0, 0] == pytest.approx(x0[1, 0])                        # CSWITCH = 0: bus fed


# ------------------------------------------------------------------------------ DC family


def test_dc_saturation_passes_through_both_points():
    e1, s1, e2, s2 = 2.9479, 0.0822, 3.9306, 0.3766                        # ACTIVSg2000 IEEET1
    a, b = dc_sat_coefficients(e1, s1, e2, s2)
    assert dc_sat_value(e1, a, b) == pytest.approx(s1)
    assert dc_sat_value(e2, a, b) == pytest.approx(s2)
    a, b = dc_sat_coefficients(0.0, 0.0, 1.0, 1.0)                          # Kundur EXDC2: SE(E1) = 0
    assert a == 0 and b == 0


def test_ieeet1_ke_zero_rule():
    """ACTIVSg2000 IEEET1 with KE = 0: PSS/E computes KE = VRMAX/(10 EFD0) - SE(EFD0), so
    the regulator starts at VRMAX/10."""
    rec = real_records("IEEET1", SOURCES["IEEET1"])[0]
    assert rec[5] == 0.0
    K, x0, u, sig = setup("IEEET1", [rec], [(1.0, 3.2, 3.2)])
    f = K.fam
    a, b = dc_sat_coefficients(rec[10], rec[11], rec[12], rec[13])
    se0 = dc_sat_value(3.2, a, b)
    assert se0 > 0
    assert K.p[f.row("ke"), 0] == pytest.approx(rec[3] / (10 * 3.2) - se0)
    assert x0[1, 0] == pytest.approx(rec[3] / 10)                          # VR0 = VRMAX/10
    assert K.check_equilibrium(x0, u) < 1e-12


def test_dc_vrmax_zero_rule():
    v = [0.02, 40, 0.04, 0.0, 0.0, 1.0, 0.8, 0.03, 1, 0, 2.4, 0.03, 5.0, 0.5]
    K, x0, u, _ = setup("IEEET1", [v], [POINTS[0]])
    a, b = dc_sat_coefficients(2.4, 0.03, 5.0, 0.5)
    vrmax = (1.0 + dc_sat_value(5.0, a, b)) * 5.0
    assert K.p[K.fam.row("vrmax_eff"), 0] == pytest.approx(vrmax)
    assert K.p[K.fam.row("vrmin_eff"), 0] == pytest.approx(-vrmax)


def test_ieeet1_parameter_positions():
    """TR KA TA VRMAX VRMIN KE TE KF TF: initial slopes and the steady state identify each."""
    v = [0.05, 30.0, 0.2, 4.0, -3.0, 0.7, 0.6, 0.05, 1.5, 0, 2.9, 0.08, 3.9, 0.37]
    K, x0, u, _ = setup("IEEET1", [v], [POINTS[0]])
    K.call(F | JAC, x0, u)
    assert K.Jx[0, 0, 0] == pytest.approx(-1 / v[0])                       # TR
    assert K.Ju[0, 1, 2] == pytest.approx(v[1] / v[2])                     # KA/TA on DVREF
    assert K.Jx[0, 2, 1] == pytest.approx(1 / v[6])                        # 1/TE
    assert K.Jx[0, 3, 3] == pytest.approx(-1 / v[8])                       # TF
    assert K.Jx[0, 1, 2] == pytest.approx(-v[1] / v[2] * v[7] / v[8])     # KA/TA · KF/TF
    a, b = dc_sat_coefficients(v[10], v[11], v[12], v[13])
    assert x0[1, 0] == pytest.approx((v[5] + dc_sat_value(1.5, a, b)) * 1.5)   # KE
    xp = x0.copy()
    xp[1] = 10.0
    K.update(xp, u)
    assert K.mode[0, 0] == 0.0                                             # raw < 0: released
    du = u.copy()
    du[2] = 1.0
    xh = K.update(xp, du)
    assert K.mode[0, 0] == 1.0 and xh[1, 0] == v[3]                        # held at VRMAX (4th)
    xp[1] = -10.0
    du[2] = -1.0
    xh = K.update(xp, du)
    assert K.mode[0, 0] == -1.0 and xh[1, 0] == v[4]                       # held at VRMIN (5th)


def test_dc16_parameter_positions():
    """TR KA TA TB TC VRMAX VRMIN KE TE KF TF1 SWITCH E1 SE1 E2 SE2 (IEEEX1, EXDC2, ESDC1A, ESDC2A)."""
    v = [0.05, 30.0, 0.2, 2.0, 0.5, 4.0, -3.0, 0.7, 0.6, 0.05, 1.5, 0, 2.9, 0.08, 3.9, 0.37]
    for name in ("IEEEX1", "EXDC2", "ESDC1A", "ESDC2A"):
        K, x0, u, _ = setup(name, [v], [(0.95, 1.5, 1.5)])
        K.call(F | JAC, x0, u)
        assert K.Jx[0, 0, 0] == pytest.approx(-1 / v[0])                   # TR
        assert K.Jx[0, 1, 1] == pytest.approx(-1 / v[3])                   # TB
        assert K.Ju[0, 2, 2] == pytest.approx(v[1] / v[2] * v[4] / v[3])  # KA/TA·TC/TB
        assert K.Jx[0, 3, 2] == pytest.approx(1 / v[8])                    # TE
        assert K.Jx[0, 4, 4] == pytest.approx(-1 / v[10])                  # TF1
        a, b = dc_sat_coefficients(v[12], v[13], v[14], v[15])
        assert x0[2, 0] == pytest.approx((v[7] + dc_sat_value(1.5, a, b)) * 1.5)
        du = u.copy()
        du[2] = 5.0
        xp = x0.copy()
        xp[2] = 20.0
        xh = K.update(xp, du)
        scale = 0.95 if name in ("EXDC2", "ESDC2A") else 1.0
        assert xh[2, 0] == pytest.approx(v[5] * scale)                    # VRMAX (·VT for DC2)


def test_exdc2_limit_follows_vt_while_held():
    """EXDC2's regulator ceiling is VT·VRMAX: held at the ceiling while VT sags, vr follows."""
    v = TYPICAL["EXDC2"][0]
    K, x0, u = one("EXDC2", v, (1.0, 1.5, 1.5))
    uf = inputs_fn(K, u, DVREF=[(0.0, 1.0)], VT=[(0.5, -0.2)])
    t, xs, ys = simulate(K, x0, uf, 1.5, dt=1e-3)
    vr = xs[:, 2, 0]
    assert vr[np.searchsorted(t, 0.45)] == pytest.approx(v[5] * 1.0, abs=1e-6)
    assert vr[-1] == pytest.approx(v[5] * 0.8, abs=1e-4)
    # IEEEX1 (same record): the ceiling stays VRMAX
    K1, x1, u1 = one("IEEEX1", v, (1.0, 1.5, 1.5))
    t, xs, ys = simulate(K1, x1, inputs_fn(K1, u1, DVREF=[(0.0, 1.0)], VT=[(0.5, -0.2)]), 1.5, dt=1e-3)
    assert xs[-1, 2, 0] == pytest.approx(v[5], abs=1e-9)


def test_esdc1a_floor_at_zero_and_ieeex1_without():
    v = [0.0, 400, 0.02, 0, 0, 9, -5.43, 1, 0.8, 0.0, 1, 0, 5.25, 0.03, 7, 0.1]
    K, x0, u = one("ESDC1A", v, (1.0, 0.5, 0.5))
    t, xs, ys = simulate(K, x0, inputs_fn(K, u, DVREF=[(0.0, -0.5), (2.0, 0.5)]), 2.3, dt=1e-3)
    efd = ys[:, 0, 0]
    assert efd.min() == pytest.approx(0.0, abs=1e-12)                      # floored at 0
    i0 = np.flatnonzero(efd == 0.0)
    assert len(i0) and t[i0[-1]] == pytest.approx(2.0, abs=2e-3)           # released at reversal
    assert efd[-1] > 0.05
    K1, x1, u1 = one("IEEEX1", v, (1.0, 0.5, 0.5))
    t, xs, ys = simulate(K1, x1, inputs_fn(K1, u1, DVREF=[(0.0, -0.5)]), 2.0, dt=1e-3)
    assert ys[:, 0, 0].min() < -0.5                                        # no floor in IEEEX1


def test_esdc2a_real_record():
    """The ACTIVSg2000 ESDC2A record cannot hold a normal field voltage (see LOW_EFD)."""
    rec = real_records("ESDC2A", SOURCES["ESDC2A"])[0]
    assert len(rec) == 16
    with pytest.raises(InitError, match="regulator output VR0"):
        setup("ESDC2A", [rec], [(1.0, 1.5, 1.5)])
    K, x0, u, _ = setup("ESDC2A", [rec], [(1.0, 0.3, 0.3)])
    assert K.check_equilibrium(x0, u) < 1e-12


def test_dc_init_errors_and_checks():
    v = [0.02, 40, 0.04, 2.0, -2.0, 1, 0.8, 0.03, 1, 0, 2.4, 0.03, 5.0, 0.5]
    with pytest.raises(InitError) as ei:
        setup("IEEET1", [v], [(1.0, 2.5, 2.5)])                            # VR0 = (1 + SE)·2.5 > 2
    assert ei.value.problems[0][0] == 0 and "VRMAX" in ei.value.problems[0][1]
    bad = dict(as_dict("IEEET1", v), VRMIN=3.0)
    assert any(p == "VRMIN" for p, _ in fam("IEEET1").validate(bad))
    bad = dict(as_dict("IEEET1", v), TF=0.0)
    assert any(p == "TF" for p, _ in fam("IEEET1").validate(bad))
    bad = dict(as_dict("IEEET1", v), E2=2.4, SE2=0.03)
    assert any(p == "E2" for p, _ in fam("IEEET1").validate(bad))
    assert fam("IEEET1").validate(as_dict("IEEET1", v)) == []
    with pytest.raises(InitError, match="below the exciter's lower limit"):
        setup("ESDC1A", TYPICAL["ESDC1A"], [(1.0, -0.2, 0.0)])


def test_dc_zero_time_constants():
    v = [0.0, 400, 0.0, 0.0, 0.0, 9, -5.43, 1, 0.8, 0.0, 0.0, 0, 5.25, 0.03, 7, 0.1]
    for name in ("IEEEX1", "ESDC2A"):
        K, x0, u, _ = setup(name, [v], POINTS)
        alg = K.fam.algebraic(K.p)
        assert alg[[0, 1, 2, 4]].all() and not alg[3].any()
        assert K.check_equilibrium(x0, u) < 1e-10
        assert K.check_jacobian(x0, u) < 1e-6


# ------------------------------------------------------------------------------ EXST1


def test_exst1_parameter_positions_and_windup_output():
    v = [0.02, 0.3, -0.25, 1.0, 5.0, 80.0, 0.05, 3.0, -2.0, 0.1, 0.02, 0.8]
    K, x0, u, _ = setup("EXST1", [v], [(1.0, 1.5, 1.5)])
    K.call(F | JAC, x0, u)
    assert K.Jx[0, 0, 0] == pytest.approx(-1 / v[0])                       # TR
    assert K.Jx[0, 1, 1] == pytest.approx(-1 / v[4])                       # TB
    assert K.Ju[0, 2, 2] == pytest.approx(v[5] / v[6] * v[3] / v[4])      # KA/TA·TC/TB
    assert K.Jx[0, 3, 3] == pytest.approx(-1 / v[11])                      # TF
    assert K.Jx[0, 1, 2] == pytest.approx(-v[10] / v[11] / v[4])          # KF/TF through 1/TB
    # input limiter VIMAX (2nd): a huge error is clipped to VIMAX before the lead-lag
    du = u.copy()
    du[2] = 10.0
    K.call(F | JAC, x0, du)
    assert K.f[1, 0] == pytest.approx((v[1] - x0[1, 0]) / v[4])
    du[2] = -10.0
    K.call(F, x0, du)
    assert K.f[1, 0] == pytest.approx((v[2] - x0[1, 0]) / v[4])           # VIMIN (3rd)
    # output limits VT·VRMAX - KC·IFD (8th, 10th) and VT·VRMIN - KC·IFD (9th); windup
    xp = x0.copy()
    xp[2] = 10.0
    _, y = K.call(Y, xp, u)
    assert y[0, 0] == pytest.approx(1.0 * v[7] - v[9] * 1.5)
    xp[2] = -10.0
    _, y = K.call(Y, xp, u)
    assert y[0, 0] == pytest.approx(1.0 * v[8] - v[9] * 1.5)
    uf = inputs_fn(K, u, DVREF=[(0.0, 0.5), (1.0, -0.5)])
    t, xs, ys = simulate(K, x0, uf, 1.2, dt=5e-4)
    efd, va = ys[:, 0, 0], xs[:, 2, 0]
    ceiling = v[7] - v[9] * 1.5
    i1 = np.searchsorted(t, 0.99)
    assert efd[i1] == pytest.approx(ceiling) and va[i1] > ceiling + 1.0    # va winds up
    i2 = np.searchsorted(t, 1.01)
    assert efd[i2] == pytest.approx(ceiling)                               # still clipped after reversal


def test_exst1_reference_record_and_init_error():
    rec = real_records("EXST1", SOURCES["EXST1"])
    K, x0, u, _ = setup("EXST1", rec, POINTS)
    assert K.check_equilibrium(x0, u) < 1e-10
    tvc = [0.01, 5.0, -5.0, 10, 20, 200.0, 0.1, 6.0, 0.0, 0.0, 0.0, 0.1]
    with pytest.raises(InitError, match=r"VT·\[VRMIN, VRMAX\] - KC·IFD"):
        setup("EXST1", [tvc], [(1.0, 6.5, 1.0)])
    with pytest.raises(InitError, match="VIMIN, VIMAX"):
        setup("EXST1", [[0.0, 0.01, -0.01, 1, 1, 80, 0.05, 8, -3, 0, 0, 1]], [(1.0, 1.5, 1.5)])
    bad = dict(as_dict("EXST1", tvc), VIMIN=6.0)
    assert any(p == "VIMIN" for p, _ in fam("EXST1").validate(bad))


# ------------------------------------------------------------------------------ ESST1A


def test_esst1a_parameter_positions():
    v = [1, 1, 0.02, 0.3, -0.25, 1.0, 5.0, 0.5, 2.0, 300.0, 0.04, 8.0, -7.0, 6.0, -5.0, 0.1, 0.02, 0.8,
         2.0, 2.5]
    K, x0, u, sig = setup("ESST1A", [v], [(1.0, 1.5, 1.5)])
    K.call(F | JAC, x0, u)
    assert K.Jx[0, 0, 0] == pytest.approx(-1 / v[2])                       # TR
    assert K.Jx[0, 1, 1] == pytest.approx(-1 / v[6])                       # TB
    assert K.Jx[0, 2, 2] == pytest.approx(-1 / v[8])                       # TB1
    assert K.Ju[0, 3, 2] == pytest.approx(v[9] / v[10] * (v[5] / v[6]) * (v[7] / v[8]))   # KA/TA·TC/TB·TC1/TB1
    assert K.Jx[0, 4, 4] == pytest.approx(-1 / v[17])                      # TF
    # output limits: VT·VRMAX - KC·IFD (14th, 16th), VT·VRMIN (15th)
    xp = x0.copy()
    xp[3] = 30.0
    _, y = K.call(Y, xp, u)
    assert y[0, 0] == pytest.approx(v[13] - v[15] * 1.5)
    xp[3] = -30.0
    _, y = K.call(Y, xp, u)
    assert y[0, 0] == pytest.approx(v[14])
    # VA limits (12th, 13th), non-windup
    du = u.copy()
    du[2] = 5.0
    xp[1:3], xp[3] = 1.0, 20.0
    xh = K.update(xp, du)
    assert xh[3, 0] == v[11] and K.mode[0, 0] == 1.0
    du[2] = -5.0
    xp[1:3], xp[3] = -1.0, -20.0
    xh = K.update(xp, du)
    assert xh[3, 0] == v[12] and K.mode[0, 0] == -1.0
    # field current limiter KLR (19th), ILR (20th): IFD above ILR lowers EFD by KLR·(IFD - ILR)
    uu = u.copy()
    uu[3] = 3.0
    _, y = K.call(Y | JAC, x0, uu)
    assert y[0, 0] == pytest.approx(x0[3, 0] - v[18] * (3.0 - v[19]))
    assert K.Yu[0, 0, 3] == pytest.approx(-v[18])


def test_esst1a_vos_selects_the_stabilizer_summing_point():
    v = [1, 1, 0.0, 99, -99, 0, 0, 0, 0, 400, 0.02, 9, -5.43, 9, -5.43, 0.2, 0.0, 1, 0, 0]
    K, x0, u, _ = setup("ESST1A", [v], [(1.0, 1.5, 1.5)])
    K.call(F | JAC, x0, u)
    assert K.Ju[0, 1, 1] == 1.0                                            # VOS = 1: at the error
    K.call(Y | JAC, x0, u)
    assert K.Yu[0, 0, 1] == 0.0
    v2 = list(v)
    v2[1] = 2
    K2, x2, u2, _ = setup("ESST1A", [v2], [(1.0, 1.5, 1.5)])
    K2.call(Y | JAC, x2, u2)
    assert K2.Yu[0, 0, 1] == 1.0                                           # VOS = 2: after VA
    K2.call(F | JAC, x2, u2)
    assert K2.Ju[0, 1, 1] == 0.0


def test_esst1a_va_nonwindup_and_efd_windup():
    v = [1, 1, 0.0, 99, -99, 0, 0, 0, 0, 400, 0.05, 4.0, -4.0, 6.0, -5.0, 0.0, 0.0, 1, 0, 0]
    K, x0, u, _ = setup("ESST1A", [v], [(1.0, 1.5, 1.5)])
    t, xs, ys = simulate(K, x0, inputs_fn(K, u, DVREF=[(0.0, 0.5), (1.0, -0.5)]), 1.1, dt=5e-4)
    va = xs[:, 3, 0]
    assert va.max() == pytest.approx(4.0, abs=1e-9)                        # VAMAX holds va
    assert va[np.searchsorted(t, 1.02)] < 4.0 - 0.5                        # and releases at once
    v2 = list(v)
    v2[11], v2[13] = 20.0, 3.0                                             # EFD clip below VA
    K2, x2, u2, _ = setup("ESST1A", [v2], [(1.0, 1.5, 1.5)])
    t, xs, ys = simulate(K2, x2, inputs_fn(K2, u2, DVREF=[(0.0, 0.5)]), 0.5, dt=5e-4)
    assert ys[-1, 0, 0] == pytest.approx(3.0) and xs[-1, 3, 0] > 10.0      # windup: va runs on


def test_esst1a_init_errors_and_checks():
    v = [1, 1, 0.0, 99, -99, 0, 0, 0, 0, 400, 0.02, 3.0, -3.0, 9, -5.43, 0.2, 0.03, 1, 4.54, 1.0]
    with pytest.raises(InitError, match="VAMIN, VAMAX"):
        setup("ESST1A", [v], [(1.0, 1.5, 1.5)])                            # VA0 = 1.5 + 4.54·0.5 > 3
    with pytest.raises(InitError, match="VT·VRMAX - KC·IFD"):
        setup("ESST1A", TYPICAL["ESST1A"][:1], [(0.5, 4.5, 4.0)])
    bad = dict(as_dict("ESST1A", v), VOS=0)
    assert any(p == "VOS" for p, _ in fam("ESST1A").validate(bad))
    bad = dict(as_dict("ESST1A", v), VAMIN=5.0)
    assert any(p == "VAMIN" for p, _ in fam("ESST1A").validate(bad))


def test_zero_time_constants_flag_algebraic_states():
    cases = {"EXST1": ([0.0, 0.2, -0.2, 1.0, 0.0, 80, 0.0, 8, -3, 0.2, 0.0, 0.0], [0, 1, 2, 3]),
             "ESST1A": ([1, 1, 0.0, 99, -99, 0, 0, 0, 0, 400, 0.0, 9, -5.43, 9, -5.43, 0.2, 0.0, 0.0, 4.54, 4.4],
                        [0, 1, 2, 3, 4]),
             "IEEET1": (real_records("IEEET1", SOURCES["IEEET1"])[0], [0])}
    for name, (rec, rows) in cases.items():
        K, x0, u, _ = setup(name, [rec], POINTS)
        alg = K.fam.algebraic(K.p)
        assert alg[rows].all(), name
        assert K.check_equilibrium(x0, u) < 1e-10
        assert K.check_jacobian(x0, u) < 1e-6


# ------------------------------------------------------------------------------ PSS/E trajectories


def psse_open_loop(name, rec, csv, col_vt, col_efd, t_end=20.0, dt=0.005 / 4):
    """Drive the exciter with PSS/E's own terminal voltage (CSV exported from PSS/E, PSID's
    benchmarks) and return |EFD - PSS/E's EFD| over time. The event is a step at t = 1.0 s
    (a duplicated event row is dropped; without one, the first post-event row is used
    from t = 1.0 on)."""
    if not csv.exists():
        pytest.skip(f"{csv} absent")
    d = np.loadtxt(csv, delimiter=",")
    t, vt, efd = d[:, 0], d[:, col_vt], d[:, col_efd]
    keep = np.concatenate([np.abs(np.diff(t)) > 1e-5, [True]])           # pre-event duplicates out
    t, vt, efd = t[keep], vt[keep], efd[keep]
    i = np.searchsorted(t, 1.0 - 1e-6)
    if t[i] > 1.0 + 1e-6:                                                 # no row at the event
        i0 = i
    else:
        i0 = i + 1 if abs(t[i] - 1.0) < 1e-6 and vt[i] == vt[i - 1] else i
    tv = np.concatenate([t[:i0], [1.0 - 1e-9, 1.0], t[i0:]])
    vv = np.concatenate([vt[:i0], [vt[i0 - 1], vt[i0]], vt[i0:]])
    K, x0, u, _ = setup(name, [rec], [(vt[0], efd[0], efd[0])])

    def uf(tt):
        uu = u.copy()
        uu[0] = np.interp(tt, tv, vv)
        return uu
    ts, xs, ys = simulate(K, x0, uf, t_end, dt=dt)
    return ts, np.abs(ys[:, 0, 0] - np.interp(ts, t, efd)), efd


def test_sexs_against_psse_open_loop():
    """ThreeBus SEXS (0.4 5 20 1 -50 50) driven by PSS/E's VOLT_102 reproduces PSS/E's
    EFD_102 (CSV written with 6 significant digits) over 20 s: achieved max 3.7e-4 pu (the
    first sample after the event), RMS 1.3e-5 pu."""
    ts, err, efd = psse_open_loop("SEXS", [0.4, 5.0, 20.0, 1.0, -50.0, 50.0], REF / "SEXS" / "SEXS_RESULTS.csv", 1, 6)
    assert err.max() < 1e-3, err.max()
    assert np.sqrt(np.mean(err ** 2)) < 5e-5
    assert efd.max() - efd.min() > 0.3                                    # a real excursion


def test_exst1_against_psse_open_loop():
    """TVC EXST1 (0.01 5 -5 10 20 200 0.1 6 0 0 0 0.1; KC = 0) driven by PSS/E's VOLT_2
    reproduces EFD_2, including the VT·VRMAX ceiling (windup: EFD leaves it only when va
    has unwound, within one PSS/E step of PSS/E): achieved max 0.040 pu (a one-step timing
    difference on a -15 pu/s ramp at the release), RMS 0.0047 pu over 20 s."""
    rec = [0.01, 5.0, -5.0, 10, 20, 200.0, 0.1, 6.0, 0.0, 0.0, 0.0, 0.1]
    ts, err, efd = psse_open_loop("EXST1", rec, REF / "EXST1" / "results_PSSe.csv", 2, 6)
    assert err.max() < 0.05, err.max()
    assert np.sqrt(np.mean(err ** 2)) < 0.006
    assert efd.max() > 5.5                                                # the ceiling was reached
