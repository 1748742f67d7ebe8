"""PSS/E AC and static exciters of group B: ESST3A, ESST4B, ESAC1A, EXAC1, EXAC2, EXPIC1,
ESAC6A — with the parameter sets of the real DYR records that use them.

What is shown: equilibrium at initialization (< 1e-10) and analytic partials against
central differences (< 1e-6) at several operating points, perturbed states, limits free
and held; every limit driven and acting as PSS/E applies it (non-windup holds and
releases, windup clips, the VE >= 0 floor, VBMAX/VGMAX caps, the EXAC2 LV gate, the
ESAC6A VT-proportional limits), zero time constants (algebraic states), InitError and
check() paths, and the DYR parameter order (each position's value observed in the
kernel's response).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pfscreen.models import registry, testing
from pfscreen.models.base import F, JAC, Y, InitError
from pfscreen.models.exciters import _ac_common as acc
from tests.shared_data import PSSE_CASES, PSSE_REFERENCE, need

CASES = PSSE_CASES
REF = PSSE_REFERENCE
ACTIVSG = CASES / "activsg2000" / "ACTIVSg2000_dynamics.dyr"
SOURCES = {
    "ESST3A": [CASES / "ieee14" / "ieee14.dyr"],
    "ESST4B": [ACTIVSG],
    "ESAC1A": [ACTIVSG, REF / "AC1A" / "ThreeBus_ESAC1A.dyr", REF / "TGOV1" / "ThreeBus_TGOV1.dyr"],
    "EXAC1": [ACTIVSG],
    "EXAC2": [ACTIVSG],
    "EXPIC1": [ACTIVSG],
    "ESAC6A": [ACTIVSG],
}
MODELS = list(SOURCES)
MAX_RECORDS = 60

pytestmark = pytest.mark.skipif(not ACTIVSG.exists(), reason="shared PSS/E cases not present")


def dyr_records(path: Path, model: str) -> list[list[float]]:
    """The parameter values of every ``bus 'MODEL' id v1 v2 ... /`` record of ``model``."""
    out = []
    for rec in path.read_text().split("/"):
        tok = rec.split()
        if len(tok) > 3 and tok[1].strip("'").upper() == model:
            out.append([float(v) for v in tok[3:]])
    return out


def records(model: str) -> list[dict]:
    fam = registry.family(model)
    if not any(p.exists() for p in SOURCES[model]):
        need(*SOURCES[model])
    vals = [v for path in SOURCES[model] if path.exists() for v in dyr_records(path, model)]
    return [dict(zip(fam.param_names, v)) for v in vals[:MAX_RECORDS]]


# operating points: (|V|, angle, P, Q) on MBASE, and a field voltage of a round-rotor machine
OPS = [(1.02, 0.3, 0.8, 0.3), (1.0, 0.1, 0.4, -0.05), (1.04, -0.2, 0.95, 0.45)]


def signals(op, n):
    vm, ang, pp, qq = op
    v = vm * np.exp(1j * ang)
    i = np.conj((pp + 1j * qq) / v)
    efd = abs(v + 1j * 1.6 * i) * 1.05          # an unsaturated round-rotor machine, xd ≈ 1.6
    one = np.ones(n)
    return dict(VT=vm * one, VTR=v.real * one, VTI=v.imag * one, ITR=i.real * one, ITI=i.imag * one,
                EFD=efd * one, IFD=1.04 * efd * one, VS=0.0 * one, DVREF=0.0 * one)


def init_ok(model, recs, sig):
    """Kernel and initial states for the devices that initialize at ``sig`` (the others
    raise InitError: their limits cannot deliver that EFD)."""
    fam = registry.family(model)
    kn = testing.Kernel(fam, recs)
    try:
        x0, _ = kn.initialize(sig)
        return kn, x0, recs, sig
    except InitError as e:
        bad = {pr[0] for pr in e.problems}
    keep = [k for k in range(len(recs)) if k not in bad]
    recs = [recs[k] for k in keep]
    sig = {s: v[keep] for s, v in sig.items()}
    kn = testing.Kernel(fam, recs)
    x0, _ = kn.initialize(sig)
    return kn, x0, recs, sig


def one(model, rec, op=OPS[0], **sig_over):
    """Kernel, x0, u of a single device."""
    kn = testing.Kernel(registry.family(model), [rec])
    sig = signals(op, 1)
    sig.update({k: np.atleast_1d(np.asarray(v, float)) for k, v in sig_over.items()})
    x0, _ = kn.initialize(sig)
    return kn, x0, kn.inputs(sig), sig


# ------------------------------------------------------------------ registry and order

@pytest.mark.parametrize("model", MODELS)
def test_registry_and_record_length(model):
    fam = registry.family(model)
    assert fam is not None and fam.role == "exciter" and fam.name == model
    if not any(p.exists() for p in SOURCES[model]):
        need(*SOURCES[model])
    vals = [v for path in SOURCES[model] if path.exists() for v in dyr_records(path, model)]
    assert vals, model
    assert {len(v) for v in vals} == {len(fam.params)}
    for rec in records(model):
        assert fam.validate(rec) == [], (model, fam.validate(rec))


# ------------------------------------------------------------------ equilibrium and partials

@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("op", OPS)
def test_equilibrium_and_jacobian(model, op):
    recs = records(model)
    kn, x0, recs, sig = init_ok(model, recs, signals(op, len(recs)))
    assert len(recs) >= min(3, len(records(model)) - 2), f"{model}: too few devices initialize"
    u = kn.inputs(sig)
    assert kn.check_equilibrium(x0, u) < 1e-10
    f0, y0 = kn.call(Y | F, x0, u)
    np.testing.assert_allclose(y0[0], sig["EFD"], rtol=1e-12, atol=1e-12)   # EFD delivered
    assert np.all(kn.mode == 0.0)
    # no switching function sits on zero (a static cap such as VBMAX may be active: zc < 0)
    assert np.all(kn.zc != 0.0), f"{model}: a switching function is zero at the initial point"
    assert kn.check_jacobian(x0, u) < 1e-6
    rng = np.random.default_rng(7)
    for _ in range(2):
        xp = x0 * (1 + 0.03 * rng.standard_normal(x0.shape)) + 0.01 * rng.standard_normal(x0.shape)
        up = u * (1 + 0.02 * rng.standard_normal(u.shape))
        xp = kn.update(xp, up)
        assert kn.check_jacobian(xp, up) < 1e-6


# states held at non-windup limits: (state index, row of its upper limit, row of its lower limit)
HELD = {
    "ESAC1A": [(2, "VAMAX", "VAMIN")],
    "EXAC1": [(2, "VRMAX", "VRMIN")],
    "EXAC2": [(2, "VAMAX", "VAMIN")],
    "ESST3A": [(2, "VRMAX", "VRMIN"), (3, "VMMAX", "VMMIN")],
    "ESST4B": [],
    "EXPIC1": [],
    "ESAC6A": [],
}


# (model, push) where no non-windup limit can be held: ESST3A's VM cannot reach VMMAX = 99
# (VR <= KA·VIMAX); ESAC6A's only one is the VE floor, and its records have KC = 0 (the
# floor is shown in test_esac6a_ve_floor)
NO_HOLD = {("ESST3A", 3.0), ("ESAC6A", 3.0), ("ESAC6A", -3.0)}
# limits that coincide in the real records (ESST4B VRMAX = VMMAX with KPM = 1, EXPIC1
# VR1 = VRMAX) put a held signal exactly on a second limit's corner, where central
# differences straddle the kink; they are set apart here
SPREAD = {"ESST4B": ("VMMAX", "VMMIN"), "EXPIC1": ("VRMAX", "VRMIN")}


def settle_algebraic(kn, x, u, sweeps=12):
    """Solve the algebraic states (residual = input - state) by substitution."""
    alg = kn.fam.algebraic(kn.p)
    for _ in range(sweeps):
        f, _ = kn.call(Y | F, x, u)
        x = np.where(alg, x + f, x)
    return x


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("push", [+3.0, -3.0])
def test_jacobian_with_limits_held(model, push):
    recs = [dict(r, **{n: 1.5 * r[n] for n in SPREAD.get(model, ())}) for r in records(model)]
    kn, x0, recs, sig = init_ok(model, recs, signals(OPS[0], len(recs)))
    fam = kn.fam
    sig = {**sig, "DVREF": push + 0 * sig["DVREF"]}
    u = kn.inputs(sig)
    x = x0.copy()
    for s, hi, lo in HELD[model]:
        x[s] = kn.p[fam.row(hi if push > 0 else lo)]
    if model == "ESST3A":
        x[1] = kn.p[fam.row("VIMAX" if push > 0 else "VIMIN")]   # the lead-lag pushed with the input
    if model in ("ESAC1A", "EXAC1", "EXAC2", "ESAC6A") and push < 0:
        # VE at its floor, where VE·FEX and VE·SE(VE) are smooth on both sides (KC > 0, A >= 0;
        # with KC = 0 or A < 0 they have a kink or jump at VE = 0 that central differences straddle)
        kc = kn.p[fam.row("KC")]
        a = kn.p[fam.row("SA")]
        ve = 3 if model != "ESAC6A" else 4
        x[ve] = np.where((kc > 0) & (a >= 0), 0.0, x[ve])
    x = settle_algebraic(kn, x, u)
    x = kn.update(x, u)
    if (model, push) not in NO_HOLD:
        assert np.any(kn.mode != 0.0), f"{model}: no limit held"
    assert kn.check_jacobian(x, u) < 1e-6


# ------------------------------------------------------------------ open-loop time responses

def simulate(kn, x0, u_of_t, t_end, breaks=()):
    """Integrate the kernel's f (one device, no algebraic state) with solve_ivp, ending a
    step at every switching-function sign change and at the input breaks, and re-deciding
    the modes there (the engine's contract). Returns (t, x, y) samples."""
    ns = x0.shape[0]
    t, x = 0.0, x0.reshape(ns, 1).copy()
    T, X, Ys = [0.0], [x[:, 0].copy()], []
    stops = sorted([b for b in breaks if 0 < b < t_end]) + [t_end]
    for _ in range(400):
        u = u_of_t(t + 1e-9)
        x = kn.update(x, u)

        def rhs(tt, xv):
            f, _ = kn.call(Y | F, xv.reshape(ns, 1), u_of_t(tt))
            return f[:, 0]

        events = []
        for j in range(kn.fam.n_zc):
            def ev(tt, xv, j=j):
                kn.call(Y | F, xv.reshape(ns, 1), u_of_t(tt))
                return kn.zc[j, 0]
            ev.terminal = True
            events.append(ev)
        t_stop = next(s for s in stops if s > t + 1e-12)
        sol = solve_ivp(rhs, (t, t_stop), x[:, 0], method="LSODA", events=events, rtol=1e-9, atol=1e-11,
                        max_step=0.01)
        T += list(sol.t[1:])
        X += list(sol.y[:, 1:].T)
        t, x = sol.t[-1], sol.y[:, -1].reshape(ns, 1).copy()
        if t >= t_end - 1e-12:
            break
        if sol.status == 1:          # ended at a switching function: step just past the crossing
            x = x + 1e-7 * rhs(t, x[:, 0]).reshape(ns, 1)
            t += 1e-7
    T, X = np.array(T), np.array(X)
    for xv, tt in zip(X, T):
        _, y = kn.call(Y, xv.reshape(ns, 1), u_of_t(tt))
        Ys.append(y[0, 0])
    return T, X, np.array(Ys)


AC1A_REF = dict(zip(registry.family("ESAC1A").param_names,
                    dyr_records(REF / "AC1A" / "ThreeBus_ESAC1A.dyr", "ESAC1A")[0])) if (REF / "AC1A").exists() else {}


def test_esac1a_nonwindup_va_holds_and_releases():
    rec = dict(AC1A_REF, VAMAX=4.0)                     # reachable with a +0.2 pu reference step
    kn, x0, u0, sig = one("ESAC1A", rec)
    assert not kn.fam.algebraic(kn.p).any()

    def u_of_t(t):
        return kn.inputs({**sig, "DVREF": np.array([0.2 if t < 1.0 else -0.2])})

    T, X, Yv = simulate(kn, x0, u_of_t, 1.5, breaks=(1.0,))
    va, xll = X[:, 2], X[:, 1]
    held = (T > 0.3) & (T < 1.0)
    assert np.max(va) <= 4.0 + 1e-9                    # never beyond VAMAX
    assert np.all(np.abs(va[held] - 4.0) < 1e-9)       # held there (non-windup: the state itself)
    # released exactly when its raw derivative KA·VLL - VA turns inward (TC = 0: VLL = xll),
    # not after unwinding a state that kept integrating (a windup lag would sit near KA·VLL ≈ 40)
    after = T > 1.0
    t_raw = T[after][np.argmax(rec["KA"] * xll[after] < 4.0)]
    t_leave = T[after][np.argmax(va[after] < 4.0 - 1e-7)]
    assert abs(t_leave - t_raw) < 2e-3
    assert va[-1] < 0.0                                 # and then follows the reversed error


def test_esac1a_ve_floor_and_windup_vr_clip():
    recs = records("ESAC1A")
    rec = recs[0]                                       # ACTIVSg: VAMAX 15.2 > VRMAX 9
    kn, x0, u0, sig = one("ESAC1A", rec)
    p = kn.p
    fam = kn.fam
    # windup VR clip: VA beyond VRMAX drives the exciter with VR = VRMAX, VA itself free
    x = x0.copy()
    x[2] = 12.0
    x = kn.update(x, u0)
    f, y = kn.call(Y | F, x, u0)
    vfe = p[fam.row("KD"), 0] * sig["IFD"][0] + p[fam.row("KE"), 0] * x[3, 0] + \
        acc.sat_product_np(x[3, 0], p[fam.row("SA"), 0], p[fam.row("SB"), 0])
    assert f[3, 0] == pytest.approx((rec["VRMAX"] - vfe) / rec["TE"], rel=1e-12)
    assert kn.mode[0, 0] == 0.0 and kn.zc[1, 0] < 0.0
    # VE >= 0: pushed down hard it stops at 0 and EFD = 0
    x = x0.copy()
    x[3] = 0.0
    x[2] = rec["VAMIN"]
    u = kn.inputs({**sig, "DVREF": np.array([-5.0])})
    x = kn.update(x, u)
    f, y = kn.call(Y | F, x, u)
    assert kn.mode[1, 0] == -1.0 and f[3, 0] == 0.0 and y[0, 0] == 0.0
    # and released when VR exceeds VFE again
    u = kn.inputs({**sig, "DVREF": np.array([+5.0])})
    x[2] = rec["VAMAX"]
    x = kn.update(x, u)
    f, _ = kn.call(Y | F, x, u)
    assert kn.mode[1, 0] == 0.0 and f[3, 0] > 0.0


def test_exac1_vr_is_the_nonwindup_state():
    rec = records("EXAC1")[0]
    kn, x0, u0, sig = one("EXAC1", rec)
    fam = kn.fam
    assert kn.p[fam.row("C_VRMAX"), 0] == pytest.approx(1e30)   # no static VR clip
    x = x0.copy()
    x[2] = rec["VRMAX"]
    u = kn.inputs({**sig, "DVREF": np.array([1.0])})
    x = kn.update(settle_algebraic(kn, x, u), u)       # TR = TB = 0 in the record: algebraic
    f, _ = kn.call(Y | F, x, u)
    assert kn.mode[0, 0] == 1.0 and f[2, 0] == 0.0
    assert kn.zc[0, 0] > 0                              # held: raw derivative outward
    u = kn.inputs({**sig, "DVREF": np.array([-1.0])})
    x = kn.update(settle_algebraic(kn, x, u), u)
    f, _ = kn.call(Y | F, x, u)
    assert kn.mode[0, 0] == 0.0 and f[2, 0] < 0.0      # released


def test_exac2_lv_gate_takes_over_above_vlr():
    rec = records("EXAC2")[0]
    _, x0, _, _ = one("EXAC2", rec)
    rec = dict(rec, VLR=1.3 * x0[4, 0])                 # a field current limit 30 % above VFE0
    kn, x0, u0, sig = one("EXAC2", rec)
    fam = kn.fam
    kn.call(Y | F, x0, u0)
    assert kn.zc[3, 0] > 0                               # the VA branch leads at t = 0
    x = x0.copy()
    x[3] *= 1.6                                          # VE up: VFE beyond VLR
    x[2] = rec["VAMAX"]                                  # regulator pushing up
    x = kn.update(x, u0)
    f, _ = kn.call(Y | F, x, u0)
    assert kn.zc[3, 0] < 0                               # the limiter branch is the lower
    p = kn.p
    vfe = rec["KD"] * sig["IFD"][0] + rec["KE"] * x[3, 0] + \
        acc.sat_product_np(x[3, 0], p[fam.row("SA"), 0], p[fam.row("SB"), 0])
    vr = np.clip(rec["KB"] * rec["KL"] * (rec["VLR"] - vfe), rec["VRMIN"], rec["VRMAX"])
    assert f[3, 0] == pytest.approx((vr - vfe) / rec["TE"], rel=1e-12)
    assert f[3, 0] < 0                                   # the limiter pulls VE back
    assert kn.check_jacobian(x, u0) < 1e-6
    # an operating point where the limiter already acts has no equilibrium
    with pytest.raises(InitError, match="field current limiter"):
        one("EXAC2", dict(rec, VLR=0.9 * x0[4, 0]))


def test_esac6a_vr_limits_scale_with_vt():
    rec = dict(records("ESAC6A")[0], TC=0.0)            # VLL = xll
    kn, x0, u0, sig = one("ESAC6A", rec)
    x = x0.copy()
    x[2] = 50.0                                          # second lead-lag far above VT·VRMAX
    vals = []
    for vt in (1.0, 0.5):
        u = kn.inputs({**sig, "VT": np.array([vt])})
        x = kn.update(x, u)
        f, _ = kn.call(Y | F, x, u)
        vals.append(f[4, 0])
        assert kn.zc[2, 0] < 0
        assert kn.check_jacobian(x, u) < 1e-6
    # dVE/dt = (VT·VRMAX - VFE)/TE: halving VT lowers it by 0.5·VRMAX/TE
    assert vals[0] - vals[1] == pytest.approx(0.5 * rec["VRMAX"] / rec["TE"], rel=1e-10)


def test_esac6a_field_current_limiter_feedback():
    rec = dict(records("ESAC6A")[0], KH=2.0, VFELIM=2.0, VHMAX=3.0, TH=0.1, TJ=0.05)
    kn, x0, u0, sig = one("ESAC6A", rec)
    fam = kn.fam
    # VFE0 > VFELIM: VH = KH·(VFE - VFELIM) is active and part of VA0 = VFE0 + VH0
    p = kn.p
    vfe0 = rec["KD"] * sig["IFD"][0] + rec["KE"] * x0[4, 0] + \
        acc.sat_product_np(x0[4, 0], p[fam.row("SA"), 0], p[fam.row("SB"), 0])
    assert x0[3, 0] == pytest.approx(2.0 * (vfe0 - 2.0))
    assert x0[2, 0] == pytest.approx(vfe0 + min(3.0, 2.0 * (vfe0 - 2.0)))
    assert kn.check_equilibrium(x0, u0) < 1e-10
    assert kn.check_jacobian(x0, u0) < 1e-6


def test_esac6a_ve_floor():
    rec = dict(records("ESAC6A")[0], KC=0.1, TC=0.0)    # TC = 0: VLL = xll
    kn, x0, u0, sig = one("ESAC6A", rec)
    x = x0.copy()
    x[4] = 0.0
    x[2] = -50.0                                         # regulator far down: VR at VT·VRMIN
    u = kn.inputs({**sig, "DVREF": np.array([-5.0])})
    x = kn.update(settle_algebraic(kn, x, u), u)
    f, y = kn.call(Y | F, x, u)
    assert kn.mode[0, 0] == -1.0 and f[4, 0] == 0.0 and y[0, 0] == 0.0
    assert kn.check_jacobian(x, u) < 1e-6
    x[2] = 50.0                                          # regulator up again: released
    u = kn.inputs({**sig, "DVREF": np.array([5.0])})
    x = kn.update(settle_algebraic(kn, x, u), u)
    f, _ = kn.call(Y | F, x, u)
    assert kn.mode[0, 0] == 0.0 and f[4, 0] > 0.0


@pytest.mark.parametrize("model", MODELS)
def test_vs_and_dvref_enter_at_the_reference(model):
    """The stabilizer output VS and the engine's reference offset DVREF add to VREF at the
    same summing junction: identical partials, and a DVREF step equals a VREF change."""
    recs = records(model)
    kn, x0, recs, sig = init_ok(model, recs, signals(OPS[0], len(recs)))
    u = kn.inputs(sig)
    kn.call(Y | F | JAC, x0, u)
    i_vs, i_dv = kn.fam.inputs.index("VS"), kn.fam.inputs.index("DVREF")
    np.testing.assert_array_equal(kn.Ju[:, :, i_vs], kn.Ju[:, :, i_dv])
    assert np.any(kn.Ju[:, :, i_dv] != 0)
    f1, _ = kn.call(Y | F, x0, kn.inputs({**sig, "DVREF": sig["DVREF"] + 0.01}))
    kn.p[kn.fam.row("VREF")] += 0.01
    f2, _ = kn.call(Y | F, x0, u)
    np.testing.assert_allclose(f1, f2, rtol=1e-12, atol=1e-12)


def test_esst4b_nonwindup_pi_holds_and_releases():
    rec = dict(records("ESST4B")[0], TR=0.02, TA=0.01)  # no algebraic state, for solve_ivp
    kn, x0, u0, sig = one("ESST4B", rec)
    assert not kn.fam.algebraic(kn.p).any()

    def u_of_t(t):
        return kn.inputs({**sig, "DVREF": np.array([0.5 if t < 1.0 else -0.5])})

    T, X, Yv = simulate(kn, x0, u_of_t, 1.6, breaks=(1.0,))
    xr = X[:, 1]
    kpr = rec["KPR"]
    verr = kn.p[kn.fam.row("VREF"), 0] + np.where(T < 1.0, 0.5, -0.5) - X[:, 0]
    vr = np.clip(kpr * verr + xr, rec["VRMIN"], rec["VRMAX"])
    held = (T > 0.2) & (T < 1.0)
    assert np.all(np.abs(vr[held] - rec["VRMAX"]) < 1e-12)
    # non-windup: the integrator stops once the output sits at VRMAX
    assert np.ptp(xr[held]) < 1e-9
    assert xr[held][0] < x0[1, 0] + kpr * 0.5           # it had not run away
    after = T > 1.0 + 0.01
    assert np.all(vr[after] < rec["VRMAX"])             # released at once after the reversal


def test_esst4b_vbmax_caps_and_loop_solved():
    rec = dict(records("ESST4B")[0], KG=0.3, KIM=0.5, VBMAX=5.0)
    kn, x0, u0, sig = one("ESST4B", rec)
    f, y = kn.call(Y | F, x0, u0)
    assert kn.zc[2, 0] < 0                                # VE·FEX above VBMAX: capped
    assert kn.check_equilibrium(x0, u0) < 1e-10
    # EFD = VB·VM with VM = (KPM·VA + xm)/(1 + KPM·KG·VB): the algebraic loop is consistent
    vm = y[0, 0] / 5.0
    assert vm == pytest.approx(rec["KPM"] * (x0[2, 0] - rec["KG"] * y[0, 0]) + x0[3, 0], rel=1e-12)
    assert kn.check_jacobian(x0, u0) < 1e-6
    x = x0.copy()
    x[3] += 0.3
    x = kn.update(x, u0)
    assert kn.check_jacobian(x, u0) < 1e-6


def test_esst3a_inner_loop_limits_and_vg_cap():
    rec = records("ESST3A")[0]
    kn, x0, u0, sig = one("ESST3A", rec)
    x = x0.copy()
    x[3] = rec["VMMAX"]                                  # VM at 99: KG·EFD far above VGMAX
    x = kn.update(x, u0)
    f, y = kn.call(Y | F, x, u0)
    assert kn.zc[4, 0] < 0                               # KG·EFD above VGMAX: VG capped
    raw = (rec["KM"] * (x[2, 0] - rec["VGMAX"]) - x[3, 0]) / rec["TM"]
    assert raw < 0 and kn.mode[1, 0] == 0.0            # the capped feedback pulls VM off its limit
    assert f[3, 0] == pytest.approx(raw)
    assert kn.check_jacobian(x, u0) < 1e-6
    # VIMAX clips the regulator input
    u = kn.inputs({**sig, "DVREF": np.array([1.0])})
    f, _ = kn.call(Y | F, x0, u)
    assert kn.zc[0, 0] < 0
    assert f[1, 0] == pytest.approx((rec["VIMAX"] - x0[1, 0]) / rec["TB"])


def test_expic1_nonwindup_pi_and_efd_clip():
    rec = dict(records("EXPIC1")[0], TR=0.02, TA2=0.05, TA3=0.02, TA4=0.03, TE=0.4, KE=1.0, KF=0.05,
               TF1=0.5, TF2=0.1, EFDMAX=5.0)
    kn, x0, u0, sig = one("EXPIC1", rec, op=OPS[1])
    assert not kn.fam.algebraic(kn.p).any()
    assert kn.check_equilibrium(x0, u0) < 1e-10
    assert kn.check_jacobian(x0, u0) < 1e-6

    def u_of_t(t):
        return kn.inputs({**sig, "DVREF": np.array([0.4 if t < 1.0 else -0.4])})

    T, X, Yv = simulate(kn, x0, u_of_t, 1.5, breaks=(1.0,))
    held = (T > 0.4) & (T < 1.0)
    xa = X[:, 1]
    e = kn.p[kn.fam.row("VREF"), 0] + np.where(T < 1.0, 0.4, -0.4) - X[:, 0] \
        - rec["KF"] / rec["TF1"] * (X[:, 4] - X[:, 5])
    va = np.clip(rec["KA"] * rec["TA1"] * e + xa, rec["VR2"], rec["VR1"])
    assert np.all(np.abs(va[held] - rec["VR1"]) < 1e-9)   # PI output at VR1 ...
    assert np.ptp(xa[held]) < 1e-8                      # ... and its integrator stopped (non-windup)
    assert np.max(X[:, 6]) * rec["KE"] <= 5.0 + 1e-6     # E0 clipped at EFDMAX: KE·EFD stays below
    after = T > 1.05
    assert np.all(np.diff(xa[after]) <= 1e-12)         # the integrator runs down at once


# ------------------------------------------------------------------ zero time constants

ZERO_TC = {
    "ESAC1A": ("TR", "TB", "TA", "TF"),
    "EXAC1": ("TR", "TB", "TA", "TF"),
    "EXAC2": ("TR", "TB", "TA", "TF"),
    "ESAC6A": ("TR", "TA", "TB", "TH"),
    "ESST4B": ("TR", "TA"),
    "ESST3A": ("TR", "TB", "TA"),
    "EXPIC1": ("TR", "TA2", "TA4", "TF1", "TF2", "TE"),
}


@pytest.mark.parametrize("model", MODELS)
def test_zero_time_constants_are_algebraic(model):
    rec = dict(records(model)[0])
    for name in ZERO_TC[model]:
        rec[name] = 0.0
    if model in ("ESAC1A", "EXAC1", "EXAC2", "EXPIC1"):
        rec["KF"] = 0.0
    kn, x0, u0, sig = one(model, rec, op=OPS[1])
    alg = kn.fam.algebraic(kn.p)
    assert alg.shape == (len(kn.fam.states), 1) and alg.any()
    assert kn.check_equilibrium(x0, u0) < 1e-10
    assert kn.check_jacobian(x0, u0) < 1e-6
    kn.call(Y | F | JAC, x0, u0)
    for s in np.flatnonzero(alg[:, 0]):
        assert kn.Jx[0, s, s] == -1.0                   # residual input - state
    # the measurement is a pass-through: VC follows VT without delay
    u = kn.inputs({**sig, "VT": sig["VT"] + 0.01})
    f, _ = kn.call(Y | F, x0, u)
    assert f[0, 0] == pytest.approx(0.01)


def test_leadlag_with_tb_zero_is_bypassed():
    rec = dict(AC1A_REF, TB=0.0, TC=0.5)
    kn, x0, u0, sig = one("ESAC1A", rec)
    kn.call(Y | F | JAC, x0, u0)
    # xll = VIN (residual), and the VA lag sees KA·xll: ∂f_VA/∂xll = KA/TA
    assert kn.Jx[0, 2, 1] == pytest.approx(rec["KA"] / rec["TA"])
    assert kn.Jx[0, 1, 0] == -1.0


# ------------------------------------------------------------------ InitError and check()

@pytest.mark.parametrize("model,over,match", [
    ("ESAC1A", dict(VRMAX=1.5), "VRMIN, VRMAX"),
    ("ESAC1A", dict(VAMAX=1.5), "VAMIN, VAMAX"),
    ("EXAC1", dict(VRMAX=1.5), "VRMIN, VRMAX"),
    ("EXAC2", dict(VRMAX=1.5), "VRMIN, VRMAX"),
    ("ESAC6A", dict(VRMAX=1.5), "VT·VRMIN, VT·VRMAX"),
    ("ESST4B", dict(VMMAX=0.2), "VMMIN, VMMAX"),
    ("ESST3A", dict(VIMAX=0.01), "VIMIN, VIMAX"),
    ("EXPIC1", dict(VRMAX=0.2), "VRMIN, VRMAX"),
    ("EXPIC1", dict(EFDMAX=1.0), "EFDMIN, EFDMAX"),
])
def test_init_error_names_device_and_limit(model, over, match):
    recs = records(model)[:3]
    recs[1] = dict(recs[1], **over)
    kn = testing.Kernel(registry.family(model), recs)
    with pytest.raises(InitError) as e:
        kn.initialize(signals(OPS[0], 3))
    assert 1 in {pr[0] for pr in e.value.problems}
    msg = {pr[0]: pr[1] for pr in e.value.problems}[1]
    assert match in msg and model in msg and "EFD" in msg


@pytest.mark.parametrize("model", ["ESAC1A", "EXAC1", "EXAC2", "ESAC6A"])
def test_init_error_negative_efd(model):
    kn = testing.Kernel(registry.family(model), records(model)[:1])
    sig = signals(OPS[0], 1)
    sig["EFD"] = -sig["EFD"]
    with pytest.raises(InitError, match="EFD > 0"):
        kn.initialize(sig)


@pytest.mark.parametrize("model,over,param", [
    ("ESAC1A", dict(VAMIN=20.0), "VAMIN"),
    ("ESAC1A", dict(KF=0.1, TF=0.0), "TF"),
    ("ESAC1A", dict(SE_E1=0.5, SE_E2=0.1), "SE_E2"),
    ("EXAC1", dict(VRMIN=20.0), "VRMIN"),
    ("EXAC2", dict(VRMIN=50.0), "VRMIN"),
    ("ESAC6A", dict(VAMIN=20.0), "VAMIN"),
    ("ESST4B", dict(KPR=0.0, KIR=0.0), "KPR"),
    ("ESST4B", dict(VMMIN=5.0), "VMMIN"),
    ("ESST3A", dict(TM=0.0), "TM"),
    ("ESST3A", dict(VIMIN=1.0), "VIMIN"),
    ("EXPIC1", dict(VR2=5.0), "VR2"),
    ("EXPIC1", dict(KF=0.2, TF1=0.0, TF2=0.0), "TF1"),
])
def test_check_flags_inconsistent_parameters(model, over, param):
    fam = registry.family(model)
    rec = records(model)[0]
    assert fam.validate(rec) == []
    problems = fam.validate(dict(rec, **over))
    assert param in {name for name, _ in problems}, problems


# ------------------------------------------------------------------ parameter order

def _jac(kn, x, u):
    kn.call(Y | F | JAC, x, u)
    return kn.Jx[0].copy(), kn.Ju[0].copy(), kn.Yx[0].copy(), kn.Yu[0].copy()


def test_order_esac1a():
    rec = dict(TR=0.011, TB=0.12, TC=0.05, KA=210.0, TA=0.031, VAMAX=7.1, VAMIN=-6.9, TE=0.81, KF=0.021,
               TF=0.93, KC=0.17, KD=0.33, KE=1.05, E1=4.1, SE_E1=0.07, E2=5.5, SE_E2=0.51, VRMAX=6.2,
               VRMIN=-5.8)
    assert list(rec) == list(registry.family("ESAC1A").param_names)
    kn, x0, u, sig = one("ESAC1A", rec)
    Jx, Ju, Yx, Yu = _jac(kn, x0, u)
    r = rec["TC"] / rec["TB"]
    assert Jx[0, 0] == pytest.approx(-1 / rec["TR"])
    assert Jx[1, 1] == pytest.approx(-1 / rec["TB"] - r * 0)     # xll: (VIN - xll)/TB
    assert Jx[2, 2] == pytest.approx(-1 / rec["TA"])
    assert Jx[2, 1] == pytest.approx(rec["KA"] / rec["TA"] * (1 - r))
    assert Jx[2, 4] == pytest.approx(rec["KA"] / rec["TA"] * r * rec["KF"] / rec["TF"])
    assert Jx[4, 4] == pytest.approx(-1 / rec["TF"])
    assert Ju[3, 1] == pytest.approx(-rec["KD"] / rec["TE"])
    a, b = acc.two_point_saturation(rec["E1"], rec["SE_E1"], rec["E2"], rec["SE_E2"])
    ve = x0[3, 0]
    assert Jx[3, 3] == pytest.approx(-(rec["KE"] + (2 * b * (ve - a) if ve > a else 0)) / rec["TE"])
    i_n = rec["KC"] * sig["IFD"][0] / ve
    assert i_n < 0.433 and Yu[0, 1] == pytest.approx(-0.577 * rec["KC"])
    # the limits in their positions: VA held at 7.1 (VAMAX), VR clipped at 6.2 (VRMAX)
    x = x0.copy()
    x[2] = 7.1
    up = kn.inputs({**sig, "DVREF": np.array([1.0])})
    x = kn.update(x, up)
    f, _ = kn.call(Y | F, x, up)
    assert kn.mode[0, 0] == 1.0
    vfe = rec["KD"] * sig["IFD"][0] + rec["KE"] * ve + acc.sat_product_np(ve, a, b)
    assert f[3, 0] == pytest.approx((6.2 - vfe) / rec["TE"])


def test_order_exac1_and_exac2():
    rec1 = dict(TR=0.011, TB=0.12, TC=0.05, KA=210.0, TA=0.031, VRMAX=7.1, VRMIN=-6.9, TE=0.81, KF=0.021,
                TF=0.93, KC=0.17, KD=0.33, KE=1.05, E1=4.1, SE_E1=0.07, E2=5.5, SE_E2=0.51)
    assert list(rec1) == list(registry.family("EXAC1").param_names)
    kn, x0, u, sig = one("EXAC1", rec1)
    Jx, Ju, Yx, Yu = _jac(kn, x0, u)
    assert Jx[2, 2] == pytest.approx(-1 / 0.031) and Jx[0, 0] == pytest.approx(-1 / 0.011)
    assert Ju[3, 1] == pytest.approx(-0.33 / 0.81) and Yu[0, 1] == pytest.approx(-0.577 * 0.17)
    rec2 = dict(TR=0.011, TB=0.12, TC=0.05, KA=210.0, TA=0.031, VAMAX=40.0, VAMIN=-38.0, KB=1.7, VRMAX=30.0,
                VRMIN=-29.0, TE=0.81, KL=3.3, KH=0.25, KF=0.021, TF=0.93, KC=0.17, KD=0.33, KE=1.05, VLR=9.5,
                E1=4.1, SE_E1=0.07, E2=5.5, SE_E2=0.51)
    assert list(rec2) == list(registry.family("EXAC2").param_names)
    kn, x0, u, sig = one("EXAC2", rec2)
    Jx, Ju, Yx, Yu = _jac(kn, x0, u)
    ve = x0[3, 0]
    a, b = acc.two_point_saturation(4.1, 0.07, 5.5, 0.51)
    dvfe = 1.05 + (2 * b * (ve - a) if ve > a else 0.0)
    # dVE/dt = (KB·(VA - KH·VFE) - VFE)/TE
    assert Jx[3, 2] == pytest.approx(1.7 / 0.81)
    assert Jx[3, 3] == pytest.approx(-(1.7 * 0.25 + 1) * dvfe / 0.81)
    assert Ju[3, 1] == pytest.approx(-(1.7 * 0.25 + 1) * 0.33 / 0.81)
    vfe = 0.33 * sig["IFD"][0] + 1.05 * ve + acc.sat_product_np(ve, a, b)
    assert x0[2, 0] == pytest.approx(vfe / 1.7 + 0.25 * vfe)
    assert kn.zc[3, 0] == pytest.approx(3.3 * (9.5 - vfe) - vfe / 1.7, rel=1e-9)


def test_order_esac6a():
    rec = dict(TR=0.011, KA=210.0, TA=0.9, TK=0.3, TB=0.12, TC=0.05, VAMAX=17.0, VAMIN=-16.0, VRMAX=15.0,
               VRMIN=-14.0, TE=0.81, VFELIM=2.2, KH=1.3, VHMAX=4.5, TH=0.07, TJ=0.02, KC=0.17, KD=0.33,
               KE=1.05, E1=4.1, SE_E1=0.07, E2=5.5, SE_E2=0.51)
    assert list(rec) == list(registry.family("ESAC6A").param_names)
    kn, x0, u, sig = one("ESAC6A", rec)
    Jx, Ju, Yx, Yu = _jac(kn, x0, u)
    assert Jx[0, 0] == pytest.approx(-1 / 0.011)
    assert Jx[1, 1] == pytest.approx(-1 / 0.9) and Jx[1, 0] == pytest.approx(-210.0 / 0.9)
    # VA = xa + TK/TA·(KA·VERR - xa) feeds the TC/TB lead-lag: ∂f_xll/∂xa = (1 - TK/TA)/TB
    assert Jx[2, 1] == pytest.approx((1 - 0.3 / 0.9) / 0.12)
    assert Jx[3, 3] == pytest.approx(-1 / 0.07)
    a, b = acc.two_point_saturation(4.1, 0.07, 5.5, 0.51)
    ve = x0[4, 0]
    dvfe = 1.05 + (2 * b * (ve - a) if ve > a else 0.0)
    assert Jx[3, 4] == pytest.approx(1.3 * dvfe / 0.07)
    vfe = 0.33 * sig["IFD"][0] + 1.05 * ve + acc.sat_product_np(ve, a, b)
    vh = min(4.5, max(0.0, 1.3 * (vfe - 2.2)))
    assert x0[2, 0] == pytest.approx(vfe + vh)
    # VH enters VR with TJ/TH: ∂f_VE/∂xh = -(1 - TJ/TH)/TE while 0 < VH < VHMAX
    if 0 < vh < 4.5:
        assert Jx[4, 3] == pytest.approx(-(1 - 0.02 / 0.07) / 0.81)
    assert Yu[0, 1] == pytest.approx(-0.577 * 0.17)


def test_order_esst4b():
    rec = dict(TR=0.011, KPR=3.1, KIR=2.2, VRMAX=1.3, VRMIN=-1.2, TA=0.021, KPM=1.4, KIM=0.35, VMMAX=1.1,
               VMMIN=-0.9, KG=0.15, KP=6.3, KI=0.45, VBMAX=9.5, KC=0.09, XL=0.04, THETAP=7.0)
    assert list(rec) == list(registry.family("ESST4B").param_names)
    kn, x0, u, sig = one("ESST4B", rec)
    Jx, Ju, Yx, Yu = _jac(kn, x0, u)
    assert Jx[0, 0] == pytest.approx(-1 / 0.011)
    assert Jx[1, 0] == pytest.approx(-2.2)                        # dxr/dt = KIR·(VREF - VC)
    assert Ju[1, 7] == pytest.approx(2.2)
    assert Jx[2, 0] == pytest.approx(-3.1 / 0.021)                # VR = KPR·VERR + xr into TA
    assert Jx[2, 1] == pytest.approx(1 / 0.021) and Jx[2, 2] == pytest.approx(-1 / 0.021)
    # VE = |KP∠θP V + j(KI + KP∠θP XL) I|, THETAP in degrees
    v = sig["VTR"][0] + 1j * sig["VTI"][0]
    i = sig["ITR"][0] + 1j * sig["ITI"][0]
    kpc = 6.3 * np.exp(1j * np.deg2rad(7.0))
    ve = abs(kpc * v + 1j * (0.45 + kpc * 0.04) * i)
    vb = ve * acc.fex_np(0.09 * sig["IFD"][0] / ve)
    assert vb < 9.5
    vm = sig["EFD"][0] / vb
    assert x0[3, 0] == pytest.approx(vm) and x0[2, 0] == pytest.approx(0.15 * sig["EFD"][0])
    den = 1 + 1.4 * 0.15 * vb
    assert Yx[0, 2] == pytest.approx(vb * 1.4 / den) and Yx[0, 3] == pytest.approx(vb / den)
    assert Jx[3, 2] == pytest.approx(0.35 * (1 - 0.15 * vb * 1.4 / den))   # KIM·(VA - KG·EFD)
    # the limits: VR held at 1.3, VM clipped at 1.1
    up = kn.inputs({**sig, "DVREF": np.array([2.0])})
    kn.update(x0, up)
    _, y = kn.call(Y | F, x0, up)
    assert kn.mode[0, 0] == 1.0
    x = x0.copy()
    x[3] = 3.0
    _, y = kn.call(Y | F, x, u)
    assert y[0, 0] == pytest.approx(1.1 * vb)


def test_order_esst3a():
    rec = dict(TR=0.011, VIMAX=0.25, VIMIN=-0.22, KM=7.5, TC=1.1, TB=5.2, KA=19.0, TA=0.013, VRMAX=9.8,
               VRMIN=-9.1, KG=0.95, KP=3.5, KI=0.41, VBMAX=5.6, KC=0.012, XL=0.011, VGMAX=3.7, THETAP=3.2,
               TM=0.42, VMMAX=8.5, VMMIN=0.01)
    assert list(rec) == list(registry.family("ESST3A").param_names)
    kn, x0, u, sig = one("ESST3A", rec)
    Jx, Ju, Yx, Yu = _jac(kn, x0, u)
    r = 1.1 / 5.2
    assert Jx[0, 0] == pytest.approx(-1 / 0.011)
    assert Jx[1, 1] == pytest.approx(-1 / 5.2)
    assert Jx[2, 1] == pytest.approx(19.0 / 0.013 * (1 - r)) and Jx[2, 2] == pytest.approx(-1 / 0.013)
    assert Jx[2, 0] == pytest.approx(-19.0 / 0.013 * r)
    v = sig["VTR"][0] + 1j * sig["VTI"][0]
    i = sig["ITR"][0] + 1j * sig["ITI"][0]
    kpc = 3.5 * np.exp(1j * np.deg2rad(3.2))
    ve = abs(kpc * v + 1j * (0.41 + kpc * 0.011) * i)
    vb = ve * acc.fex_np(0.012 * sig["IFD"][0] / ve)
    assert Yx[0, 3] == pytest.approx(vb)
    efd = sig["EFD"][0]
    assert x0[2, 0] == pytest.approx(efd / vb / 7.5 + min(0.95 * efd, 3.7))
    assert Jx[3, 2] == pytest.approx(7.5 / 0.42)
    assert Jx[3, 3] == pytest.approx(-(1 + 7.5 * 0.95 * vb) / 0.42)   # VG = KG·EFD = KG·VM·VB


def test_order_expic1():
    rec = dict(TR=0.011, KA=3.1, TA1=0.9, VR1=1.3, VR2=-0.85, TA2=0.05, TA3=0.02, TA4=0.03, VRMAX=1.2,
               VRMIN=-0.8, KF=0.04, TF1=0.6, TF2=0.07, EFDMAX=7.2, EFDMIN=-0.5, KE=1.1, TE=0.45, E1=2.8,
               SE_E1=0.05, E2=3.8, SE_E2=0.25, KP=6.2, KI=0.3, KC=0.08)
    assert list(rec) == list(registry.family("EXPIC1").param_names)
    kn, x0, u, sig = one("EXPIC1", rec, op=OPS[1])
    Jx, Ju, Yx, Yu = _jac(kn, x0, u)
    assert Jx[0, 0] == pytest.approx(-1 / 0.011)
    assert Jx[1, 0] == pytest.approx(-3.1)                           # dxa/dt = KA·E
    r2 = 0.02 / 0.05
    assert Jx[2, 0] == pytest.approx(-3.1 * 0.9 / 0.05)              # VA = KA·TA1·E + xa into TA2
    assert Jx[3, 2] == pytest.approx((1 - r2) / 0.03)               # (1 + sTA3)/(1 + sTA2), then TA4
    assert Jx[4, 3] == pytest.approx(1 / 0.07) and Jx[5, 4] == pytest.approx(1 / 0.6)
    assert Jx[1, 4] == pytest.approx(-3.1 * 0.04 / 0.6)              # VF = KF/TF1·(w - z)
    a, b = acc.two_point_saturation(2.8, 0.05, 3.8, 0.25)
    efd = sig["EFD"][0]
    dsat = 2 * b * (efd - a) if efd > a else 0.0
    assert Jx[6, 6] == pytest.approx(-(1.1 + dsat) / 0.45)
    v = sig["VTR"][0] + 1j * sig["VTI"][0]
    i = sig["ITR"][0] + 1j * sig["ITI"][0]
    ve = abs(6.2 * v + 1j * 0.3 * i)
    vb = ve * acc.fex_np(0.08 * sig["IFD"][0] / ve)
    assert Jx[6, 3] == pytest.approx(vb / 0.45)
    assert x0[3, 0] == pytest.approx((1.1 * efd + acc.sat_product_np(efd, a, b)) / vb)


# ------------------------------------------------------------------ shared pieces

def test_saturation_through_both_points():
    e1, s1, e2, s2 = np.array([2.8, 4.18, 3.6225]), np.array([0.08, 0.0615, 0.0004]), \
        np.array([3.7, 5.5747, 4.83]), np.array([0.33, 0.5533, 0.0106])
    a, b = acc.two_point_saturation(e1, s1, e2, s2)
    np.testing.assert_allclose(acc.sat_product_np(e1, a, b), s1 * e1, rtol=1e-12)
    np.testing.assert_allclose(acc.sat_product_np(e2, a, b), s2 * e2, rtol=1e-12)
    a, b = acc.two_point_saturation(1.0, 0.0, 1.2, 0.0)
    assert a == 0 and b == 0
    a, b = acc.two_point_saturation(3.0, 0.0, 4.0, 0.2)             # curve starts at E1
    assert a == 3.0 and acc.sat_product_np(4.0, a, b) == pytest.approx(0.8)


def test_fex_and_its_inverse():
    i_n = np.linspace(-0.2, 1.2, 1401)
    fx = acc.fex_np(i_n)
    assert np.all(np.abs(np.diff(fx)) < 2e-3)                        # continuous (to the rounding of 0.577/1.732)
    assert fx[0] == 1.0 and fx[-1] == 0.0
    for kc in (0.0, 0.08, 0.3, 0.6):
        efd = np.array([0.5, 1.5, 2.5, 4.0])
        ifd = np.array([0.6, 1.6, 2.7, 4.1])
        ve = acc.invert_rectifier(efd, ifd, kc)
        np.testing.assert_allclose(acc.rectified_np(ve, ifd, kc), efd, rtol=1e-12)
