"""PSS/E machines GENCLS, GENROU, GENROE, GENSAL, GENSAE: equilibrium at the initial point,
analytic partials, the parameter order (each DYR position observed in the model's
behaviour), saturation, the swing convention, the short circuit, the limiting cases that
make two models one, and PSS/E's own reference runs (``/work/shared/reference/psse``)."""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen.models import registry, testing
from pfscreen.models.base import F, InitError, JAC, Y
from pfscreen.models.blocks import quadratic_saturation, quadratic_saturation_coefficients
from pfscreen.models.machines.common import EXPONENTIAL, QUADRATIC, saturation, saturation_coefficients
from tests.models.machine_support import CASES, REFERENCE, dyr_records, omib, records, reference_csv, three_bus
from tests.shared_data import requires_shared

from pathlib import Path

DATA = Path(__file__).parent / "data"
ROUND = ("GENROU", "GENROE")
SALIENT = ("GENSAL", "GENSAE")
DETAILED = ROUND + SALIENT


def fam(name):
    return registry.family(name)


def real_records(name, limit=40):
    """Distinct parameter sets of the model in the shared cases (GENROE/GENSAE, which no
    case uses, get the GENROU/GENSAL sets) plus PSS/E's reference sets."""
    src = {"GENROE": "GENROU", "GENSAE": "GENSAL"}.get(name, name)
    f = fam(name)
    out, seen = [], set()
    paths = sorted(CASES.glob("*/*.dyr")) + sorted(REFERENCE.glob("*/*.dyr"))
    for path in paths:
        for _, _, _, vals in dyr_records(path, src):
            key = tuple(vals[:len(f.params)])
            if len(key) == len(f.params) and key not in seen:
                seen.add(key)
                out.append(dict(zip(f.param_names, key)))
    if name in ("GENROE", "GENSAE"):
        # exponential saturation needs S(1.2) >= S(1.0)
        out = [r for r in out if r["S12"] >= r["S10"]]
    return out[:limit]


OPERATING_POINTS = [  # P, Q (pu MBASE), |V|, angle (rad)
    (1.0, 0.3, 1.03, 0.2), (0.6, -0.25, 0.98, -0.5), (0.05, 0.0, 1.0, 0.0), (-0.3, 0.1, 1.01, 1.0), (0.9, 0.6, 1.06, 2.5)]


def operating_point(n, P, Q, v, a):
    V = v * np.exp(1j * a) * np.ones(n)
    I = np.conj((P + 1j * Q) / V)
    return {"VTR": V.real, "VTI": V.imag, "ITR": I.real, "ITI": I.imag}


def kernel_for(name, recs, x_source=None):
    f = fam(name)
    if name == "GENCLS":
        unit = {"r_source": 0.0, "x_source": 0.3}
    else:
        unit = {"r_source": 0.003, "x_source": np.array([r["Xd_pp"] for r in recs]) if x_source is None else x_source}
    return testing.Kernel(f, recs, unit=unit)


def init_inputs(k, sig):
    x0, extra = k.initialize(sig)
    u = {"VTR": sig["VTR"], "VTI": sig["VTI"], "EFD": extra["EFD"], "PM": extra["PM"]}
    return x0, extra, k.inputs(u)


# ------------------------------------------------------------------ registry and records

def test_families_are_registered():
    for name in ("GENCLS",) + DETAILED:
        f = registry.family(name.lower())
        assert f is not None and f.name == name and f.role == "machine"
        assert f.inputs[:2] == ("VTR", "VTI") and f.outputs == ("ITR", "ITI", "OMEGA", "IFD")
    assert len(fam("GENROU").params) == 14 and len(fam("GENSAL").params) == 12 and len(fam("GENCLS").params) == 2


@requires_shared
def test_real_records_have_the_model_length_and_pass_check():
    counts = {}
    for name in ("GENCLS", "GENROU", "GENSAL"):
        f = fam(name)
        n = 0
        for path in sorted(CASES.glob("*/*.dyr")) + sorted(REFERENCE.glob("*/*.dyr")):
            for _, _, _, vals in dyr_records(path, name):
                assert len(vals) == len(f.params), (path, name, vals)
                rec = dict(zip(f.param_names, vals))
                unit = {"x_source": rec["Xd_pp"], "r_source": 0.0} if name != "GENCLS" else {}
                assert f.validate(rec, unit) == [], (path, rec, f.validate(rec, unit))
                n += 1
        counts[name] = n
    assert counts["GENROU"] > 1300 and counts["GENSAL"] >= 26 and counts["GENCLS"] >= 5


@requires_shared
def test_kundur_records_read_as_the_textbook_machine():
    """Kundur's two-area machines (Power System Stability and Control, Example 12.6):
    T'do 8, T''do 0.03, T'qo 0.4, T''qo 0.05, Xd 1.8, Xq 1.7, X'd 0.3, X'q 0.55, X''d 0.25."""
    recs = records(fam("GENROU"), CASES / "kundur" / "kundur_full.dyr")
    assert len(recs) == 4
    want = dict(Tdo_p=8.0, Tdo_pp=0.03, Tqo_p=0.4, Tqo_pp=0.05, Xd=1.8, Xq=1.7, Xd_p=0.3, Xq_p=0.55, Xd_pp=0.25)
    for r in recs:
        assert {k: r[k] for k in want} == want
    assert [r["H"] for r in recs] == [6.5, 6.5, 6.175, 6.175]


# ------------------------------------------------------------------ equilibrium and partials

@requires_shared
@pytest.mark.parametrize("name", ("GENCLS",) + DETAILED)
def test_equilibrium_and_jacobian_on_real_records(name):
    recs = real_records(name)
    assert len(recs) >= (4 if name == "GENCLS" else 10)
    rng = np.random.default_rng(7)
    worst_eq = worst_jac = 0.0
    for P, Q, v, a in OPERATING_POINTS:
        k = kernel_for(name, recs)
        sig = operating_point(len(recs), P, Q, v, a)
        x0, extra, u = init_inputs(k, sig) if name != "GENCLS" else (None, None, None)
        if name == "GENCLS":
            x0, extra = k.initialize(sig)
            u = k.inputs({"VTR": sig["VTR"], "VTI": sig["VTI"], "PM": extra["PM"]})
        worst_eq = max(worst_eq, k.check_equilibrium(x0, u))
        # the outputs reproduce the operating point; IFD = EFD at steady state
        _, y = k.call(Y, x0, u)
        assert np.allclose(y[0], sig["ITR"], atol=1e-12) and np.allclose(y[1], sig["ITI"], atol=1e-12)
        assert np.allclose(y[2], 1.0) and np.allclose(y[3], extra["IFD"], atol=1e-12)
        worst_jac = max(worst_jac, k.check_jacobian(x0, u))
        xp = x0 * (1 + 0.05 * rng.standard_normal(x0.shape)) + 0.01 * rng.standard_normal(x0.shape)
        xp[1] = 1.0 + 0.02 * rng.standard_normal(len(recs))
        up = u * (1 + 0.05 * rng.standard_normal(u.shape))
        worst_jac = max(worst_jac, k.check_jacobian(xp, up))
    assert worst_eq < 1e-10, worst_eq
    assert worst_jac < 1e-6, worst_jac


@pytest.mark.parametrize("name", ("GENCLS",) + DETAILED)
def test_partials_do_not_depend_on_the_flag_mix(name):
    """Y|JAC alone gives the same Yx, Yu and F|JAC the same Jx, Ju as Y|F|JAC."""
    recs = real_records(name, limit=5)
    k = kernel_for(name, recs)
    sig = operating_point(len(recs), 0.8, 0.2, 1.0, 0.1)
    x0, e = k.initialize(sig)
    vals = {"VTR": sig["VTR"], "VTI": sig["VTI"], "EFD": e["EFD"], "PM": e["PM"]}
    u = k.inputs({s: vals[s] for s in k.fam.inputs})
    k.call(Y | F | JAC, x0, u)
    both = [a.copy() for a in (k.Yx, k.Yu, k.Jx, k.Ju)]
    k.call(Y | JAC, x0, u)
    only = [k.Yx.copy(), k.Yu.copy()]
    k.call(F | JAC, x0, u)
    only += [k.Jx.copy(), k.Ju.copy()]
    assert all(np.array_equal(a, b) for a, b in zip(both, only))


@pytest.mark.parametrize("name", DETAILED)
def test_saturation_moves_the_initial_point(name):
    """Initialization includes saturation: with it EFD is larger, and where the q axis
    saturates (GENROU, GENROE, GENSAE) the rotor angle is smaller than the unsaturated
    arg(V + j Xq I); GENSAL's q axis is linear."""
    rec = dict(zip(fam(name).param_names, dyr_records(REFERENCE / "GENROU" / "ThreeBus_GENROU.dyr", "GENROU")[0][3]
                   if name in ROUND else dyr_records(REFERENCE / "GENSAL" / "ThreeBus_GENSAL.dyr", "GENSAL")[0][3]))
    if name in ("GENROE", "GENSAE"):
        rec["S10"], rec["S12"] = 0.1, 0.5
    sig = operating_point(1, 1.0, 0.3, 1.02, 0.0)
    x_sat, e_sat, _ = init_inputs(kernel_for(name, [rec]), sig)
    x_lin, e_lin, _ = init_inputs(kernel_for(name, [dict(rec, S10=0.0, S12=0.0)]), sig)
    V, I = sig["VTR"] + 1j * sig["VTI"], sig["ITR"] + 1j * sig["ITI"]
    assert np.isclose(x_lin[0], np.angle(V + (0.003 + 1j * rec["Xq"]) * I), atol=1e-13)
    assert e_sat["EFD"][0] > e_lin["EFD"][0] + 0.05
    if name == "GENSAL":
        assert np.isclose(x_sat[0], x_lin[0], atol=1e-13)
    else:
        assert x_sat[0] < x_lin[0] - 0.01


# ------------------------------------------------------------------ parameter order

def _open_circuit(k, x, extra=None):
    """Inputs that keep the stator open (I = 0): V = E'' read off the Norton source."""
    n = x.shape[1]
    efd = np.ones(n) if extra is None else extra
    u = k.inputs({"VTR": 0.0, "VTI": 0.0, "EFD": efd, "PM": 0.0})
    _, y = k.call(Y, x, u)
    Is = y[0] + 1j * y[1]
    u[0] = 1.0
    _, y = k.call(Y, x, u)
    E = Is / (Is - (y[0] + 1j * y[1]))            # I(V) = Is - Ys V = 0
    u[0], u[1] = E.real, E.imag
    f, y = k.call(Y | F, x, u)
    assert np.allclose(y[0], 0, atol=1e-12) and np.allclose(y[1], 0, atol=1e-12)
    return f


def observe(name, vals):
    """Each parameter of a DYR record, observed in the model's behaviour (positions as in
    the record): time constants from open-circuit derivatives, H and D from the swing,
    reactances from steady states and the short circuit, S(1.0), S(1.2) from the open-
    circuit field voltage at 1.0 and 1.2 pu."""
    f = fam(name)
    rec = dict(zip(f.param_names, vals))
    lin = dict(rec, S10=0.0, S12=0.0)
    obs = {}
    k = testing.Kernel(f, [lin], unit={"r_source": 0.0, "x_source": 0.0})   # x_source unknown: X''d
    salient = name in SALIENT
    # time constants at open circuit, unsaturated
    x = np.zeros((len(f.states), 1))
    x[0, 0], x[1, 0], x[2, 0] = 0.3, 1.0, 1.0
    x[3 if salient else 4, 0] = 1.0                          # ψkd = E'q: the damper at rest
    fo = _open_circuit(k, x, extra=np.array([2.0]))          # EFD - XADIFD = 1
    obs["Tdo_p"] = 1.0 / fo[2, 0]
    x[3 if salient else 4, 0] = 0.0                          # ψkd = 0: drive 1
    obs["Tdo_pp"] = 1.0 / _open_circuit(k, x)[3 if salient else 4, 0]
    x[3 if salient else 4, 0] = 1.0
    if salient:
        x[4, 0] = 0.5
        obs["Tqo_pp"] = -0.5 / _open_circuit(k, x)[4, 0]
    else:
        x[3, 0], x[5, 0] = 0.5, 0.5                           # E'd = ψkq
        obs["Tqo_p"] = -0.5 / _open_circuit(k, x)[3, 0]
        x[5, 0] = 0.0
        obs["Tqo_pp"] = 0.5 / _open_circuit(k, x)[5, 0]
    # reactances: pure d-axis current (Q = 0.5 at V = 1) and pure q-axis current (P = 0.5)
    xd_, ed_, ud_ = init_inputs(k, {"VTR": np.array([1.0]), "VTI": np.array([0.0]),
                                    "ITR": np.array([0.0]), "ITI": np.array([-0.5])})
    obs["Xd"] = (ed_["EFD"][0] - 1.0) / 0.5
    obs["Xd_p"] = (xd_[2, 0] - 1.0) / 0.5
    obs["Xl"] = obs["Xd_p"] - (xd_[2, 0] - xd_[3 if salient else 4, 0]) / 0.5
    usc = ud_.copy()
    usc[0], usc[1] = 0.0, 0.0
    _, ysc = k.call(Y, xd_, usc)                              # terminal short at t = 0+
    obs["Xd_pp"] = 1.0 / (np.hypot(ysc[0, 0], ysc[1, 0]) - 0.5)
    xq_, eq_, uq_ = init_inputs(k, {"VTR": np.array([1.0]), "VTI": np.array([0.0]),
                                    "ITR": np.array([0.5]), "ITI": np.array([0.0])})
    obs["Xq"] = 2.0 * np.tan(xq_[0, 0])
    if not salient:
        iq = (0.5 * np.exp(-1j * (xq_[0, 0] - np.pi / 2))).imag
        obs["Xq_p"] = obs["Xq"] - xq_[3, 0] / iq                # E'd = (Xq - X'q) i_q
    # H from a PM step, D from a speed offset (Te from the terminal: P + R I² with R = 0)
    up = uq_.copy()
    up[3] += 0.1
    obs["H"] = 0.1 / (2 * k.call(F, xq_, up)[0][1, 0])
    xw = xq_.copy()
    xw[1] = 1.01
    fw, yw = k.call(Y | F, xw, uq_)
    te = (np.array([1.0]) * np.conj(yw[0] + 1j * yw[1])).real
    pm = uq_[3, 0]
    obs["D"] = (pm - 1.01 * (2 * obs["H"] * fw[1, 0] + te[0])) / 0.01
    # S(1.0), S(1.2): open-circuit field voltage at 1.0 and 1.2 pu (saturated record)
    ks = testing.Kernel(f, [rec, rec], unit={"r_source": 0.0, "x_source": 0.0})
    _, es, _ = init_inputs(ks, {"VTR": np.array([1.0, 1.2]), "VTI": np.zeros(2), "ITR": np.zeros(2), "ITI": np.zeros(2)})
    obs["S10"], obs["S12"] = es["EFD"][0] - 1.0, es["EFD"][1] / 1.2 - 1.0
    return [obs[p] for p in f.param_names]


@requires_shared
@pytest.mark.parametrize("name,path", [
    ("GENROU", CASES / "ieee14" / "ieee14.dyr"), ("GENROU", CASES / "activsg2000" / "ACTIVSg2000_dynamics.dyr"),
    ("GENROU", REFERENCE / "GENROU" / "ThreeBus_GENROU.dyr"), ("GENSAL", CASES / "activsg2000" / "ACTIVSg2000_dynamics.dyr"),
    ("GENSAL", REFERENCE / "GENSAL" / "ThreeBus_GENSAL.dyr")])
def test_parameter_order_observed(name, path):
    """Every DYR position shows up where PSS/E puts it: a model whose parameter list had
    two entries swapped would observe the other value."""
    for model in ((name, "GENROE") if name == "GENROU" else (name, "GENSAE")):
        n = 0
        for _, _, _, vals in dyr_records(path, name)[:3]:
            if model in ("GENROE", "GENSAE") and not vals[-1] >= vals[-2]:
                continue
            got = observe(model, vals)
            assert np.allclose(got, vals, rtol=1e-9, atol=1e-9), (model, list(zip(fam(model).param_names, vals, got)))
            n += 1
        assert n >= 1


def test_gencls_parameter_order():
    k = testing.Kernel(fam("GENCLS"), [{"H": 3.148, "D": 2.0}], unit={"r_source": 0.0, "x_source": 0.3})
    x0, e = k.initialize(operating_point(1, 0.5, 0.1, 1.0, 0.0))
    u = k.inputs({"VTR": 1.0, "VTI": 0.0, "PM": e["PM"] + 0.1})
    assert np.isclose(0.1 / (2 * k.call(F, x0, u)[0][1, 0]), 3.148)
    x0[1] = 1.01
    u = k.inputs({"VTR": 1.0, "VTI": 0.0, "PM": e["PM"]})
    assert np.isclose(-k.call(F, x0, u)[0][1, 0] * 2 * 3.148 / 0.01, 2.0)


# ------------------------------------------------------------------ swing and torque

@pytest.mark.parametrize("name", DETAILED + ("GENCLS",))
def test_swing_convention(name):
    """PSS/E: dω/dt = ((PM - D Δω)/ω - Te)/(2H) for the detailed machines, GENCLS
    (PM - Te - D Δω)/(2H); Te the air-gap power P + R|I|² (no speed in the stator)."""
    recs = real_records(name, limit=5)
    k = kernel_for(name, recs)
    sig = operating_point(len(recs), 0.8, 0.2, 1.0, 0.1)
    x0, e = k.initialize(sig)
    names = {"VTR": sig["VTR"], "VTI": sig["VTI"], "EFD": e["EFD"], "PM": e["PM"] + 0.2}
    u = k.inputs({s: names[s] for s in k.fam.inputs})
    x = x0.copy()
    x[1] = 1.03
    x[0] += 0.05
    f, y = k.call(Y | F, x, u)
    V = sig["VTR"] + 1j * sig["VTI"]
    I = y[0] + 1j * y[1]
    te = (V * np.conj(I)).real + k.p[k.fam.row("r_source")] * np.abs(I) ** 2
    H = np.array([r["H"] for r in recs])
    D = np.array([r["D"] for r in recs])
    pm = e["PM"] + 0.2
    acc = (pm - te - D * 0.03) if name == "GENCLS" else ((pm - D * 0.03) / 1.03 - te)
    want = np.divide(acc, 2 * H, out=np.zeros_like(acc), where=H > 0)     # H = 0: an infinite bus
    assert np.allclose(f[1], want, rtol=1e-12, atol=1e-14)
    assert np.allclose(f[0], 2 * np.pi * 60 * 0.03)


def test_gencls_infinite_bus_does_not_move():
    k = testing.Kernel(fam("GENCLS"), [{"H": 0.0, "D": 0.0}], unit={"r_source": 0.0, "x_source": 1e-5})
    x0, e = k.initialize(operating_point(1, -0.5, 0.2, 1.05, 0.0))
    assert np.isclose(e["EFD"][0], abs(1.05 + 1e-5j * np.conj((-0.5 + 0.2j) / 1.05)))
    for v in (0.0, 0.5, 1.3):
        f, y = k.call(Y | F, x0, k.inputs({"VTR": v, "VTI": 0.2, "PM": 7.0}))
        assert np.all(f == 0.0) and y[2, 0] == 1.0


# ------------------------------------------------------------------ short circuit and limiting cases

@pytest.mark.parametrize("name", DETAILED + ("GENCLS",))
def test_short_circuit_current_is_subtransient(name):
    """A three-phase terminal short (V = 0) gives |I(0+)| = |E''| / |R + j X''d| with
    E'' = V0 + (R + j X''d) I0 (E' and ZSORCE for GENCLS)."""
    recs = real_records(name, limit=8)
    k = kernel_for(name, recs)
    sig = operating_point(len(recs), 0.9, 0.3, 1.02, 0.4)
    x0, e = k.initialize(sig)
    V, I = sig["VTR"] + 1j * sig["VTI"], sig["ITR"] + 1j * sig["ITI"]
    Z = k.p[k.fam.row("r_source")] + 1j * k.p[k.fam.row("x_source")]
    vals = {"VTR": 0.0, "VTI": 0.0, "EFD": e["EFD"], "PM": e["PM"]}
    _, y = k.call(Y, x0, k.inputs({s: vals[s] for s in k.fam.inputs}))
    assert np.allclose(np.hypot(y[0], y[1]), np.abs(V + Z * I) / np.abs(Z), rtol=1e-12)
    if name != "GENCLS":
        assert np.allclose(k.p[k.fam.row("x_source")], [r["Xd_pp"] for r in recs])


@pytest.mark.parametrize("round_,expo", [("GENROU", "GENROE"), ("GENSAL", "GENSAE")])
def test_without_saturation_the_exponential_models_are_the_quadratic_ones(round_, expo):
    recs = [dict(r, S10=0.0, S12=0.0) for r in real_records(round_, limit=6)]
    ka, kb = kernel_for(round_, recs), kernel_for(expo, recs)
    sig = operating_point(len(recs), 0.7, 0.1, 1.0, 0.3)
    xa, ea, ua = init_inputs(ka, sig)
    xb, eb, ub = init_inputs(kb, sig)
    assert np.allclose(xa, xb, atol=1e-14) and np.allclose(ea["EFD"], eb["EFD"], atol=1e-14)
    rng = np.random.default_rng(3)
    x = xa * (1 + 0.1 * rng.standard_normal(xa.shape))
    fa, ya = ka.call(Y | F | JAC, x, ua)
    Ja = ka.Jx.copy()
    fb, yb = kb.call(Y | F | JAC, x, ua)
    assert np.allclose(fa, fb, atol=1e-14) and np.allclose(ya, yb, atol=1e-14) and np.allclose(Ja, kb.Jx, atol=1e-13)


def test_genrou_without_q_transient_circuit_is_gensal():
    """GENROU with X'q = Xq (no q-axis transient circuit) and no saturation is GENSAL:
    the same PSS/E line trip gives the same rotor angle."""
    vals = dyr_records(REFERENCE / "GENSAL" / "ThreeBus_GENSAL.dyr", "GENSAL")[0][3]
    sal = dict(zip(fam("GENSAL").param_names, vals), S10=0.0, S12=0.0)
    rou = dict(Tdo_p=sal["Tdo_p"], Tdo_pp=sal["Tdo_pp"], Tqo_p=1.0, Tqo_pp=sal["Tqo_pp"], H=sal["H"], D=sal["D"],
               Xd=sal["Xd"], Xq=sal["Xq"], Xd_p=sal["Xd_p"], Xq_p=sal["Xq"], Xd_pp=sal["Xd_pp"], Xl=sal["Xl"],
               S10=0.0, S12=0.0)
    ta, aa = three_bus(fam("GENSAL"), sal).run(t_end=5.0, rtol=1e-11)
    tb, ab = three_bus(fam("GENROU"), rou).run(t_end=5.0, rtol=1e-11)
    assert np.max(np.abs(aa - ab)) < 1e-7 and np.ptp(aa) > 1.0


def test_short_circuit_decay_follows_the_time_constants():
    """From no load, a terminal short decays from E/X''d through E/X'd to E/Xd with the
    classical short-circuit time constants T''d ≈ T''do X''d/X'd, T'd ≈ T'do X'd/Xd."""
    from scipy.integrate import solve_ivp
    f = fam("GENROU")
    vals = [8.0, 0.03, 0.4, 0.05, 6.5, 0.0, 1.8, 1.7, 0.3, 0.55, 0.25, 0.2, 0.0, 0.0]
    k = testing.Kernel(f, [dict(zip(f.param_names, vals))], unit={"x_source": 0.25})
    x0, e, _ = init_inputs(k, {"VTR": np.array([1.0]), "VTI": np.zeros(1), "ITR": np.zeros(1), "ITI": np.zeros(1)})
    u = k.inputs({"VTR": 0.0, "VTI": 0.0, "EFD": e["EFD"], "PM": e["PM"]})
    ts = np.linspace(0, 5, 201)
    sol = solve_ivp(lambda t, z: k.call(F, z.reshape(-1, 1), u)[0][:, 0], (0, 5), x0[:, 0], t_eval=ts,
                    method="Radau", rtol=1e-10, atol=1e-12, jac=lambda t, z: (k.call(F | JAC, z.reshape(-1, 1), u), k.Jx[0].copy())[1])
    cur = np.array([np.hypot(*k.call(Y, z.reshape(-1, 1), u)[1][:2, 0]) for z in sol.y.T])
    Td2, Td1 = 0.03 * 0.25 / 0.3, 8.0 * 0.3 / 1.8
    classic = 1 / 1.8 + (1 / 0.3 - 1 / 1.8) * np.exp(-ts / Td1) + (1 / 0.25 - 1 / 0.3) * np.exp(-ts / Td2)
    assert np.isclose(cur[0], 4.0, rtol=1e-12)
    assert np.max(np.abs(cur / classic - 1)) < 0.025


# ------------------------------------------------------------------ saturation

def test_quadratic_saturation_passes_through_both_points_of_real_records():
    s = np.array([[r["S10"], r["S12"]] for r in real_records("GENROU", limit=400) + real_records("GENSAL")
                  if r["S10"] > 0 and r["S12"] > 0])
    assert len(s) > 50
    a, b = quadratic_saturation_coefficients(s[:, 0], s[:, 1])
    for (s10, s12), aa, bb in zip(s, a, b):
        assert np.isclose(quadratic_saturation(1.0, aa, bb)[0], s10, rtol=1e-12)
        assert np.isclose(quadratic_saturation(1.2, aa, bb)[0], s12, rtol=1e-12)
        assert quadratic_saturation(aa * 0.999, aa, bb) == (0.0, 0.0)


def test_saturation_edge_cases_and_derivative():
    # a zero in either point switches saturation off (OpenIPSL SE, PowerSystems.jl)
    for kind in (QUADRATIC, EXPONENTIAL):
        a, b = saturation_coefficients(kind, [0.0, 0.1, 0.0], [0.3, 0.0, 0.0])
        for j in range(3):
            assert saturation(kind, 1.1, a[j], b[j]) == (0.0, 0.0)
    # impossible quadratic data: NaN coefficients, refused by check
    a, b = quadratic_saturation_coefficients([0.1, 0.1], [0.1 / 1.2, 0.05])
    assert np.all(np.isnan(a)) and np.all(np.isnan(b))
    # exponential: S(1.0) ψ^X through both points; derivatives against central differences
    a, b = saturation_coefficients(EXPONENTIAL, [0.0392], [0.2672])
    assert np.isclose(saturation(EXPONENTIAL, 1.0, a[0], b[0])[0], 0.0392)
    assert np.isclose(saturation(EXPONENTIAL, 1.2, a[0], b[0])[0], 0.2672)
    aq, bq = quadratic_saturation_coefficients([0.1], [0.8])
    for kind, aa, bb in ((EXPONENTIAL, a[0], b[0]), (QUADRATIC, aq[0], bq[0])):
        for psi in (0.95, 1.1, 1.3):
            h = 1e-6
            fd = (saturation(kind, psi + h, aa, bb)[0] - saturation(kind, psi - h, aa, bb)[0]) / (2 * h)
            assert np.isclose(saturation(kind, psi, aa, bb)[1], fd, rtol=1e-7)


# ------------------------------------------------------------------ check, ZSORCE and InitError

def _rec(name, **kw):
    vals = (dyr_records(REFERENCE / "GENROU" / "ThreeBus_GENROU.dyr", "GENROU")[0][3] if name in ROUND
            else dyr_records(REFERENCE / "GENSAL" / "ThreeBus_GENSAL.dyr", "GENSAL")[0][3])
    return dict(zip(fam(name).param_names, vals), **kw)


@pytest.mark.parametrize("name", DETAILED)
def test_check_problems(name):
    f = fam(name)
    assert f.validate(_rec(name)) == []
    bad = {"Xd_pp": dict(Xd_pp=0.5), "Xl": dict(Xl=0.3), "Tdo_pp": dict(Tdo_pp=9.0), "Xd_p": dict(Xd_p=2.5, Xd_pp=0.25)}
    if name in ROUND:
        bad["Xq_p"] = dict(Xq_p=1.9)
        bad["Tqo_pp"] = dict(Tqo_pp=0.5)
    for param, change in bad.items():
        probs = f.validate(_rec(name, **change))
        assert param in [p for p, _ in probs], (name, change, probs)
    sat = dict(S10=0.1, S12=0.08)           # 1.2·S(1.2) < S(1.0): no quadratic; S(1.2) < S(1.0): no exponential
    assert any(p == "S12" for p, _ in f.validate(_rec(name, **sat)))
    assert f.validate(_rec(name, S10=0.0, S12=0.3)) == []


@requires_shared
def test_zsorce_must_match_xdpp():
    """PSS/E requires ZSORCE X = X''d; ieee14's RAW (written by ANDES) has 0.13 and 0.12
    against X''d 0.28 and 0.34 on four of five units: each is reported, naming both."""
    f = fam("GENROU")
    recs = records(f, CASES / "ieee14" / "ieee14.dyr")
    zx = {1: 0.23, 2: 0.13, 3: 0.13, 6: 0.12, 8: 0.12}             # ieee14.raw generator ZX
    buses = [b for b, _, _, _ in dyr_records(CASES / "ieee14" / "ieee14.dyr", "GENROU")]
    flagged = []
    for bus, rec in zip(buses, recs):
        probs = f.validate(rec, {"x_source": zx[bus], "r_source": 0.0})
        assert f.validate(rec) == []                               # ZSORCE unknown: nothing to compare
        if probs:
            assert len(probs) == 1 and probs[0][0] == "Xd_pp" and "ZSORCE" in probs[0][1], probs
            flagged.append(bus)
    assert flagged == [2, 3, 6, 8]
    # the stator uses ZSORCE X: the short-circuit current follows it, not X''d
    k = testing.Kernel(f, [recs[1]], unit={"x_source": 0.13})
    x0, e, u = init_inputs(k, operating_point(1, 0.4, 0.1, 1.0, 0.0))
    V, I = 1.0, np.conj(0.4 + 0.1j)
    u[0], u[1] = 0.0, 0.0
    _, y = k.call(Y, x0, u)
    assert np.isclose(np.hypot(y[0, 0], y[1, 0]), abs(V + 0.13j * I) / 0.13)


def test_init_errors():
    k = testing.Kernel(fam("GENROU"), [_rec("GENROU")], unit={"x_source": 0.25})
    with pytest.raises(InitError) as err:
        k.initialize({"VTR": 0.0, "VTI": 0.0, "ITR": 0.5, "ITI": 0.0})
    assert err.value.problems[0][0] == 0 and "terminal voltage" in err.value.problems[0][1]
    kc = testing.Kernel(fam("GENCLS"), [{"H": 3.0, "D": 0.0}], unit={"r_source": 0.0, "x_source": 0.0})
    with pytest.raises(InitError) as err:
        kc.initialize(operating_point(1, 0.5, 0.0, 1.0, 0.0))
    assert "ZSORCE" in err.value.problems[0][1]
    assert [p for p, _ in fam("GENCLS").validate({"H": 3.0, "D": 0.0}, {"x_source": 0.0, "r_source": 0.0})] == ["H"]


# ------------------------------------------------------------------ PSS/E's own runs

REFS = {  # model: (DYR, CSV, PSS/E ANGL at t = 0 in deg)
    "GENROU": ("GENROU/ThreeBus_GENROU.dyr", "GENROU/TEST_GENROU.csv", 55.0949),
    "GENSAL": ("GENSAL/ThreeBus_GENSAL.dyr", "GENSAL/TEST_GENSAL.csv", 35.4891),
}
SAMPLED = {  # model: (record, column of data/psse_threebus_gensae_genroe.csv, PSS/E ANGL at t = 0)
    "GENSAE": ([5.0, 0.05, 0.2, 5.0, 0.0, 1.0, 0.75, 0.4, 0.25, 0.1, 0.11, 0.62], 1, 33.4912),
    "GENROE": ([8.0, 0.03, 0.4, 0.05, 6.175, 0.05, 1.8, 1.7, 0.3, 0.55, 0.25, 0.2, 0.0392, 0.2672], 2, 57.7287),
}


@pytest.mark.parametrize("name", ("GENROU", "GENSAL"))
def test_psse_three_bus_line_trip(name):
    """PSS/E's three-bus case (ThreeBusMulti, line 101-102 tripped at 1 s, no exciter or
    governor): the initial rotor angle to the CSV's 4 decimals and the 20-s rotor angle
    within 0.01° (PSID accepts 0.1 rad = 5.7°; achieved 0.0037° GENROU, 0.0015° GENSAL)."""
    dyr, csv, angl0 = REFS[name]
    f = fam(name)
    net = three_bus(f, records(f, REFERENCE / dyr)[0])
    assert abs(np.rad2deg(net.x_gen[0, 0]) - angl0) < 1e-4
    t, a = net.run()
    tr, ar = reference_csv(REFERENCE / csv)
    assert np.max(np.abs(np.interp(tr, t, a) - ar)) < 0.01


@pytest.mark.parametrize("name", ("GENSAE", "GENROE"))
def test_psse_three_bus_line_trip_exponential(name):
    """The same case run by PSS/E with GENSAE (GENSAL's data) and GENROE, sampled every
    0.05 s over 1-5 s (tests/models/data, from PSID's benchmarks): initial angle to 4
    decimals (GENSAE's 33.4912° ≠ GENSAL's 35.4891°: its q axis saturates) and the angle
    within 0.01° (achieved 0.0011° GENSAE, 0.0045° GENROE)."""
    vals, col, angl0 = SAMPLED[name]
    f = fam(name)
    net = three_bus(f, dict(zip(f.param_names, vals)))
    assert abs(np.rad2deg(net.x_gen[0, 0]) - angl0) < 1e-4
    t, a = net.run(t_end=5.0)
    d = np.loadtxt(DATA / "psse_threebus_gensae_genroe.csv", delimiter=",", comments=("#", "t"))
    post = t >= 1.0
    got = np.interp(d[1:, 0], t[post][1:], a[post][1:])
    assert np.max(np.abs(got - d[1:, col])) < 0.01


def test_psse_swing_convention_is_visible_in_its_runs():
    """Replacing PSS/E's (PM - D Δω)/ω by PM - D Δω (mechanical torque = power) makes the
    GENROU line trip miss PSS/E by > 0.03° instead of < 0.005°: PSS/E divides by speed."""
    f = fam("GENROU")
    rec = records(f, REFERENCE / "GENROU" / "ThreeBus_GENROU.dyr")[0]
    tr, ar = reference_csv(REFERENCE / "GENROU" / "TEST_GENROU.csv")
    errs = []
    for torque_is_power in (False, True):
        net = three_bus(f, rec)
        pm0 = float(net.u_gen["PM"][0])
        if torque_is_power:      # feed PM' with (PM' - D Δω)/ω = PM - D Δω
            net.pm_hook = lambda w: w * (pm0 - rec["D"] * (w - 1)) + rec["D"] * (w - 1)
        t, a = net.run()
        errs.append(np.max(np.abs(np.interp(tr, t, a) - ar)))
    assert errs[0] < 0.005 and errs[1] > 0.03, errs


def test_psse_gensal_saturates_on_eqp():
    """GENSAL's saturation is Se(E'q)·E'q: evaluated on ψ''d instead (Se(ψ''d)·ψ''d, emulated
    through EFD), the PSS/E GENSAL line trip is missed by > 0.1° instead of < 0.002°."""
    f = fam("GENSAL")
    rec = records(f, REFERENCE / "GENSAL" / "ThreeBus_GENSAL.dyr")[0]
    tr, ar = reference_csv(REFERENCE / "GENSAL" / "TEST_GENSAL.csv")
    a_, b_ = quadratic_saturation_coefficients(rec["S10"], rec["S12"])
    k3d = (rec["Xd_pp"] - rec["Xl"]) / (rec["Xd_p"] - rec["Xl"])

    def delta_xad(x):      # XADIFD with Se(ψ''d) ψ''d minus PSS/E's Se(E'q) E'q
        eq1, psid2 = x[2], k3d * x[2] + (1 - k3d) * x[3]
        return (quadratic_saturation(psid2, float(a_), float(b_))[0] * psid2
                - quadratic_saturation(eq1, float(a_), float(b_))[0] * eq1)

    errs = []
    for variant in (False, True):
        net = three_bus(f, rec)
        if variant:
            efd0, d0 = float(net.u_gen["EFD"][0]), delta_xad(net.x_gen[:, 0])
            net.efd_hook = lambda x: efd0 + d0 - delta_xad(x)
        t, a = net.run()
        errs.append(np.max(np.abs(np.interp(tr, t, a) - ar)))
    assert errs[0] < 0.002 and errs[1] > 0.1, errs


def _heun(net, t_end=20.0, dt=1 / 120):
    """PSS/E-like fixed-step modified Euler (half a cycle)."""
    ui = net.inf.inputs({"VTR": 0.0, "VTI": 0.0, **net.u_inf})
    net._Ii, net._Yi = net._norton(net.inf, net.x_inf, ui)
    net._ug = net.gen.inputs({"VTR": 0.0, "VTI": 0.0, **net.u_gen})
    z = np.r_[net.x_inf[:, 0], net.x_gen[:, 0]]
    Y1, Y2 = net._ybus(True), net._ybus(False)
    ts, angles = [0.0], [np.rad2deg(z[2])]
    for i in range(int(round(t_end / dt))):
        t = i * dt
        Yn = Y1 if t < 1.0 - 1e-9 else Y2
        k1 = net._rhs(t, z, Yn)
        k2 = net._rhs(t + dt, z + dt * k1, Yn)
        z = z + 0.5 * dt * (k1 + k2)
        ts.append((i + 1) * dt)
        angles.append(np.rad2deg(z[2]))
    return np.array(ts), np.array(angles)


def test_psse_omib_gencls():
    """PSS/E's OMIB (Test01: GENCLS H 3.148, D 2 against an infinite bus, one of two
    circuits tripped): the initial angle, and the 20-s angle within 0.01° with a half-
    cycle modified Euler step like PSS/E's (0.008° achieved; an adaptive integrator is
    0.063° off, the difference being the explicit method's phase error). GENCLS's swing
    is a power balance: the torque form (PM - D Δω)/ω misses PSS/E by > 0.1°."""
    f = fam("GENCLS")
    rec = records(f, REFERENCE / "Test01" / "OMIB.dyr")[1]
    tr, ar = reference_csv(REFERENCE / "Test01" / "Test01_delta.csv")
    net = omib(f, rec)
    assert abs(np.rad2deg(net.x_gen[0, 0]) - ar[0]) < 1e-4
    t, a = _heun(net)
    assert np.max(np.abs(np.interp(tr, t, a) - ar)) < 0.01
    net = omib(f, rec)
    pm0 = float(net.u_gen["PM"][0])
    net.pm_hook = lambda w: (pm0 - rec["D"] * (w - 1)) / w + rec["D"] * (w - 1)
    t, a = _heun(net)
    assert np.max(np.abs(np.interp(tr, t, a) - ar)) > 0.1
