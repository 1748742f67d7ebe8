"""Exact gradients of the penalty w.r.t. the feedback gains (discrete adjoint), the default
gain selection for PSS/E cases, and the optimizer on exact gradients."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pfscreen import load_case
from pfscreen.case.feedback import GainSelection, default_feedback, monitored_bus
from pfscreen.engine.adjoint import matvec_t, newton_solve_t
from pfscreen.engine.events import Event
from pfscreen.engine.integrator import Options
from pfscreen.engine.kernels import build_and_factor, evaluate, newton_solve
from pfscreen.errors import InputError
from pfscreen.io.contingencies import load_contingencies
from pfscreen.models.base import JAC, UPDATE
from pfscreen.studies.gradients import penalty_gradient
from pfscreen.studies.optimization import OptimizeOptions, optimize
from pfscreen.studies.simulate import Fault, Simulator
from tests.psse_support import shared_case

TIGHT = Options(tol=1e-12)      # Newton converged to round-off: central differences see the discrete map
LAM11 = np.array([0.1, -0.2, 0.3, 0.05, -0.1, 0.2, 0.15])


def central(sim, lam, h=1e-5, **run):
    """Central differences of M, one gain at a time."""
    out = np.zeros(len(lam))
    for i in range(len(lam)):
        e = np.zeros(len(lam))
        e[i] = h
        mp = sim.run(gains=lam + e, keep=False, **run).metric.metric
        mm = sim.run(gains=lam - e, keep=False, **run).metric.metric
        out[i] = (mp - mm) / (2 * h)
    return out


def rel_err(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.fixture(scope="module")
def sim11():
    return Simulator(load_case("ieee11"), TIGHT)


def test_transposed_newton_solve(sim11):
    """newton_solve_t solves with the transpose of the matrix newton_solve solves with."""
    s = sim11.system
    s.reset()
    z = s.z0.copy()
    z[s.nx:] *= 0.97                  # off the equilibrium: every block non-trivial
    s.set_gains(LAM11)
    evaluate(z, np.zeros(s.N), UPDATE | JAC, s.FAM, s.UN, s.NET, s.MON, np.zeros(s.zc_n))
    assert build_and_factor(0.005, z, s.UN, s.NET, s.LU, s.EL)
    Ainv = np.empty((s.N, s.N))
    for j in range(s.N):
        e = np.zeros(s.N)
        e[j] = 1.0
        newton_solve(e, s.UN, s.LU, s.EL, s.nx)
        Ainv[:, j] = e
    rhs = np.random.default_rng(1).normal(size=s.N)
    mu = rhs.copy()
    newton_solve_t(mu, s.UN, s.LU, s.EL, s.nx)
    np.testing.assert_allclose(mu, Ainv.T @ rhs, rtol=1e-10, atol=1e-12)
    # the exact product with Aᵀ the refinement uses: A⁻ᵀ (Aᵀ v) = v (1e-10: round-off of
    # the solve; about 1e-14 achieved)
    y = np.empty(s.N)
    matvec_t(rhs, 0.005, z, s.UN, s.NET, y)
    newton_solve_t(y, s.UN, s.LU, s.EL, s.nx)
    np.testing.assert_allclose(y, rhs, rtol=1e-10, atol=1e-10)
    s.set_gains(np.zeros(len(LAM11)))
    s.reset()


# (bus, duration, located limit crossings). Bus 4 is smooth; bus 7 crosses four limits
# (G2's governor twice, its exciter's VR onto VRMAX and off it), bus 9 two (G3's exciter):
# the adjoint differentiates the step grid there (engine/adjoint.py), and the crossings
# do not change under the ±1e-5 perturbations, so central differences see the same
# discrete decisions. Tolerance 1e-5 relative (max-norm); achieved 7e-9 (bus 4), 8.9e-8
# (bus 7; 1.5e-8 with the controllers' states held to 1e-12 too, not 1e-10), 3.5e-9 (bus 9).
# Without the grid terms bus 7 was 7.5e-3 off.
@pytest.mark.parametrize("bus,duration,crossings", [(4, 0.10, 0), (7, 0.15, 4), (9, 0.24, 2)])
def test_adjoint_matches_central_differences_ieee11(sim11, bus, duration, crossings):
    f = Fault(bus=bus, duration=duration)
    g = penalty_gradient(sim11, f, gains=LAM11)
    assert g.status == "ok" and not g.capped
    assert g.stats["adjoint_steps"] > 0
    assert g.stats["located_steps"] == crossings and g.stats["unexplained_steps"] == 0
    fd = central(sim11, LAM11, fault=f)
    assert rel_err(g.d_metric, fd) <= 1e-5, (g.d_metric, fd)
    np.testing.assert_array_equal(g.d_penalty, g.d_metric)


def test_adjoint_through_a_unit_trip(sim11):
    """A fault cleared, then G4 tripped: its gain acts only before the trip."""
    ev = [Event(1.6, "trip", "G4")]
    f = Fault(bus=5, duration=0.1)
    g = penalty_gradient(sim11, f, events=ev, gains=LAM11)
    assert g.status == "ok"
    fd = central(sim11, LAM11, fault=f, events=ev)
    assert rel_err(g.d_metric, fd) <= 1e-5, (g.d_metric, fd)


def test_full_sweep_equals_sweep_from_the_first_event(sim11):
    """Before the fault the feedback is zero: stopping the sweep there changes nothing."""
    f = Fault(bus=6, duration=0.1)
    a = penalty_gradient(sim11, f, gains=LAM11)
    b = penalty_gradient(sim11, f, gains=LAM11, full=True)
    assert b.stats["adjoint_steps"] > a.stats["adjoint_steps"]
    np.testing.assert_allclose(a.d_metric, b.d_metric, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("bus, duration, events, held", [(7, 0.15, None, True),
                                                         (5, 0.1, [Event(1.6, "trip", "G4")], False)])
def test_recorded_modes_are_the_replayed_ones(sim11, bus, duration, events, held):
    """The forward run records the modes around every UPDATE (Trajectory.modes); they are
    what replay_modes re-decides from the recorded points, through located crossings and
    events, and the gradient is the same either way."""
    from pfscreen.engine.adjoint import gains_gradient, replay_modes
    sim11.set_gains(LAM11)
    f = Fault(bus=bus, duration=duration)
    tr = sim11.run(f, keep=False, events=events, states=True).trajectory
    s = sim11.system
    n, nx = len(tr.t), s.nx
    Z = np.empty((n, s.N))
    Z[:, :nx], Z[:, nx::2], Z[:, nx + 1::2] = tr.x, tr.V.real, tr.V.imag
    midx = s.mode_index()
    M, Mj, Prior = (np.zeros((n, len(midx))) for _ in range(3))
    s.reset()
    _, T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, _, _ = tr.topology
    replay_modes(Z, np.ascontiguousarray(tr.segment), T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0,
                 s.FAM, s.UN, s.NET, s.MON, midx, M, Mj, Prior)
    rM, rP, rMj = tr.modes
    assert (np.abs(M).sum() > 0) == held            # bus 7: a limiter is held for a while
    np.testing.assert_array_equal(rM, M)
    np.testing.assert_array_equal(rP, Prior)
    post = np.flatnonzero(np.diff(tr.segment) != 0) + 1
    np.testing.assert_array_equal(rMj[post], Mj[post])
    dw = np.zeros_like(tr.signals["OMEGA"])
    dw[-20:] = 1.0
    dv = np.zeros(tr.V.shape)
    g_rec, _ = gains_gradient(s, tr, dw, dv, opts=sim11.options)
    g_rep, _ = gains_gradient(s, replace(tr, modes=None), dw, dv, opts=sim11.options)
    np.testing.assert_array_equal(g_rec, g_rep)


def test_forward_records_why_each_step_is_short(sim11):
    """Trajectory.steps: every step's candidate size follows the integrator's rules, a
    located step ends where the recorded switching values put the crossing
    (h = a/(a - b) h_trial), every other step is its candidate halved 0 or more times,
    and the steps where UPDATE clipped a state are flagged: what the adjoint's step grid
    is built from (no re-solving, no guessing)."""
    from pfscreen.engine.integrator import GROWTH
    f = Fault(bus=7, duration=0.15)
    r = sim11.run(f, gains=LAM11, keep=False, states=True)
    tr, h_nom = r.trajectory, sim11.options.h
    H, t, sg = tr.steps, tr.t, tr.segment
    assert H.shape == (len(t), 6)
    located = 0
    for k in range(1, len(t)):
        if sg[k] != sg[k - 1]:
            np.testing.assert_array_equal(H[k], 0.0)         # the point after an event: no step
            continue
        hk, (hc, ht, q, a, b, moved) = t[k] - t[k - 1], H[k]
        assert hc <= h_nom * (1 + 1e-12)
        if k >= 2 and sg[k - 2] == sg[k] and t[k - 1] - t[k - 2] < h_nom / GROWTH:
            assert hc <= GROWTH * (t[k - 1] - t[k - 2]) * (1 + 1e-9)
        if q >= 0:
            located += 1
            assert a * b < 0 and ht <= hc * (1 + 1e-12)
            assert abs(a / (a - b) * ht - hk) <= 1e-9 * hk
        else:
            assert ht == 0.0
            r_ = hk / hc
            assert abs(r_ - 2.0 ** round(np.log2(r_))) <= 1e-9 * r_ and r_ <= 1 + 1e-9
    assert located == r.stats["located"] == 4
    # G2's exciter VR held at VRMAX: UPDATE puts it back onto the limit at some step ends
    assert set(np.unique(H[:, 5])) == {0.0, 1.0}


def test_deterministic(sim11):
    f = Fault(bus=8, duration=0.12)
    a = penalty_gradient(sim11, f, gains=LAM11)
    b = penalty_gradient(sim11, f, gains=LAM11)
    np.testing.assert_array_equal(a.d_penalty, b.d_penalty)
    assert a.penalty == b.penalty


def test_unstable_and_capped_have_zero_gradient(sim11):
    g = penalty_gradient(sim11, Fault(bus=7, duration=0.6), gains=np.zeros(7))
    assert g.status == "unstable" and g.capped and g.penalty == sim11.metric_options.m_bar
    assert not g.d_penalty.any()
    # stable but M above the cap: P = M̄, dP/dλ = 0, dM/dλ still computed
    capped = Simulator(load_case("ieee11"), TIGHT, replace(load_case("ieee11").metric, m_bar=1e-4))
    g = penalty_gradient(capped, Fault(bus=4, duration=0.1), gains=LAM11)
    assert g.status == "ok" and g.capped and g.penalty == 1e-4
    assert not g.d_penalty.any() and np.abs(g.d_metric).max() > 0


def test_adjoint_optimizer_reaches_zero_with_fewer_simulations():
    cs = load_contingencies("ieee11-faults")
    cs = replace(cs, items=tuple(c for c in cs if c.bus in (7, 8, 9)))
    case = load_case("ieee11").scaled(1.1)
    ra = optimize(case, cs, jobs=1, opts=OptimizeOptions(gradient="adjoint"))
    rf = optimize(case, cs, jobs=1, opts=OptimizeOptions(gradient="fd"))
    assert ra.converged and ra.p_sys == 0.0 and rf.converged and rf.p_sys == 0.0
    assert ra.adjoint_runs > 0 and rf.adjoint_runs == 0
    assert ra.simulations < rf.simulations
    assert ra.summary()["gradient"] == "adjoint"


def test_lbfgs_hessian_matches_bfgs_on_a_quadratic():
    from scipy.optimize import Bounds, minimize

    from pfscreen.studies.quasi_newton import LBFGS
    rng = np.random.default_rng(3)
    Q = rng.normal(size=(30, 30))
    Q = Q @ Q.T + 30 * np.eye(30)
    b = rng.normal(size=30)
    r = minimize(lambda x: 0.5 * x @ Q @ x - b @ x, np.zeros(30), jac=lambda x: Q @ x - b, method="trust-constr",
                 hess=LBFGS(), bounds=Bounds(-10 * np.ones(30), 10 * np.ones(30)), options={"gtol": 1e-9})
    np.testing.assert_allclose(r.x, np.linalg.solve(Q, b), atol=1e-5)


def test_gain_selection_parse():
    s = GainSelection.parse(["area=1,3", "kv>=230"])
    assert s.areas == {1, 3} and s.kv_min == 230 and s.admits("g", 1, 345) and not s.admits("g", 2, 345)
    assert not s.admits("g", 1, 115)
    s = GainSelection.parse("kv=100-200")
    assert (s.kv_min, s.kv_max) == (100.0, 200.0)
    assert GainSelection.parse("gen=a,b").generators == {"a", "b"}
    with pytest.raises(InputError):
        GainSelection.parse("zone=1")


def test_default_feedback_keeps_explicit_feedback():
    c = load_case("ieee11")
    d = default_feedback(c)
    assert d.gain_names() == c.gain_names()        # every ieee11 unit has feedback already


@pytest.fixture(scope="module")
def wecc():
    from pfscreen.io.psse import read_psse
    raw = shared_case("wecc240/240busWECC_2018_PSS_fixedshunt.raw")
    dyr = shared_case("wecc240/240busWECC_2018_PSS_mod.dyr")
    return read_psse(raw, dyr, unsupported="drop")[0]


def test_default_gain_selection_wecc240(wecc):
    c = default_feedback(wecc)
    with_gov = [g for g in wecc.generators if g.in_service and g.machine is not None and g.governor is not None]
    units = [g for g in c.generators if g.feedback]
    # the reader nets the renewables: all 103 in-service units are synchronous with a governor
    assert len(with_gov) == 103 and len(units) == 103 and len(c.gain_names()) == 463
    # every monitor sits at the unit's step-up HV bus, on an in-service line there
    br = {b.name: b for b in c.branches}
    for g in units:
        hv = monitored_bus(c, g)
        for m in g.feedback:
            assert m.bus == hv and br[m.branch].in_service and hv in (br[m.branch].from_bus, br[m.branch].to_bus)
    kv = {b.id: b.base_kv for b in c.buses}
    hi = default_feedback(wecc, GainSelection.parse("kv>=500"))
    assert 0 < len(hi.gain_names()) < 463
    assert all(kv[m.bus] >= 500 for g in hi.generators for m in g.feedback)


# wecc240 with all 463 default gains at random λ (σ = 0.05): a directional derivative
# (h = 3e-3 along a unit direction) and the two largest components (h = 1e-3). Tolerance
# 1e-5 relative. Bus 1002 through 0.02 pu crosses no limit (achieved 2e-8 directional,
# 3e-7 and 3e-8 components); bolted it crosses 8 (the non-windup SEXS field limits of
# 1032_G, 1032_C, 1034_G, 1034_C, each hit and left: 1.7e-7, 2.7e-7, 2.7e-8); bus 4010
# bolted for 0.1 s crosses 9 (SEXS field limits of 4039_G/H and 4035_G/C/H, HYGOV[4039_H]'s
# gate-velocity clip out and back: 1.4e-7, 3.4e-7, 1.2e-7; 8e-4 before the modes were
# replayed in the forward order, engine/adjoint.replay_modes).
@pytest.mark.parametrize("bus,duration,x,crossings", [(1002, 0.05, 0.02, 0), (1002, 0.05, None, 8),
                                                      (4010, 0.10, None, 9)])
def test_adjoint_matches_central_differences_wecc240(wecc, bus, duration, x, crossings):
    c = default_feedback(wecc)
    sim = Simulator(c, TIGHT)
    n = len(sim.gain_names)
    rng = np.random.default_rng(0)
    lam = rng.normal(0, 0.05, n)
    f = Fault(bus=bus, duration=duration, x=x)
    g = penalty_gradient(sim, f, gains=lam)
    assert g.status == "ok" and sim.run(f, gains=lam, keep=False).stats["located"] == crossings
    assert g.stats["located_steps"] == crossings and g.stats["unexplained_steps"] == 0
    d = rng.normal(0, 1, n) / np.sqrt(n)
    h = 3e-3
    fd = (sim.run(f, gains=lam + h * d, keep=False).metric.metric
          - sim.run(f, gains=lam - h * d, keep=False).metric.metric) / (2 * h)
    assert abs(fd - g.d_metric @ d) <= 1e-5 * abs(fd)
    for i in np.argsort(-np.abs(g.d_metric))[:2]:
        e = np.zeros(n)
        e[i] = 1e-3
        fd = (sim.run(f, gains=lam + e, keep=False).metric.metric
              - sim.run(f, gains=lam - e, keep=False).metric.metric) / 2e-3
        assert abs(fd - g.d_metric[i]) <= 1e-5 * abs(fd)


# An N-1 line contingency of wecc240 (a bolted fault at 6103 cleared after 5 cycles by
# opening 6103-6501_2), λ = 0: 15 located crossings, the gate-velocity clips of the HYGOVs
# at 6533_H and 6132_H and the SEXS field limits at 6132 (some located twice in a row: the
# first location lands short of a curved crossing). Rebuilding the step grid by
# re-solving the trial steps left 3 of the 15 unexplained; the grid is now read from the
# forward run's record (Trajectory.steps). Tolerance 1e-5 relative on the two largest
# components (h = 1e-3); achieved 3.2e-7 and 1.8e-7.
def test_adjoint_on_a_wecc240_line_contingency(wecc):
    from pfscreen.io.contingencies import parse_contingencies
    from pfscreen.io.yamlio import read_yaml
    from pfscreen.studies.criteria import Criteria
    from pfscreen.studies.nminus1 import generate, to_yaml
    case = default_feedback(wecc).with_init_limits("extend")
    n1 = parse_contingencies(read_yaml("n1.yaml", to_yaml(generate(case, "lines", kv_min=231.0), Criteria())))
    ev = next(c for c in n1.items if c.name == "6103-6501_2@6103").sequence(case)
    sim = Simulator(case, TIGHT)
    n = len(sim.gain_names)
    lam = np.zeros(n)
    g = penalty_gradient(sim, events=ev, gains=lam)
    assert g.status == "ok"
    assert g.stats["located_steps"] == 15 and g.stats["unexplained_steps"] == 0
    for i in np.argsort(-np.abs(g.d_metric))[:2]:
        e = np.zeros(n)
        e[i] = 1e-3
        rp, rm = sim.run(events=ev, gains=lam + e, keep=False), sim.run(events=ev, gains=lam - e, keep=False)
        assert rp.stats["located"] == rm.stats["located"] == 15
        fd = (rp.metric.metric - rm.metric.metric) / 2e-3
        assert abs(fd - g.d_metric[i]) <= 1e-5 * abs(fd)


def test_gains_for_with_case_options():
    """--gains-for on a RAW/DYR case read with the case options (cli.common.prepare_case)."""
    from pfscreen.cli.common import prepare_case
    from pfscreen.io.cases import CaseOptions
    raw = shared_case("wecc240/240busWECC_2018_PSS_fixedshunt.raw")
    dyr = shared_case("wecc240/240busWECC_2018_PSS_mod.dyr")
    opts = CaseOptions(dyr=(str(dyr),), unsupported="drop")
    plain, _ = prepare_case(str(raw), None, None, opts)
    assert plain.gain_names() == []                    # PSS/E files carry no feedback
    case, _ = prepare_case(str(raw), None, 1.01, opts, ["kv>=500"])
    kv = {b.id: b.base_kv for b in case.buses}
    names = case.gain_names()
    assert 0 < len(names) < 463 and case.scale == 1.01
    assert all(kv[m.bus] >= 500 for g in case.generators for m in g.feedback)
    with pytest.raises(InputError):
        prepare_case(str(raw), None, None, opts, ["zone=2"])


def test_optimize_event_lists_as_bus_faults():
    """optimize on event lists (N-1 lists): the bus faults 7-9 of 0.24 s written as event
    lists give the same events, so the same runs, continuation and gains, bit for bit."""
    cs = load_contingencies("ieee11-faults")
    bus = replace(cs, items=tuple(c for c in cs if c.bus in (7, 8, 9)))
    case = load_case("ieee11").scaled(1.1)
    from pfscreen.io.contingencies import parse_contingencies
    from pfscreen.io.yamlio import read_yaml
    text = "contingencies:\n" + "".join(
        f"  - {{name: ev{c.bus}, threshold: {c.threshold!r}, events: [{{t: {case.fault_time!r}, fault: {c.bus}}}, "
        f"{{t: {case.fault_time + c.duration!r}, clear_fault: true}}]}}\n" for c in bus)
    ev = parse_contingencies(read_yaml("ev.yaml", text))
    assert [c.sequence(case) for c in ev] == [c.sequence(case) for c in bus]
    rb = optimize(case, bus, jobs=1)
    re_ = optimize(case, ev, jobs=1)
    assert rb.converged and re_.converged and re_.p_sys == 0.0
    assert re_.gains == rb.gains and re_.simulations == rb.simulations and re_.adjoint_runs == rb.adjoint_runs
