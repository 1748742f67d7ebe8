"""The engine's Newton matrix and local Jacobians against finite differences of its
own residual.

The engine never forms the full Newton matrix (units are eliminated, the network is
block-factorized), so it is checked as an operator: for random directions, the Newton
solve must invert the matrix whose action is the finite-difference directional
derivative of the step residual R (x - x_n - c (f + f_n) on differential rows, f on
algebraic rows, g on network rows), with c = h/2 (a trapezoidal step) and c = 0 (the
algebraic jump after an event). Points: the initial equilibrium, a random perturbation
of it, points during and after a fault (limiters held, loads below their low-voltage
thresholds), and on the constructed case a point with every kind of limit forced on.
Every shipped YAML case, three PSS/E cases and the constructed ``mixed`` case.
"""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen import load_case
from pfscreen.engine.events import Event
from pfscreen.engine.kernels import build_and_factor, evaluate
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from pfscreen.models.base import JAC, SIG
from tests.engine import cases
from tests.engine.support import (F_of, directional, fault_bus, held_modes, local_jacobian_errors, operator_errors,
                                  prepare, psse_case, set_topology, shipped_cases, solve, step_residual, z_at)

H = 0.01
TOL_A = 1e-6        # |J_fd solve(v) - v| / |v|
TOL_B = 1e-8        # |solve(J_fd v) - v| / |v|
TOL_LOCAL = 1e-7    # entries of jloc and of the current gradients, relative to max(1, |entry|)

CASES = {name: (lambda n=name: load_case(n)) for name in shipped_cases()}
CASES.update({
    "ieee14": lambda: psse_case("ieee14/ieee14.raw", "ieee14/ieee14.dyr"),
    "kundur": lambda: psse_case("kundur/kundur.raw", "kundur/kundur_full.dyr"),
    "kundur_gencls": lambda: psse_case("kundur/kundur.raw", "kundur/kundur_gencls.dyr"),
    "wecc240": lambda: psse_case("wecc240/240busWECC_2018_PSS_fixedshunt.raw", "wecc240/240busWECC_2018_PSS_mod.dyr"),
    "mixed": cases.mixed,
})

_systems: dict = {}


def system_of(name) -> System:
    if name not in _systems:
        _systems[name] = System(CASES[name]())
    return _systems[name]


def points(name):
    """(label, z, events in force) at which to check the matrix."""
    s = system_of(name)
    s.reset()
    out = [("equilibrium", s.z0.copy(), [])]
    rng = np.random.default_rng(7)
    out.append(("perturbed", s.z0 + 0.02 * rng.standard_normal(s.N) * np.maximum(1.0, np.abs(s.z0)), []))
    bus = fault_bus(s.case)
    evs = [Event(0.05, "fault", bus, x=0.02), Event(0.2, "clear_fault", bus)]
    tr = integrate(s, evs, 0.35, states=True)
    assert tr.status == "ok", tr.message
    for tq, label in ((0.12, "fault on"), (0.3, "cleared")):
        k = int(np.searchsorted(tr.t, tq))
        out.append((label, z_at(s, tr, k), [e for e in evs if e.t <= tr.t[k]]))
    return out


@pytest.mark.parametrize("name", list(CASES))
def test_newton_solve_inverts_the_step_residual_derivative(name):
    s = system_of(name)
    for label, z, evs in points(name):
        set_topology(s, evs, 1e9)
        z = prepare(s, z)
        for cc in (H / 2, 0.0):
            ea, eb = operator_errors(s, z, cc)
            assert ea < TOL_A and eb < TOL_B, f"{name} {label} c={cc}: errors {ea:.2e} {eb:.2e}"
    s.reset()


@pytest.mark.parametrize("name", list(CASES))
def test_local_jacobians(name):
    s = system_of(name)
    for label, z, evs in points(name):
        set_topology(s, evs, 1e9)
        z = prepare(s, z)
        err = local_jacobian_errors(s, z)
        assert err["jloc"] < TOL_LOCAL and err["current"] < TOL_LOCAL, f"{name} {label}: {err}"
        assert err["nonlocal"] == 0.0, f"{name} {label}: a unit depends on a variable outside its local set {err}"
    s.reset()


def _forced_limits(s):
    """A point of ``mixed`` during a fault at bus 5 with every limit kind engaged: the
    DC1 amplifier and the SEXS output beyond their ceilings (non-windup, held by the
    update), TGOV1's valve at VMAX, both tg2 outputs clipped at pmax (windup: speeds
    low), loads at buses 4, 5 and 7 below their low-voltage thresholds."""
    evs = [Event(0.05, "fault", "5", x=0.02)]
    tr = integrate(s, evs, 0.15, states=True)
    z = z_at(s, tr, len(tr.t) - 1)
    _, om = s.states("omega")
    z[om] = 0.97
    for state, role, par in (("vr", "exciter", "vrmax"), ("efd", "exciter", "EMAX"), ("valve", "governor", "VMAX")):
        units, pos = s.states(state)
        lu, lim = s.params(role, par)
        assert len(lu) == 1
        z[pos[units == lu[0]]] = lim + 0.1
    set_topology(s, evs, 1e9)
    return prepare(s, z), evs


def test_limits_held_and_low_voltage_rule_on_mixed():
    s = system_of("mixed")
    z, _ = _forced_limits(s)
    assert held_modes(s) >= 3                      # DC1 vr, SEXS efd, TGOV1 valve
    F_of(s, z)
    u_pm, pmax = s.params("governor", "pmax")
    assert np.allclose(s.sig[SIG["PM"], u_pm], pmax)          # tg2 clipped (windup)
    vm = np.hypot(z[s.nx::2], z[s.nx + 1::2])
    assert (vm[s.zc_pbus] < s.vlow[0]).sum() >= 2 and (vm[s.zc_ibus] < s.vlow[1]).sum() >= 1
    for cc in (H / 2, 0.0):
        ea, eb = operator_errors(s, z, cc, n_dir=4)
        assert ea < TOL_A and eb < TOL_B, (cc, ea, eb)
    err = local_jacobian_errors(s, z)
    assert err["jloc"] < TOL_LOCAL and err["current"] < TOL_LOCAL and err["nonlocal"] == 0.0, err
    s.reset()


def test_with_tripped_unit_and_opened_monitored_branch():
    """After a unit trip (G2b shares bus 2 with G2a) and the opening of a monitored
    branch, at a point away from equilibrium."""
    s = system_of("mixed")
    evs = [Event(0.0, "trip", "G2b"), Event(0.0, "open", "L56")]
    set_topology(s, evs, 1e9)
    rng = np.random.default_rng(3)
    z = prepare(s, s.z0 + 0.02 * rng.standard_normal(s.N) * np.maximum(1.0, np.abs(s.z0)))
    for cc in (H / 2, 0.0):
        ea, eb = operator_errors(s, z, cc)
        assert ea < TOL_A and eb < TOL_B, (cc, ea, eb)
    err = local_jacobian_errors(s, z)
    assert err["jloc"] < TOL_LOCAL and err["current"] < TOL_LOCAL and err["nonlocal"] == 0.0, err
    s.reset()


def test_the_checks_can_fail():
    """A wrong derivative is caught: the matrix built with the constant-power load
    data off by 1e-3, and a unit's local Jacobian with one entry off by 1e-3."""
    s = system_of("mixed")
    s.reset()
    rng = np.random.default_rng(5)
    z = prepare(s, s.z0 + 0.02 * rng.standard_normal(s.N) * np.maximum(1.0, np.abs(s.z0)))
    zn = z.copy()
    fn = F_of(s, zn)[:s.nx]
    R = lambda p: step_residual(s, p, zn, fn, H / 2)

    def worst_b():
        v = rng.standard_normal(s.N) * np.maximum(1.0, np.abs(z))
        return min(np.max(np.abs(solve(s, w) - v)) for w in directional(R, z, v, np.maximum(1.0, np.abs(z)))) \
            / np.max(np.abs(v))

    F = np.empty(s.N)
    zc = np.empty(s.zc_n)
    # 1. load derivative
    evaluate(z.copy(), F, JAC, s.FAM, s.UN, s.NET, s.MON, zc)
    s.ld_sp[:] *= 1.001
    build_and_factor(H / 2, z, s.UN, s.NET, s.LU, s.EL)
    s.ld_sp[:] /= 1.001
    assert worst_b() > 100 * TOL_B
    # 2. one local-Jacobian entry (∂ dω/dt / ∂δ of unit 0)
    evaluate(z.copy(), F, JAC, s.FAM, s.UN, s.NET, s.MON, zc)
    s.jloc[0, 1, 0] *= 1.001
    build_and_factor(H / 2, z, s.UN, s.NET, s.LU, s.EL)
    assert worst_b() > 100 * TOL_B
    s.reset()


def test_the_local_check_can_fail():
    """A spurious local-Jacobian entry of 1e-3 and a current gradient off by 1e-3."""
    s = system_of("mixed")
    s.reset()
    z = prepare(s, s.z0.copy())

    def jl(jloc, gsig):
        jloc[1, 2, 4] += 1e-3               # G2a: a spurious ∂(de'q/dt)/∂(TGOV1 valve)

    def cur(jloc, gsig):
        gsig[SIG["ITI"], 2, 0] *= 1.001

    assert local_jacobian_errors(s, z, jl)["jloc"] > 1e-4
    assert local_jacobian_errors(s, z, cur)["current"] > 1e-4


@pytest.mark.parametrize("name", ["ieee11", "mixed"])
def test_masked_composition_leaves_nothing_stale(name):
    """evaluate(JAC) clears each local row only where its nonzero mask says: after an
    evaluation at another point, in other modes and with the adjoint's DPREF column, the
    local Jacobians and signal gradients must equal a fresh system's, bit for bit."""
    from pfscreen.engine.adjoint import _unit_buffers
    from pfscreen.engine.kernels import DPCOL
    case = cases.mixed() if name == "mixed" else load_case(name)
    used, fresh = System(case), System(case)
    rng = np.random.default_rng(3)
    lam = rng.normal(0.0, 0.5, len(used.m_lam))
    for s in (used, fresh):
        s.set_gains(lam)
    za = used.z0 * (1.0 + 0.05 * rng.standard_normal(used.N))
    zb = used.z0 * (1.0 + 0.01 * rng.standard_normal(used.N))
    zc = np.empty(max(1, used.zc_n))
    bufs = {id(used): _unit_buffers(used), id(fresh): _unit_buffers(fresh)}

    def jac(s, z, UN, flags):
        evaluate(prepare(s, z), np.empty(s.N), flags, s.FAM, UN, s.NET, s.MON, zc)

    for UN_of in (lambda s: s.UN, lambda s: bufs[id(s)]):
        wide = UN_of(used) is not used.UN
        jac(used, za, UN_of(used), JAC | (DPCOL if wide else 0))
        used.reset()
        jac(used, zb, UN_of(used), JAC)
        fresh.reset()
        jac(fresh, zb, UN_of(fresh), JAC)
        for k in (9, 10):                       # gsig, jloc
            assert np.array_equal(UN_of(used)[k], UN_of(fresh)[k]), (name, wide, k)
