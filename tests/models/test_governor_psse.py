"""PSS/E governors TGOV1, IEEEG1, GAST, HYGOV, GGOV1, IEESGO as model families: the shipped
DYR records (equilibrium at init, analytic partials), the linearized transfer function
against the block diagram with the record's values in their DYR positions (a swapped pair
of parameters fails it), every limit acting as PSS/E specifies, zero time constants, the
load-reference offset DPREF (a step gives ΔPM = DPREF in steady state), InitError and
check paths."""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen.models import registry
from pfscreen.models.base import InitError
from tests.models.govpss_helpers import (kernel, real_records, record, simulate, transfer, worst_jacobian)
from tests.shared_data import requires_shared

EQ_TOL, JAC_TOL = 1e-10, 1e-6
S_POINTS = (0.05j, 0.4j, 1.0 + 2.0j, 7.0j)


def setup(model, recs, pm0, unit=None, **sig):
    k = kernel(model, recs, unit)
    base = {"PM": pm0, "OMEGA": 1.0, "DPREF": 0.0, "PE": pm0}
    base.update(sig)
    x0, _ = k.initialize(base)
    return k, x0, k.inputs(base), base


def const(sig):
    return lambda t: sig


# ---------------------------------------------------------------- DYR layout
@pytest.mark.parametrize("model, n", [("TGOV1", 7), ("IEEEG1", 22), ("GAST", 9), ("HYGOV", 12), ("GGOV1", 35),
                                      ("IEESGO", 11)])
def test_parameter_count_matches_records(model, n):
    fam = registry.family(model)
    assert fam.role == "governor" and len(fam.params) == n
    for _, _, vals in real_records(model):
        assert len(vals) == n


# ---------------------------------------------------------------- TGOV1
TGOV1_REF = [0.05, 0.2, 1.2, 0.1, 0.3, 0.8, 0.0]     # the PSS/E TGOV1 reference record


@requires_shared
def test_tgov1_records():
    recs = [record("TGOV1", v) for _, _, v in real_records("TGOV1")]
    pm0 = np.array([0.5 * (r["VMAX"] + r["VMIN"]) if r["VMAX"] < 5 else 0.8 for r in recs])
    k, x0, u, _ = setup("TGOV1", recs, pm0)
    assert len(recs) >= 4
    assert k.check_equilibrium(x0, u) < EQ_TOL
    assert worst_jacobian(k, x0, u) < JAC_TOL


def test_tgov1_transfer_function_and_parameter_order():
    vals = [0.08, 0.5, 1.0, 0.0, 3.0, 15.0, 0.4]       # WECC 240 record, Dt != 0
    k, x0, u, _ = setup("TGOV1", [record("TGOV1", vals)], 0.6)
    R, T1, _, _, T2, T3, Dt = vals
    for s in S_POINTS:
        h = -(1 / R) * (1 + s * T2) / ((1 + s * T1) * (1 + s * T3)) - Dt
        assert abs(transfer(k, x0, u, s, "OMEGA") - h) < 1e-9 * max(1, abs(h))
        h_ref = R * (1 / R) * (1 + s * T2) / ((1 + s * T1) * (1 + s * T3))          # DPREF -> PM
        assert abs(transfer(k, x0, u, s, "DPREF") - h_ref) < 1e-9


def test_tgov1_dpref_step_raises_pm_by_dpref():
    k, x0, u, sig = setup("TGOV1", [record("TGOV1", TGOV1_REF)], 0.6)
    t, X, Y = simulate(k, x0, const({**sig, "DPREF": 0.1}), 8.0, dt=2e-3)
    assert abs(Y[-1, 0, 0] - 0.7) < 1e-5


def test_tgov1_valve_limit_is_nonwindup():
    k, x0, u, sig = setup("TGOV1", [record("TGOV1", TGOV1_REF)], 0.6)
    # speed drop: the demand (Pref - dw)/R = 0.6 + 0.05/0.05 = 1.6 > VMAX = 1.2 for 2 s
    inputs = lambda t: {**sig, "OMEGA": 0.95 if t < 2.0 else 1.0}
    t, X, Y = simulate(k, x0, inputs, 3.0, dt=1e-3)
    valve = X[:, 0, 0]
    assert valve.max() <= 1.2 + 1e-12
    held = (t > 1.0) & (t < 2.0)
    assert np.allclose(valve[held], 1.2)
    # non-windup: the valve leaves the limit at once when the demand drops below it
    i = np.searchsorted(t, 2.0) + 5
    assert valve[i] < 1.2 - 1e-3


def test_tgov1_jacobian_with_limit_held():
    k, x0, u, sig = setup("TGOV1", [record("TGOV1", TGOV1_REF)], 0.6)
    x = x0.copy(); x[0] = 1.2
    uu = k.inputs({**sig, "OMEGA": 0.97})
    x = k.update(x, uu)
    assert k.mode[0, 0] == 1.0
    assert k.check_jacobian(x, uu) < JAC_TOL
    f, _ = k.call(3, x, uu)
    assert f[0, 0] == 0.0


def test_tgov1_zero_time_constants():
    vals = [0.05, 0.0, 1.2, 0.1, 0.0, 0.0, 0.0]
    k, x0, u, sig = setup("TGOV1", [record("TGOV1", vals)], 0.6)
    assert k.fam.check(k.p) == []
    assert k.fam.algebraic(k.p)[:, 0].tolist() == [True, True]
    assert k.check_equilibrium(x0, u) < EQ_TOL and worst_jacobian(k, x0, u) < JAC_TOL
    assert abs(transfer(k, x0, u, 1j, "OMEGA") + 20.0) < 1e-9     # a pure droop 1/R


def test_tgov1_init_error_and_check():
    with pytest.raises(InitError) as e:
        setup("TGOV1", [record("TGOV1", TGOV1_REF)], 1.3)
    assert "outside [0.1, 1.2]" in str(e.value)
    bad = record("TGOV1", [0.05, 0.2, 0.1, 1.2, 0.3, 0.0, 0.0])
    msgs = registry.family("TGOV1").validate(bad)
    assert {m[0] for m in msgs} == {"VMIN", "T3"}


# ---------------------------------------------------------------- IEEEG1
def _ieeeg1_pm(r):
    return 0.6 * r["PMAX"] * sum(r[f"K{j}"] for j in range(1, 9))


def test_ieeeg1_records():
    recs = [record("IEEEG1", v) for _, _, v in real_records("IEEEG1")]
    k, x0, u, _ = setup("IEEEG1", recs, np.array([_ieeeg1_pm(r) for r in recs]))
    assert len(recs) >= 5 and k.fam.check(k.p) == []
    assert k.check_equilibrium(x0, u) < EQ_TOL
    assert worst_jacobian(k, x0, u) < JAC_TOL


def test_ieeeg1_transfer_function_and_parameter_order():
    vals = [0, 0, 20.0, 0.25, 0.05, 0.2, 2.0, -2.0, 1.19, 0.0, 0.42, 0.3, 0.05, 8.6, 0.35, 0.07, 0.5, 0.2, 0.03,
            0.9, 0.1, 0.02]
    r = record("IEEEG1", vals)
    k, x0, u, _ = setup("IEEEG1", [r], 0.6)
    for s in S_POINTS:
        lags = [1 / (1 + s * r["T4"])]
        for tn in ("T5", "T6", "T7"):
            lags.append(lags[-1] / (1 + s * r[tn]))
        turb = sum((r[f"K{2 * j + 1}"] + r[f"K{2 * j + 2}"]) * lags[j] for j in range(4))
        gv = -r["K"] * (1 + s * r["T2"]) / (1 + s * r["T1"]) / (1 + s * r["T3"])
        assert abs(transfer(k, x0, u, s, "OMEGA") - gv * turb) < 1e-9 * max(1, abs(gv * turb))


def test_ieeeg1_dpref_rate_and_position_limits():
    # the ieee14 record with slower valve rates (Uo = -Uc = 0.1) and a second stage on T7
    r = record("IEEEG1", [0, 0, 20.0, 0.1, 0.0, 0.2, 0.1, -0.1, 0.95, 0.0, 0.1, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0,
                          0.0, 0.0, 0.5, 0.7, 0.0])
    k, x0, u, sig = setup("IEEEG1", [r], 0.6)
    # a DPREF step of 0.2: the valve opens at Uo = 0.1 pu/s (windup rate clip), PM settles +0.2
    t, X, Y = simulate(k, x0, const({**sig, "DPREF": 0.2}), 12.0, dt=2e-3)
    gv = X[:, 1, 0]
    slope = np.diff(gv) / np.diff(t)
    assert abs(slope[(t[1:] > 0.05) & (t[1:] < 1.5)].max() - 0.1) < 1e-9
    assert abs(Y[-1, 0, 0] - 0.8) < 1e-4
    # a large speed drop drives the valve to PMAX = 0.95 and holds it there (non-windup)
    t, X, Y = simulate(k, x0, lambda t: {**sig, "OMEGA": 0.98 if t < 6 else 1.0}, 8.0, dt=2e-3)
    gv = X[:, 1, 0]
    assert gv.max() <= 0.95 + 1e-12 and np.allclose(gv[(t > 4) & (t < 6)], 0.95)
    i = np.searchsorted(t, 6.0)
    assert gv[i + 100] < 0.95 - 0.01          # released at once when the demand falls


def test_ieeeg1_zero_time_constants_and_checks():
    r = record("IEEEG1", [0, 0, 20.0, 0.0, 0.0, 0.2, 1, -1, 1.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.4, 0.0, 0.0, 0.3,
                          0.0, 0.0, 0.0, 0.0])
    k, x0, u, _ = setup("IEEEG1", [r], 0.5)
    assert k.fam.algebraic(k.p)[:, 0].tolist() == [True, False, True, True, True, True]
    assert k.check_equilibrium(x0, u) < EQ_TOL and worst_jacobian(k, x0, u) < JAC_TOL
    assert abs(transfer(k, x0, u, 0.0, "DPREF") - 1.0) < 1e-12
    cross = dict(r, JBUS=3, M=1)
    msgs = registry.family("IEEEG1").validate(cross)
    assert msgs and msgs[0][0] == "JBUS" and "cross-compound" in msgs[0][1]
    with pytest.raises(InitError):
        setup("IEEEG1", [r], 1.2)          # PM0/ΣK = 1.2 > PMAX = 1.0


# ---------------------------------------------------------------- GAST
GAST_WECC = [0.08, 0.3, 0.3, 3.0, 1.0, 2.0, 1.0, 0.0, 0.0]


def test_gast_records_and_transfer_function():
    recs = [record("GAST", v) for _, _, v in real_records("GAST")]
    k, x0, u, _ = setup("GAST", recs, 0.7)
    assert k.check_equilibrium(x0, u) < EQ_TOL and worst_jacobian(k, x0, u) < JAC_TOL
    vals = [0.05, 0.4, 0.1, 3.0, 0.9, 2.0, 1.0, -0.05, 0.2]
    k, x0, u, _ = setup("GAST", [record("GAST", vals)], 0.6)
    R, T1, T2, _, _, _, _, _, D = vals
    for s in S_POINTS:
        h = -1 / (R * (1 + s * T1) * (1 + s * T2)) - D
        assert abs(transfer(k, x0, u, s, "OMEGA") - h) < 1e-9 * max(1, abs(h))


def test_gast_temperature_limit_takes_over_at_at():
    k, x0, u, sig = setup("GAST", [record("GAST", GAST_WECC)], 0.8)
    t, X, Y = simulate(k, x0, const({**sig, "DPREF": 0.15}), 30.0, dt=5e-3)
    assert abs(Y[-1, 0, 0] - 0.95) < 1e-4          # below AT: the governor holds PM0 + DPREF
    t, X, Y = simulate(k, x0, const({**sig, "DPREF": 0.5}), 40.0, dt=5e-3)
    assert abs(Y[-1, 0, 0] - 1.0) < 1e-3           # the low-value gate settles at PM = AT = 1.0
    assert Y[:, 0, 0].max() < 1.0 + 1e-9           # valve limit VMAX = 1.0 (non-windup) also caps it


def test_gast_valve_limit_nonwindup_and_init_errors():
    k, x0, u, sig = setup("GAST", [record("GAST", [0.05, 0.4, 0.1, 3.0, 1.5, 2.0, 0.9, 0.0, 0.0])], 0.6)
    t, X, _ = simulate(k, x0, lambda t: {**sig, "OMEGA": 0.97 if t < 2 else 1.0}, 3.0, dt=1e-3)
    v = X[:, 0, 0]
    assert v.max() <= 0.9 + 1e-12 and np.allclose(v[(t > 1) & (t < 2)], 0.9)
    assert v[np.searchsorted(t, 2.0) + 20] < 0.9 - 1e-3
    with pytest.raises(InitError) as e:
        setup("GAST", [record("GAST", GAST_WECC)], 1.0 + 1e-3)      # above VMAX and AT
    assert "(VMIN, VMAX)" in str(e.value) and "outside" in str(e.value)
    with pytest.raises(InitError):
        setup("GAST", [record("GAST", [0.05, 0.4, 0.1, 3.0, 0.8, 2.0, 1.0, 0.0, 0.0])], 0.85)   # PM0 > AT


def test_gast_zero_time_constants():
    k, x0, u, _ = setup("GAST", [record("GAST", [0.05, 0.0, 0.0, 0.0, 1.0, 2.0, 1.0, 0.0, 0.1])], 0.6)
    assert k.fam.algebraic(k.p)[:, 0].all()
    assert k.check_equilibrium(x0, u) < EQ_TOL and worst_jacobian(k, x0, u) < JAC_TOL
    assert abs(transfer(k, x0, u, 2j, "OMEGA") - (-20.0 - 0.1)) < 1e-9


# ---------------------------------------------------------------- HYGOV
HYGOV_TVC = [0.04, 0.5, 1.0, 0.05, 0.2, 0.1, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0]    # PSS/E EXST1 reference


def test_hygov_records():
    recs = [record("HYGOV", v) for _, _, v in real_records("HYGOV")]
    k, x0, u, _ = setup("HYGOV", recs, 0.6)
    assert len(recs) >= 5 and k.check_equilibrium(x0, u) < EQ_TOL
    assert worst_jacobian(k, x0, u) < JAC_TOL


def test_hygov_transfer_function_and_parameter_order():
    vals = [0.05, 0.4, 5.0, 0.05, 0.5, 0.2, 0.95, 0.05, 1.3, 1.2, 0.3, 0.08]
    R, r, Tr, Tf, Tg, _, _, _, Tw, At, D, qnl = vals
    k, x0, u, _ = setup("HYGOV", [record("HYGOV", vals)], 0.6)
    g0 = 0.6 / At + qnl
    for s in S_POINTS:
        gov = (1 + s * Tr) / (r * Tr * s)              # e -> c
        c = -gov / (1 + s * Tf) / (1 + gov * R / (1 + s * Tf))
        g = c / (1 + s * Tg)
        q = g / (1 + s * Tw * g0 / 2)
        pm = At * ((g0 - qnl) * (2 / g0) * (q - g) + q) - D * g0
        assert abs(transfer(k, x0, u, s, "OMEGA") - pm) < 1e-8 * max(1, abs(pm))


def test_hygov_dpref_velocity_and_gate_limits():
    k, x0, u, sig = setup("HYGOV", [record("HYGOV", HYGOV_TVC)], 0.5)
    # closed-loop reset time r·Tr/R = 12.5 s
    t, X, Y = simulate(k, x0, const({**sig, "DPREF": 0.05}), 120.0, dt=1e-2, record_every=100)
    assert abs(Y[-1, 0, 0] - 0.55) < 1e-4
    # a large step: the desired gate moves at VELM = 0.1 pu/s, then stops at GMAX = 1.0
    t, X, Y = simulate(k, x0, const({**sig, "OMEGA": 0.9}), 12.0, dt=2e-3)
    c = X[:, 1, 0]
    rate = np.diff(c) / np.diff(t)
    assert abs(rate[(t[1:] > 0.5) & (t[1:] < 3.0)].max() - 0.1) < 1e-9
    assert c.max() <= 1.0 + 1e-12 and np.allclose(c[t > 8.0], 1.0)


def test_hygov_zero_time_constants_and_errors():
    vals = list(HYGOV_TVC); vals[4] = 0.0; vals[8] = 0.0          # Tg = TW = 0
    k, x0, u, _ = setup("HYGOV", [record("HYGOV", vals)], 0.5)
    assert k.fam.algebraic(k.p)[:, 0].tolist() == [False, False, True, True]
    assert k.check_equilibrium(x0, u) < EQ_TOL and worst_jacobian(k, x0, u) < JAC_TOL
    assert abs(transfer(k, x0, u, 0.0, "DPREF") - 1.0) < 1e-9
    with pytest.raises(InitError) as e:
        setup("HYGOV", [record("HYGOV", HYGOV_TVC)], 1.05)          # gate 1.05 > GMAX
    assert "gate" in str(e.value)
    bad = record("HYGOV", [0.04, 0.0, 1.0, 0.0, 0.2, 0.1, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0])
    assert {m[0] for m in registry.family("HYGOV").validate(bad)} == {"r", "Tf"}
    k = kernel("HYGOV", [bad])
    assert {m[1] for m in k.fam.check(k.p)} == {"r", "Tf", "GMIN"}


# ---------------------------------------------------------------- IEESGO
IEESGO_A = dict(T1=0.2, T2=0.1, T3=0.5, T4=0.12, T5=5.0, T6=0.5, K1=20.0, K2=0.59, K3=0.43, PMAX=0.98, PMIN=0.0)


def test_ieesgo_transfer_function_and_parameter_order():
    vals = list(IEESGO_A.values())
    assert registry.family("IEESGO").param_names == tuple(IEESGO_A)
    k, x0, u, _ = setup("IEESGO", [record("IEESGO", vals)], 0.6)
    assert k.check_equilibrium(x0, u) < EQ_TOL and worst_jacobian(k, x0, u) < JAC_TOL
    a = IEESGO_A
    for s in S_POINTS:
        l4 = 1 / (1 + s * a["T4"]); l5 = l4 * a["K2"] / (1 + s * a["T5"]); l6 = l5 * a["K3"] / (1 + s * a["T6"])
        turb = (1 - a["K2"]) * l4 + (1 - a["K3"]) * l5 + l6
        ctrl = -a["K1"] * (1 + s * a["T2"]) / ((1 + s * a["T1"]) * (1 + s * a["T3"]))
        assert abs(transfer(k, x0, u, s, "OMEGA") - ctrl * turb) < 1e-9 * max(1, abs(ctrl * turb))


def test_ieesgo_dpref_and_windup_clip():
    k, x0, u, sig = setup("IEESGO", [IEESGO_A], 0.6)
    t, X, Y = simulate(k, x0, const({**sig, "DPREF": 0.1}), 40.0, dt=5e-3, record_every=10)
    assert abs(Y[-1, 0, 0] - 0.7) < 1e-4
    # DPREF = 0.6 asks 1.2 > PMAX: the controller output is clipped (no state is held), so
    # when DPREF returns to 0 the steam chest starts closing at once
    t, X, Y = simulate(k, x0, lambda t: {**sig, "DPREF": 0.6 if t < 3 else 0.0}, 3.5, dt=1e-3)
    x4 = X[:, 2, 0]
    assert x4.max() <= 0.98 + 1e-12 and abs(x4[np.searchsorted(t, 2.9)] - 0.98) < 1e-6
    assert x4[-1] < 0.9


def test_ieesgo_zero_time_constants_and_errors():
    a = dict(IEESGO_A, T1=0.0, T2=0.0, T3=0.0, T5=0.0, T6=0.0)
    k, x0, u, _ = setup("IEESGO", [a], 0.6)
    assert k.fam.algebraic(k.p)[:, 0].tolist() == [True, True, False, True, True]
    assert k.check_equilibrium(x0, u) < EQ_TOL and worst_jacobian(k, x0, u) < JAC_TOL
    assert abs(transfer(k, x0, u, 0.0, "OMEGA") + 20.0) < 1e-9
    with pytest.raises(InitError):
        setup("IEESGO", [IEESGO_A], 1.0)
    assert registry.family("IEESGO").validate(dict(IEESGO_A, T3=0.0))[0][0] == "T3"


# ---------------------------------------------------------------- GGOV1
def _ggov1_recs(limit=None):
    recs = [record("GGOV1", v) for _, _, v in real_records("GGOV1")]
    return recs[:limit] if limit else recs


def _ggov1_pm(r):
    return 0.7 * min(r["Ldref"], (r["vmax"] - r["wfnl"]) * r["Kturb"])


GG = None


def _gg():
    global GG
    if GG is None:
        GG = _ggov1_recs(1)[0]
    return dict(GG)


def test_ggov1_records():
    recs = _ggov1_recs()
    assert len(recs) > 100 and registry.family("GGOV1").check is not None
    trate = np.array([r["Trate"] for r in recs])
    pm = np.array([_ggov1_pm(r) for r in recs])
    k, x0, u, _ = setup("GGOV1", recs, pm, unit={"mbase": trate}, PE=0.995 * pm)
    assert k.fam.check(k.p) == []
    assert k.check_equilibrium(x0, u) < EQ_TOL
    assert worst_jacobian(k, x0, u, n=3) < JAC_TOL


@pytest.mark.parametrize("variant", [dict(Rselect=-1), dict(Rselect=-2), dict(Rselect=0), dict(Kpload=0.0),
                                     dict(Flag=0), dict(Dm=0.1), dict(Dm=-0.2), dict(Teng=0.1), dict(Tb=0.0),
                                     dict(Kdgov=1.0, Tdgov=0.1), dict(Tpelec=0.0), dict(Tact=0.0), dict(Kimw=0.05),
                                     dict(db=0.001), dict(Kpgov=0.0), dict(Tsa=0.0, Tsb=0.0), dict(Tc=0.3),
                                     dict(Trate=0.0), dict(Ta=0.0), dict(Tdgov=0.0)])
def test_ggov1_variants_equilibrium_and_partials(variant):
    r = dict(_gg(), **variant)
    k, x0, u, _ = setup("GGOV1", [r], 0.5, unit={"mbase": 300.0})
    assert k.fam.check(k.p) == []
    assert k.check_equilibrium(x0, u) < EQ_TOL
    assert worst_jacobian(k, x0, u) < JAC_TOL


def test_ggov1_transfer_function_and_parameter_order():
    r = dict(_gg(), Rselect=-1, Flag=1, Kpgov=8.0, Kigov=1.5, Tact=0.3, Kturb=1.4, wfnl=0.18, Tb=0.4, Tc=0.1,
             R=0.05, Trate=250.0)
    mbase = 300.0
    k, x0, u, _ = setup("GGOV1", [r], 0.6, unit={"mbase": mbase})
    ratio = mbase / r["Trate"]
    xact0 = 0.6 * ratio / r["Kturb"] + r["wfnl"]
    for s in S_POINTS:
        C = r["Kpgov"] + r["Kigov"] / s
        xact = -C / ((1 + s * r["Tact"]) + C * r["R"])
        wf = xact + xact0
        pm = r["Kturb"] * wf * (1 + s * r["Tc"]) / (1 + s * r["Tb"]) / ratio
        assert abs(transfer(k, x0, u, s, "OMEGA") - pm) < 1e-8 * max(1, abs(pm))


@pytest.mark.parametrize("rselect", [1, -1, -2])
def test_ggov1_dpref_step_on_mbase(rselect):
    """DPREF (pu MBASE) through the Trate base: in steady state PM rises by DPREF. With
    Rselect = 1 the droop acts on electrical power, so the loop is closed with PE = PM
    (a lossless machine at constant speed). 30 s of the closed loop (explicit Euler), then
    the steady state it is heading for (the droop loop's integral settles in ~15 s)."""
    from scipy.optimize import fsolve

    from pfscreen.models.base import F, Y
    r = dict(_gg(), Rselect=rselect, Trate=250.0)
    k, x0, u, sig = setup("GGOV1", [r], 0.5, unit={"mbase": 300.0})

    def closed(x):
        uu = k.inputs({**sig, "DPREF": 0.05, "PE": 0.0})
        _, yv = k.call(Y | F, x, uu)                     # PM does not depend on PE
        uu = k.inputs({**sig, "DPREF": 0.05, "PE": yv[0, 0]})
        f, yv = k.call(Y | F, x, uu)
        return f, yv[0, 0], uu

    x, dt = x0.copy(), 2e-3
    for _ in range(int(30.0 / dt)):
        _, _, uu = closed(x)
        x = k.update(x, uu)
        f, pm, _ = closed(x)
        x = x + dt * f
    assert 0.5 + 0.8 * 0.05 < pm < 0.55 + 1e-3                     # most of the way, no overshoot
    # the supervisory controller's integrator (Kimw = 0) is neutral: keep it where it is (0)
    free = np.arange(x.shape[0]) != 7

    def residual(z):
        xx = x.copy()
        xx[free, 0] = z
        return closed(xx)[0][free, 0]
    xs = x.copy()
    xs[free, 0] = fsolve(residual, x[free, 0], xtol=1e-13)
    assert xs[7, 0] == 0.0 and np.max(np.abs(closed(xs)[0])) < 1e-10
    assert abs(closed(xs)[1] - 0.55) < 1e-8
    assert np.max(np.abs(xs - x)) < 0.05


def test_ggov1_load_limiter_caps_power_at_ldref():
    r = dict(_gg(), Rselect=-1, Trate=0.0)
    k, x0, u, sig = setup("GGOV1", [r], 0.5)
    t, X, Y = simulate(k, x0, const({**sig, "DPREF": 2.0}), 60.0, dt=2e-3, record_every=50)
    assert abs(Y[-1, 0, 0] - r["Ldref"]) < 1e-3          # texm = Ldref/Kturb + wfnl: PM = Ldref


def test_ggov1_acceleration_limiter():
    r = dict(_gg(), Trate=0.0, Rselect=-1, ropen=10.0, rclose=-10.0, Tact=0.05)
    k, x0, u, sig = setup("GGOV1", [r], 0.5)
    fsr0 = x0[3, 0]
    # (a) a large load-reference step: the fuel demand may rise at Ka·Aset = 0.1 pu/s at most
    t, X, _ = simulate(k, x0, const({**sig, "DPREF": 1.0}), 1.0, dt=5e-4)
    fsr = X[:, 11, 0]                      # fsr(t - DELT) follows fsr
    rate = np.diff(fsr) / np.diff(t)
    assert abs(rate[(t[1:] > 0.3)].max() - r["Ka"] * r["Aset"]) < 2e-3
    # (b) the unit accelerates at 0.05 pu/s > Aset: the demand falls at Ka (Aset - 0.05) = -0.4 pu/s
    t, X, _ = simulate(k, x0, lambda t: {**sig, "OMEGA": 1.0 + 0.05 * t}, 0.8, dt=5e-4)
    fsr = X[:, 11, 0]
    rate = np.diff(fsr) / np.diff(t)
    assert abs(np.median(rate[(t[1:] > 0.4) & (t[1:] < 0.7)]) - r["Ka"] * (r["Aset"] - 0.05)) < 0.02
    assert fsr[-1] < fsr0


def test_ggov1_valve_limits_without_windup():
    r = dict(_gg(), Trate=0.0, Rselect=-1, Ka=0.0, ropen=10.0, rclose=-10.0)
    k, x0, u, sig = setup("GGOV1", [r], 0.5)
    # overspeed drives the demand to vmin; the governor integrator follows the gate output
    # (reset form), so it recovers as soon as the speed returns
    t, X, _ = simulate(k, x0, lambda t: {**sig, "OMEGA": 1.05 if t < 25 else 1.0}, 25.6, dt=2e-3)
    xact, xi = X[:, 3, 0], X[:, 2, 0]
    assert xact.min() >= r["vmin"] - 1e-9 and abs(xact[np.searchsorted(t, 24.9)] - r["vmin"]) < 1e-3
    tau = r["Kpgov"] / r["Kigov"]                                        # the reset lag of xi
    assert abs(xi[np.searchsorted(t, 24.9)] - r["vmin"]) < 0.5 * np.exp(-20 / tau)   # tracked, not wound
    assert xact[-1] > r["vmin"] + 0.05


def test_ggov1_actuator_rate_limit_and_supervisory_controller():
    r = dict(_gg(), Trate=0.0, Rselect=-1, Ka=0.0, ropen=0.1, rclose=-0.1, Tact=0.05)
    k, x0, u, sig = setup("GGOV1", [r], 0.5)
    t, X, _ = simulate(k, x0, const({**sig, "DPREF": 0.3}), 1.0, dt=1e-3)
    rate = np.diff(X[:, 3, 0]) / np.diff(t)
    assert abs(rate[t[1:] > 0.2].max() - 0.1) < 1e-9                      # ropen (windup rate clip)
    r = dict(_gg(), Trate=0.0, Kimw=0.5)
    k, x0, u, sig = setup("GGOV1", [r], 0.5)
    x = x0.copy(); x[7] = 1.1 * r["R"]; x[0] = 0.4                    # Pmwset - Pelec > 0: pushes up
    uu = k.inputs(sig)
    x = k.update(x, uu)
    assert k.mode[0, 0] == 1.0 and k.check_jacobian(x, uu) < JAC_TOL
    f, _ = k.call(3, x, uu)
    assert f[7, 0] == 0.0


def test_ggov1_init_errors_and_check():
    with pytest.raises(InitError) as e:
        setup("GGOV1", [dict(_gg(), Trate=0.0)], 1.3)                      # fsr0 > vmax
    assert "fuel demand" in str(e.value)
    with pytest.raises(InitError) as e:
        setup("GGOV1", [dict(_gg(), Trate=0.0, Ldref=0.4)], 0.5)           # temperature limit in control
    assert "load limiter" in str(e.value)
    msgs = registry.family("GGOV1").validate(dict(_gg(), Rselect=2, Kturb=0.0))
    assert {m[0] for m in msgs} == {"Rselect", "Kturb"}
