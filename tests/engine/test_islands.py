"""Islanding on the constructed ``islands`` case: two areas joined by the tie 3-4 and a
radial load bus 6 behind 5-6. Opening the tie leaves two islands, each with machines:
each keeps its own frequency, checked against a power flow of each island
(``equilibrium.py``: one slack and one speed per island); opening 5-6 then leaves bus 6
without a machine: de-energized (V = 0), no NaN, reported in the result."""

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


@pytest.fixture(scope="module")
def islands():
    return System(cases.islands())


def test_two_live_islands_and_a_dead_bus(islands):
    s = islands
    evs = [Event(0.5, "open", "3-4"), Event(1.0, "open", "5-6")]
    tr = integrate(s, evs, 40.0, Options(tol=1e-10))     # (the default 1e-8: errors ~1e-7 at the end)
    assert tr.status == "ok", tr.message          # the islands drift apart in angle: not a loss of synchronism
    assert all(np.isfinite(a).all() for a in (tr.V, tr.delta, *tr.signals.values()))
    assert tr.islands == [{"islands": 2, "energized_islands": 2, "dead_buses": [], "t": 0.5},
                          {"islands": 3, "energized_islands": 2, "dead_buses": ["6"], "t": 1.0}]
    after = tr.t > 1.0
    assert np.all(tr.V[after, 5] == 0.0)
    assert np.all(np.abs(tr.V[tr.t < 1.0, 5]) > 0.5)
    # each island at its own frequency, that of its own power flow
    set_topology(s, evs, 1e9)
    eq = droop_equilibrium(s)
    s.reset()
    om = tr.signals["OMEGA"][-1]
    assert list(eq.island_of_unit) == [0, 0, 1]
    assert np.max(np.abs(om - eq.omega)) < 2e-8, (om, eq.omega)
    assert om[0] > 1.005 and om[2] < 0.995              # A exported to B: A speeds up, B slows down
    assert abs(om[0] - om[1]) < 1e-8
    V = tr.V[-1]
    live = np.abs(eq.V) > 0
    assert np.max(np.abs(np.abs(V) - np.abs(eq.V))) < 2e-8
    for ref, members in ((0, [0, 1, 2]), (3, [3, 4])):      # angle differences within each island
        d = np.angle(V[members] * np.conj(V[ref])) - np.angle(eq.V[members] * np.conj(eq.V[ref]))
        assert np.max(np.abs(d)) < 1e-7
    assert live.tolist() == [True] * 5 + [False]


def test_island_losing_its_only_machine_is_de_energized(islands):
    """The tie opens and, at the same instant, the only unit of the far island trips:
    the whole island is dead from that instant on."""
    s = islands
    tr = integrate(s, [Event(0.5, "open", "3-4"), Event(0.5, "trip", "GC")], 3.0)
    assert tr.status == "ok", tr.message
    assert tr.islands == [{"islands": 2, "energized_islands": 1, "dead_buses": ["4", "5", "6"], "t": 0.5}]
    k = np.flatnonzero(tr.t == 0.5)
    assert len(k) == 2                                   # one jump for both events
    assert np.all(tr.V[k[1]:, 3:] == 0.0) and np.all(np.abs(tr.V[:k[1], 3:]) > 0.5)
    assert all(np.isfinite(a).all() for a in (tr.V, tr.delta, *tr.signals.values()))
    assert not tr.alive[-1, 2] and tr.alive[-1, :2].all()


def test_reconnection_re_energizes(islands):
    """Closing the radial branch again brings bus 6 back (the dead bus's voltage is
    solved again) and the run stays sound."""
    s = islands
    tr = integrate(s, [Event(0.5, "open", "5-6"), Event(1.0, "close", "5-6")], 6.0)
    assert tr.status == "ok", tr.message
    assert tr.islands[0]["dead_buses"] == ["6"] and tr.islands[1]["dead_buses"] == []
    assert np.all(tr.V[(tr.t > 0.5) & (tr.t < 1.0), 5] == 0.0)
    assert abs(tr.V[-1, 5]) > 0.9
    assert np.max(np.abs(tr.signals["OMEGA"][-1] - 1.0)) < 1e-3
