"""Post-event equilibria against a power flow of the post-event network
(``equilibrium.py``): a line trip (of a monitored branch of the paper's feedback), a
generator trip (of one of two units on one bus), both at once, and a fault never
cleared (an impedance fault the grid survives). The ``droop`` case: classical machines
with damping, tg2 and TGOV1 droop governors, ZIP loads kept as such, nonzero feedback
gains, taps, phase shifters, a series capacitor, branch-end shunts.

What the power flow holds fixed: each internal e' (constant for a classical machine),
the loads' ZIP parts, and each unit's air-gap power as its droop law gives it at the
island's speed ω_s, which is the one extra unknown (solved for, not taken from the
simulation). 40 s of simulation leave the slowest mode at about 1e-9 of its start; the
Newton tolerance is 1e-10 (with the default 1e-8 on the update, each step's residual
error is integrated by the slow frequency mode to about 1e-7).
"""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen.engine.events import Event
from pfscreen.engine.integrator import Options
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from tests.engine import cases
from tests.engine.equilibrium import droop_equilibrium
from tests.engine.support import set_topology

T_END = 40.0
TOL_OMEGA = 1e-8      # pu
TOL_V = 1e-8          # pu
TOL_ANGLE = 1e-7      # rad, angle differences to a reference bus


@pytest.fixture(scope="module")
def droop():
    return System(cases.droop())


def compare(system, events, ref_bus=3):
    tr = integrate(system, events, T_END, Options(tol=1e-10))
    assert tr.status == "ok", tr.message
    set_topology(system, events, T_END)
    eq = droop_equilibrium(system)
    live = system.topo.unit_alive
    om = tr.signals["OMEGA"][-1]
    V = tr.V[-1]
    err = {"omega": float(np.max(np.abs(om[live] - eq.omega[live]))),
           "V": float(np.max(np.abs(np.abs(V) - np.abs(eq.V)))),
           "angle": float(np.max(np.abs(np.angle(V * np.conj(V[ref_bus])) - np.angle(eq.V * np.conj(eq.V[ref_bus])))))}
    system.reset()
    return tr, eq, err


def test_line_trip_of_a_monitored_branch(droop):
    # L56 is monitored by G2a (gain 0.4): opened, it contributes its flow (zero), the
    # deviation taken against the pre-event flow
    tr, eq, err = compare(droop, [Event(0.5, "open", "L56")])
    assert err["omega"] < TOL_OMEGA and err["V"] < TOL_V and err["angle"] < TOL_ANGLE, err
    assert abs(eq.omega[0] - 1.0) > 1e-4          # the feedback moves the frequency visibly
    # the alternative reading (an opened branch keeps its pre-event flow: no deviation)
    # gives another equilibrium, far beyond the tolerance: the test tells them apart
    k = int(np.flatnonzero(droop.m_branch == droop.case.branch_index()["L56"])[0])
    lam = droop.m_lam.copy()
    droop.m_lam[k] = 0.0
    set_topology(droop, [Event(0.5, "open", "L56")], T_END)
    alt = droop_equilibrium(droop)
    droop.m_lam[:] = lam
    droop.reset()
    assert np.max(np.abs(alt.omega - eq.omega)) > 1e3 * TOL_OMEGA


def test_generator_trip_at_a_bus_with_another_unit(droop):
    g = droop.unit_names.index("G2b")
    assert droop.unit_bus[g] == droop.unit_bus[droop.unit_names.index("G2a")]
    tr, eq, err = compare(droop, [Event(0.5, "trip", "G2b")])
    assert err["omega"] < TOL_OMEGA and err["V"] < TOL_V and err["angle"] < TOL_ANGLE, err
    assert eq.omega[0] < 1.0 - 1e-3                # 50 MW lost: the frequency settles low
    # the tripped unit is reported as such and its states stop
    k = np.flatnonzero(tr.t >= 0.5)
    assert tr.alive[0, g] and not tr.alive[k[1:], g].any()
    assert np.all(tr.delta[k[1:], g] == tr.delta[k[1], g])


def test_line_and_generator_trip_together(droop):
    tr, eq, err = compare(droop, [Event(0.5, "open", "L45"), Event(0.5, "trip", "G3")])
    assert err["omega"] < TOL_OMEGA and err["V"] < TOL_V and err["angle"] < TOL_ANGLE, err


def test_fault_never_cleared_settles_to_the_faulted_equilibrium(droop):
    """An impedance fault at bus 9 left on: the run goes on to a new equilibrium, the
    power flow with the fault as a shunt."""
    tr, eq, err = compare(droop, [Event(0.5, "fault", "9", r=0.3, x=0.3)])
    assert err["omega"] < TOL_OMEGA and err["V"] < TOL_V and err["angle"] < TOL_ANGLE, err
    assert abs(tr.V[-1][8]) < 0.9 * abs(tr.V[0][8])
    assert tr.islands[0]["t"] == 0.5 and len(tr.islands) == 1


def test_governor_output_within_limits_at_the_end(droop):
    """The equilibrium formula assumes no governor sits at a limit: check it."""
    tr = integrate(droop, [Event(0.5, "trip", "G2b")], 2.0)
    u, pmax = droop.params("governor", "pmax")
    assert np.all(tr.signals["PM"][:, u] < pmax - 0.1)
    droop.reset()
