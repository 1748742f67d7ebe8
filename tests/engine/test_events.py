"""Event handling: events at one instant applied together (one algebraic jump), an
event at t = 0, a fault never cleared, a unit tripped at a bus with another unit (the
algebraic jump after clearing a fault next to ZIP loads: ``test_jump.py``)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from pfscreen import load_case
from pfscreen.engine.events import Event
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from pfscreen.models.base import SIG
from tests.engine import cases
from tests.engine.support import F_of, set_topology, unclipped_states, z_at


@pytest.fixture(scope="module")
def mixed():
    return System(cases.mixed())


def _post_jump_check(s, tr, k, events):
    """Record k is a post-event point: the network (and algebraic states) solve the
    post-event equations, and the differential states are those of the pre-event record
    (but for limited ones: a state held at a limit that moved with the jump is put on it)."""
    set_topology(s, events, tr.t[k])
    z = z_at(s, tr, k)
    F = F_of(s, z)
    alg = np.r_[s.x_alg, np.ones(2 * s.nb, bool)]
    res = float(np.max(np.abs(F[alg])))
    keep = unclipped_states(s)
    same = keep.sum() > 0 and np.array_equal(tr.x[k - 1][keep], tr.x[k][keep])
    s.reset()
    return res, same


def test_events_at_one_instant_are_applied_together(mixed):
    s = mixed
    evs = [Event(0.5, "fault", "5", x=0.05), Event(0.5, "open", "L47"), Event(0.5, "trip", "G2b"),
           Event(0.7, "clear_fault", "5")]
    tr = integrate(s, evs, 1.5, states=True)
    assert tr.status == "ok", tr.message
    k = np.flatnonzero(tr.t == 0.5)
    assert len(k) == 2                                  # the pre- and the post-event point, nothing between
    assert [i["t"] for i in tr.islands] == [0.5, 0.7]
    res, same = _post_jump_check(s, tr, k[1], evs[:3])
    assert res < 1e-6 and same
    # any order of the list gives the same run, to the bit
    tr2 = integrate(s, [evs[2], evs[3], evs[1], evs[0]], 1.5, states=True)
    assert np.array_equal(tr.t, tr2.t) and np.array_equal(tr.x, tr2.x) and np.array_equal(tr.V, tr2.V)
    # and so do events given 1e-13 s apart (one instant within the grouping tolerance)
    tr3 = integrate(s, [evs[0], Event(0.5 + 1e-13, "open", "L47"), evs[2], evs[3]], 1.5, states=True)
    assert len(np.flatnonzero(np.abs(tr3.t - 0.5) < 1e-12)) == 2
    assert np.max(np.abs(tr3.x - tr.x)) < 1e-9


def test_event_at_t0(mixed):
    """A fault at t = 0 gives the run of the same fault at t = 0.5, shifted by 0.5 s
    (the undisturbed part is flat)."""
    s = mixed
    a = integrate(s, [Event(0.0, "fault", "7", x=0.05), Event(0.1, "clear_fault", "7")], 1.0, states=True)
    b = integrate(s, [Event(0.5, "fault", "7", x=0.05), Event(0.6, "clear_fault", "7")], 1.5, states=True)
    assert a.status == b.status == "ok"
    assert np.count_nonzero(a.t == 0.0) == 2 and a.islands[0]["t"] == 0.0
    assert abs(a.V[1, 6]) < 0.8 * abs(a.V[0, 6])        # the second record at t = 0 is faulted
    res, same = _post_jump_check(s, a, 1, [Event(0.0, "fault", "7", x=0.05)])
    assert res < 1e-6 and same
    kb = np.flatnonzero(b.t >= 0.5 - 1e-12)
    assert len(kb) == len(a.t)
    assert np.max(np.abs(b.t[kb] - 0.5 - a.t)) < 1e-9
    assert np.max(np.abs(b.x[kb] - a.x)) < 1e-8
    assert np.max(np.abs(b.V[kb] - a.V)) < 1e-8


def test_fault_never_cleared_loses_synchronism_cleanly():
    s = System(load_case("smib"))
    tr = integrate(s, [Event(0.1, "fault", "2")], 10.0)
    assert tr.status == "unstable"
    assert tr.t_unstable is not None and 0.1 < tr.t_unstable < 2.0
    assert tr.t[-1] == tr.t_unstable
    assert all(np.isfinite(a).all() for a in (tr.V, tr.delta, *tr.signals.values()))


def test_fault_never_cleared_the_grid_survives(mixed):
    tr = integrate(mixed, [Event(0.2, "fault", "9", r=0.2, x=0.3)], 10.0)
    assert tr.status == "ok" and tr.t[-1] == 10.0
    assert np.max(np.abs(tr.signals["OMEGA"][-200:] - tr.signals["OMEGA"][-1])) < 1e-3
    assert abs(tr.V[-1, 8]) < 0.95 * abs(tr.V[0, 8])


def test_trip_of_one_of_two_units_on_a_bus(mixed):
    s = mixed
    g2a, g2b = s.unit_names.index("G2a"), s.unit_names.index("G2b")
    assert s.unit_bus[g2a] == s.unit_bus[g2b]
    evs = [Event(0.5, "trip", "G2b")]
    tr = integrate(s, evs, 3.0, states=True)
    assert tr.status == "ok", tr.message
    after = tr.t >= 0.5
    k = np.flatnonzero(after)[1]                       # the post-event record
    assert tr.alive[:k, g2b].all() and not tr.alive[k:, g2b].any() and tr.alive[:, g2a].all()
    # the tripped unit's states stop; the other unit at the bus goes on
    x0, ns = s.u_xs[g2b], s.u_ns[g2b]
    assert np.all(tr.x[k:, x0:x0 + ns] == tr.x[k, x0:x0 + ns])
    y0 = s.u_xs[g2a]
    assert np.ptp(tr.x[k:, y0 + 1]) > 1e-4             # G2a's speed moves
    res, same = _post_jump_check(s, tr, k, evs)
    assert res < 1e-6 and same
    # Kirchhoff at bus 2 after the trip: the network takes G2a's current only (G2b's
    # machine equations, frozen, would still give a current: it must not count)
    set_topology(s, evs, 1.0)
    z = z_at(s, tr, len(tr.t) - 1)
    F_of(s, z)                                         # sets the unit signals at z
    V = z[s.nx::2] + 1j * z[s.nx + 1::2]
    Y = sp.csr_matrix((s.y_val, s.y_idx, s.y_ptr), shape=(s.nb, s.nb))
    b = s.unit_bus[g2b]
    current = lambda u: s.kb[u] * complex(s.sig[SIG["ITR"], u], s.sig[SIG["ITI"], u])
    assert abs((Y @ V)[b] - current(g2a)) < 1e-6          # Newton stops on its update (1e-8)
    assert abs(current(g2b)) > 0.1
    s.reset()
