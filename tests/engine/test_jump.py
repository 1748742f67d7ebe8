"""The algebraic jump after an event far from its predictor: clearing a fault next to
loads whose constant-current part sat below its low-voltage threshold. Newton kept the
matrix of the predictor (the faulted point) and gave up when it contracted slowly
("network solution failed after the event"); the jump now restarts it with a matrix at
the iterate reached."""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen.engine.events import Event
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from tests.engine import cases
from tests.engine.support import F_of, psse_case, set_topology, unclipped_states, z_at


def _check_jump(s, tr, t, events):
    """Record k (the post-event one at t) solves the post-event network and algebraic
    equations, with the differential states of the pre-event record (but for limited
    ones: a state held at a limit that moved with the jump is put on it)."""
    k = np.flatnonzero(tr.t == t)[1]
    set_topology(s, [e for e in events if e.t <= t], t)
    z = z_at(s, tr, k)
    F = F_of(s, z)
    alg = np.r_[s.x_alg, np.ones(2 * s.nb, bool)]
    assert np.max(np.abs(F[alg])) < 1e-6
    keep = unclipped_states(s)
    assert keep.sum() > 0 and np.array_equal(tr.x[k - 1][keep], tr.x[k][keep])
    s.reset()


def test_clearing_a_bolted_fault_at_a_zip_load_bus():
    s = System(cases.mixed())
    evs = [Event(0.05, "fault", "4"), Event(0.2, "clear_fault", "4")]
    tr = integrate(s, evs, 0.6, states=True)
    assert tr.status == "ok", tr.message
    _check_jump(s, tr, 0.2, evs)


@pytest.mark.parametrize("x", [1e-4, 0.02])
def test_kundur_fault_at_load_bus_7(x):
    """PSS/E's kundur (GENROU, EXDC2, TGOV1; loads i/z): every fault at bus 7 that took
    its voltage below 0.5 pu used to end the run at the clearing."""
    s = System(psse_case("kundur/kundur.raw", "kundur/kundur_full.dyr"))
    evs = [Event(0.05, "fault", "7", x=x), Event(0.15, "clear_fault", "7")]
    tr = integrate(s, evs, 0.4, states=True)
    assert tr.status == "ok", tr.message
    _check_jump(s, tr, 0.15, evs)
