"""PSS/E stabilizers IEEEST, ST2CUT, STAB1, STAB2A as model families: shipped records
(equilibrium, partials), the linearized transfer function against the block diagram with
the record's values in their DYR positions, the PSS/E input codes (speed, bus frequency
from the terminal angle, PE, accelerating power, VT, dVT/dt), the output limits (windup
clips) and the VCU/VCL cut-off, zero time constants, and the check paths."""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen.models import registry
from pfscreen.models.stabilizers.common import TF_MEAS
from tests.models.govpss_helpers import kernel, real_records, record, simulate, transfer, worst_jacobian
from tests.shared_data import requires_shared

EQ_TOL, JAC_TOL = 1e-10, 1e-6
S_POINTS = (0.05j, 0.7j, 1.0 + 3.0j, 12.0j)
TH = 0.3
OP = dict(VTR=1.02 * np.cos(TH), VTI=1.02 * np.sin(TH), VT=1.02, PE=0.7, PM=0.705, OMEGA=1.0)
OMEGA_B = 2 * np.pi * 60


def setup(model, recs, **sig):
    k = kernel(model, recs)
    op = {**OP, **sig}
    x0, _ = k.initialize(op)
    return k, x0, k.inputs(op), op


def near(a, b, rel=1e-9):
    return abs(a - b) <= rel * max(1.0, abs(b))


@pytest.mark.parametrize("model, n", [("IEEEST", 19), ("ST2CUT", 20), ("STAB1", 7), ("STAB2A", 8)])
def test_parameter_count_matches_records(model, n):
    fam = registry.family(model)
    assert fam.role == "stabilizer" and len(fam.params) == n
    for _, _, vals in real_records(model):
        assert len(vals) == n


# ---------------------------------------------------------------- IEEEST
def ieeest_tf(r, s):
    D = (1 + r["A1"] * s + r["A2"] * s ** 2) * (1 + r["A3"] * s + r["A4"] * s ** 2)
    N = 1 + r["A5"] * s + r["A6"] * s ** 2
    ll = (1 + r["T1"] * s) / (1 + r["T2"] * s) * (1 + r["T3"] * s) / (1 + r["T4"] * s)
    wo = r["KS"] * (s * r["T5"] if r["T5"] > 0 else 1.0) / (1 + s * r["T6"])
    return N / D * ll * wo


INPUT_OF = {1: ("OMEGA", lambda s: 1.0), 3: ("PE", lambda s: 1.0), 4: ("PM", lambda s: 1.0), 5: ("VT", lambda s: 1.0),
            2: ("VTI", lambda s: OP["VTR"] / OP["VT"] ** 2 * s / (OMEGA_B * (1 + s * TF_MEAS))),
            6: ("VT", lambda s: s / (1 + s * TF_MEAS))}


@requires_shared
def test_ieeest_records():
    recs = [record("IEEEST", v) for _, _, v in real_records("IEEEST")]
    assert len(recs) >= 4 and {r["ICS"] for r in recs} >= {1.0, 3.0}
    k, x0, u, _ = setup("IEEEST", recs)
    assert k.fam.check(k.p) == []
    assert k.check_equilibrium(x0, u) < EQ_TOL
    assert worst_jacobian(k, x0, u) < JAC_TOL
    _, y = k.call(1, x0, u)
    assert np.allclose(y, 0.0)                     # washouts: no output at rest


@pytest.mark.parametrize("ics", [1, 2, 3, 4, 5, 6])
def test_ieeest_transfer_function_per_input_code(ics):
    recs = [record("IEEEST", v) for _, _, v in real_records("IEEEST")]
    recs.append(dict(recs[0], A1=0.1, A2=0.01, A3=0.2, A4=0.02, A5=0.05, A6=0.001, T1=0.3, T3=0.1, T4=0.03,
                     T5=0.0, LSMAX=10.0, LSMIN=-10.0))         # T5 = 0: a lag, not saturated by PE or VT
    recs = [dict(r, ICS=float(ics)) for r in recs]
    k, x0, u, _ = setup("IEEEST", recs)
    assert k.check_equilibrium(x0, u) < EQ_TOL and worst_jacobian(k, x0, u) < JAC_TOL
    inp, meas = INPUT_OF[ics]
    for d, r in enumerate(recs):
        for s in S_POINTS:
            h = meas(s) * ieeest_tf(r, s) * (-1.0 if ics == 4 and inp == "PE" else 1.0)
            assert near(transfer(k, x0, u, s, inp, dev=d), h, 1e-8), (d, s)


def test_ieeest_output_limits_and_voltage_cutoff():
    base = record("IEEEST", [1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.02, 1.65, 1.65, 100.0, 0.1, -0.05, 1.1, 0.9])
    k, x0, u, op = setup("IEEEST", [base])
    # a speed step of +2e-3 asks 100·2e-3 = 0.2 > LSMAX: the output is clipped (windup clip)
    t, X, Y = simulate(k, x0, lambda t: {**op, "OMEGA": 1.002}, 1.6, dt=1e-3)
    vs = Y[:, 0, 0]
    assert vs.max() <= 0.1 + 1e-12 and np.allclose(vs[(t > 0.1) & (t < 0.5)], 0.1)
    assert vs[-1] < 0.1                            # the washout decays: the clip releases by itself
    t, X, Y = simulate(k, x0, lambda t: {**op, "OMEGA": 0.999}, 0.3, dt=1e-3)
    assert Y[:, 0, 0].min() >= -0.05 - 1e-12 and abs(Y[-1, 0, 0] + 0.05) < 1e-12
    # VCU/VCL: the output is cut while VT leaves (VCL, VCU) = (0.9, 1.1)
    for vt in (1.12, 0.88):
        t, X, Y = simulate(k, x0, lambda t, vt=vt: {**op, "OMEGA": 1.0005, "VT": vt if t > 0.2 else 1.02}, 0.4,
                           dt=1e-3)
        assert abs(Y[np.searchsorted(t, 0.19), 0, 0]) > 0.01 and np.all(Y[t > 0.2, 0, 0] == 0.0)
    k.call(3, x0, k.inputs({**op, "VT": 1.12}))
    assert k.zc[1, 0] < 0 < k.zc[2, 0]


def test_ieeest_zero_time_constants_and_washout_convention():
    ref = [v for f, _, v in real_records("IEEEST") if f.startswith("IEEEST/")][0]     # PSS/E reference record
    r = record("IEEEST", ref)
    assert [r[n] for n in ("A1", "A2", "A3", "A4", "A5", "A6", "T1", "T2", "T3")] == [0.0] * 9
    k, x0, u, _ = setup("IEEEST", [r, dict(r, T4=0.0, T5=0.0)])
    alg = k.fam.algebraic(k.p)
    assert alg[:4].all() and alg[4].all() and alg[5].tolist() == [False, True]
    assert k.check_equilibrium(x0, u) < EQ_TOL and worst_jacobian(k, x0, u) < JAC_TOL
    s = 1j
    assert near(transfer(k, x0, u, s, "OMEGA", dev=0), 100 * 1.65 * s / (1 + 0.02 * s) / (1 + 1.65 * s))
    assert near(transfer(k, x0, u, s, "OMEGA", dev=1), 100 / (1 + 1.65 * s))        # "sT5 = 1"


def test_ieeest_bus_frequency_from_the_angle_across_pi():
    """ICS = 2: a terminal phasor turning at 1.01 pu frequency, starting just below +π: the
    measured deviation settles at 0.01 pu (PSS/E's filtered angle derivative), without a
    spike where the angle wraps to -π."""
    r = record("IEEEST", [2, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.01, 1.0, 1.0, -1.0, 0, 0])
    th0, dfreq = np.pi - 0.02, 0.01
    k = kernel("IEEEST", [r])

    def op(t):
        th = th0 + dfreq * OMEGA_B * t
        return {**OP, "VTR": 1.02 * np.cos(th), "VTI": 1.02 * np.sin(th)}
    x0, _ = k.initialize(op(0.0))
    t, X, Y = simulate(k, x0, op, 0.3, dt=2e-4)
    vs = Y[:, 0, 0]
    assert np.all(vs > -1e-9) and vs.max() < dfreq + 1e-6 and abs(vs[-1] - dfreq) < 1e-6
    assert X[-1, 7, 0] > np.pi                    # the measurement state followed past π
    # a bolted terminal fault (V = 0): the angle is undefined, the measurement is held
    f, y = k.call(3, X[-1], k.inputs({**OP, "VTR": 0.0, "VTI": 0.0}))
    assert np.all(np.isfinite(f)) and np.all(np.isfinite(y)) and f[7, 0] == 0.0


def test_ieeest_checks():
    r = record("IEEEST", real_records("IEEEST")[0][2])
    fam = registry.family("IEEEST")
    assert fam.validate(dict(r, ICS=7.0))[0][0] == "ICS"
    msg = fam.validate(dict(r, ICS=5.0, IB=1234.0))
    assert msg[0][0] == "IB" and "remote bus" in msg[0][1]
    assert fam.validate(dict(r, ICS=1.0, IB=1234.0)) == []             # IB only matters for bus signals
    assert fam.validate(dict(r, T6=0.0))[0][0] == "T6"
    msg = fam.validate(dict(r, A1=0.0, A2=0.0, A5=0.1, A6=0.0))
    assert msg[0][0] == "A5" and "improper" in msg[0][1]
    assert fam.validate(dict(r, T2=0.0, T1=0.3))[0][0] == "T2"


# ---------------------------------------------------------------- ST2CUT
def st2cut_tf(r, s, which):
    k, t = (r["K1"], r["T1"]) if which == 1 else (r["K2"], r["T2"])
    wo = (s * r["T3"] if r["T3"] > 0 else 1.0) / (1 + s * r["T4"])
    ll = 1.0
    for a, b in (("T5", "T6"), ("T7", "T8"), ("T9", "T10")):
        ll *= (1 + s * r[a]) / (1 + s * r[b])
    return k / (1 + s * t) * wo * ll


ST2_A = dict(ICS1=1, IB1=0, ICS2=3, IB2=0, K1=10.0, K2=-0.5, T1=0.03, T2=0.2, T3=4.0, T4=3.0, T5=0.25, T6=0.04,
             T7=0.3, T8=0.05, T9=0.0, T10=0.1, LSMAX=0.1, LSMIN=-0.08, VCU=0.0, VCL=0.0)


@requires_shared
def test_st2cut_records():
    recs = [record("ST2CUT", v) for _, _, v in real_records("ST2CUT")]
    assert recs and recs[0]["ICS1"] == 1 and recs[0]["ICS2"] == 0
    k, x0, u, _ = setup("ST2CUT", recs + [ST2_A])
    assert k.fam.check(k.p) == []
    assert k.check_equilibrium(x0, u) < EQ_TOL and worst_jacobian(k, x0, u) < JAC_TOL


def test_st2cut_transfer_functions_and_parameter_order():
    assert registry.family("ST2CUT").param_names == tuple(ST2_A)
    variants = [ST2_A, dict(ST2_A, T3=0.0, T1=0.0, T6=0.0, T5=0.0, LSMAX=10.0, LSMIN=-10.0),
                dict(ST2_A, ICS1=2, ICS2=6, K2=3.0)]
    k, x0, u, _ = setup("ST2CUT", variants)
    assert worst_jacobian(k, x0, u) < JAC_TOL
    for d, r in enumerate(variants):
        in1, m1 = INPUT_OF[int(r["ICS1"])]
        in2, m2 = INPUT_OF[int(r["ICS2"])]
        for s in S_POINTS:
            assert near(transfer(k, x0, u, s, in1, dev=d), m1(s) * st2cut_tf(r, s, 1), 1e-8)
            assert near(transfer(k, x0, u, s, in2, dev=d), m2(s) * st2cut_tf(r, s, 2), 1e-8)


def test_st2cut_limits_cutoff_and_checks():
    r = dict(ST2_A, VCU=1.1, VCL=0.0)
    k, x0, u, op = setup("ST2CUT", [r])
    t, X, Y = simulate(k, x0, lambda t: {**op, "OMEGA": 1.02, "VT": 1.15 if t > 0.5 else 1.02}, 0.7, dt=1e-3)
    vs = Y[:, 0, 0]
    assert vs.max() <= 0.1 + 1e-12 and np.allclose(vs[(t > 0.2) & (t < 0.5)], 0.1)
    assert np.all(vs[t > 0.5] == 0.0)
    fam = registry.family("ST2CUT")
    assert fam.validate(dict(ST2_A, ICS2=8))[0][0] == "ICS2"
    assert fam.validate(dict(ST2_A, ICS1=5, IB1=7))[0][0] == "IB1"
    assert fam.validate(dict(ST2_A, T8=0.0))[0][0] == "T8"


# ---------------------------------------------------------------- STAB1
STAB1_A = dict(K_over_T=10.0, T=3.0, T1_over_T3=5.0, T3=0.1, T2_over_T4=2.0, T4=0.05, HLIM=0.1)


def test_stab1_transfer_function_parameter_order_and_limit():
    assert registry.family("STAB1").param_names == tuple(STAB1_A)
    recs = [STAB1_A, dict(STAB1_A, T3=0.0)]
    k, x0, u, op = setup("STAB1", recs)
    assert k.check_equilibrium(x0, u) < EQ_TOL and worst_jacobian(k, x0, u) < JAC_TOL
    for d, r in enumerate(recs):
        for s in S_POINTS:
            h = r["K_over_T"] * s * r["T"] / (1 + s * r["T"])
            h *= (1 + s * r["T1_over_T3"] * r["T3"]) / (1 + s * r["T3"])
            h *= (1 + s * r["T2_over_T4"] * r["T4"]) / (1 + s * r["T4"])
            assert near(transfer(k, x0, u, s, "OMEGA", dev=d), h, 1e-9)
    t, X, Y = simulate(k, x0, lambda t: {**op, "OMEGA": 1.05}, 0.5, dt=1e-3)
    assert np.abs(Y).max() <= 0.1 + 1e-12 and np.allclose(Y[(t > 0.05), 0, :], 0.1)
    assert registry.family("STAB1").validate(dict(STAB1_A, T=0.0))[0][0] == "T"


# ---------------------------------------------------------------- STAB2A
STAB2A_A = dict(K2=1.0, T2=4.5, K3=0.87, T3=2.0, K4=0.087, K5=1.0, T5=0.01, HLIM=0.04)


def test_stab2a_transfer_function_parameter_order_and_limit():
    assert registry.family("STAB2A").param_names == tuple(STAB2A_A)
    recs = [STAB2A_A, dict(STAB2A_A, K5=1.3, T3=0.0, T5=0.0)]
    k, x0, u, op = setup("STAB2A", recs)
    assert k.check_equilibrium(x0, u) < EQ_TOL and worst_jacobian(k, x0, u) < JAC_TOL
    for d, r in enumerate(recs):
        for s in S_POINTS:
            w = r["K2"] * s * r["T2"] / (1 + s * r["T2"])
            h = -w ** 3 * (r["K3"] / (1 + s * r["T3"]) + r["K4"]) * (r["K5"] / (1 + s * r["T5"])) ** 2
            assert near(transfer(k, x0, u, s, "PE", dev=d), h, 1e-9)
    t, X, Y = simulate(k, x0, lambda t: {**op, "PE": 0.2}, 0.5, dt=1e-3)
    assert np.abs(Y).max() <= 0.04 + 1e-12 and np.allclose(Y[(t > 0.1), 0, 0], 0.04)
    assert registry.family("STAB2A").validate(dict(STAB2A_A, T2=0.0))[0][0] == "T2"
