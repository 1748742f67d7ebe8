"""The engine's event machinery for real contingencies: faults along a line (the fault
node eliminated exactly), a branch open at one end, explicit generator and load trips,
and what the trajectory records per topology segment."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pfscreen import load_case
from pfscreen.case.model import Branch, Bus
from pfscreen.engine.events import Event as E
from pfscreen.errors import InputError
from pfscreen.network.admittance import branches, faulted_two_port, one_end_shunt
from pfscreen.studies.simulate import Simulator


def _kron(Y, keep):
    """Eliminate every node of Y not in ``keep`` (no current injected there)."""
    drop = [i for i in range(Y.shape[0]) if i not in keep]
    A, B = Y[np.ix_(keep, keep)], Y[np.ix_(keep, drop)]
    C, D = Y[np.ix_(drop, keep)], Y[np.ix_(drop, drop)]
    return A - B @ np.linalg.solve(D, C)


def _pi(ys, c1, c2):
    return np.array([[ys + c1, -ys], [-ys, ys + c2]])


BR = Branch("a-b", 1, 2, r=0.02, x=0.15, b=0.3, g_from=0.01, b_from=-0.05, g_to=0.002, b_to=0.04,
            tap=1.03, shift_deg=4.0, tap_to=0.98, shift_to_deg=-2.0, g_mag=0.001, b_mag=-0.02)


def _with_taps(L, b):
    a = b.tap * np.exp(1j * np.radians(b.shift_deg))
    c = b.tap_to * np.exp(1j * np.radians(b.shift_to_deg))
    return np.array([[L[0, 0] / abs(a) ** 2 + complex(b.g_mag, b.b_mag), L[0, 1] / (np.conj(a) * c)],
                     [L[1, 0] / (a * np.conj(c)), L[1, 1] / abs(c) ** 2]])


@pytest.mark.parametrize("at", [0.3, 0.5, 0.9])
def test_faulted_two_port_is_the_split_line_with_its_fault_node_eliminated(at):
    yf = 1 / complex(0.01, 0.05)
    z = complex(BR.r, BR.x)
    Y = np.zeros((3, 3), complex)          # nodes: from (line side), fault, to (line side)
    for (i, j), part in (((0, 1), at), ((1, 2), 1 - at)):
        Y[np.ix_([i, j], [i, j])] += _pi(1 / (z * part), 0.5j * BR.b * part, 0.5j * BR.b * part)
    Y[0, 0] += complex(BR.g_from, BR.b_from)
    Y[2, 2] += complex(BR.g_to, BR.b_to)
    Y[1, 1] += yf
    want = _with_taps(_kron(Y, [0, 2]), BR)
    got = np.array(faulted_two_port(BR, at, yf)).reshape(2, 2)
    assert np.abs(got - want).max() < 1e-12 * np.abs(want).max()


def test_a_fault_at_a_line_end_and_no_fault_reduce_to_the_branch():
    b = branches(load_case("ieee9"))
    k = 3
    br = load_case("ieee9").branches[k]
    plain = np.array([b.Yff[k], b.Yft[k], b.Ytf[k], b.Ytt[k]])
    assert np.allclose(faulted_two_port(br, 0.5, 0.0), plain, rtol=1e-2)   # only the charging is placed differently
    yf = 1e4
    f0 = faulted_two_port(br, 0.0, yf)
    assert f0[0] == pytest.approx(plain[0] + yf) and f0[1:] == pytest.approx(plain[1:])
    f1 = faulted_two_port(br, 1.0, yf)
    assert f1[3] == pytest.approx(plain[3] + yf) and f1[:3] == pytest.approx(plain[:3])


def test_one_end_shunt_is_the_open_end_eliminated():
    Y = np.array(faulted_two_port(BR, 0.4, 1 / 0.05j)).reshape(2, 2)
    for closed in (0, 1):
        want = _kron(Y, [closed])[0, 0]
        assert one_end_shunt(*Y.ravel(), closed) == pytest.approx(want, rel=1e-12)


# ---------------------------------------------------------------------------------
# in a simulation

@pytest.fixture(scope="module")
def ieee11():
    return Simulator(load_case("ieee11"))


def test_a_line_fault_at_its_end_is_the_bus_fault_while_the_breakers_are_closed(ieee11):
    a = ieee11.run(events=[E(1.0, "fault", "7"), E(1.1, "clear_fault", "7")], keep=False)
    b = ieee11.run(events=[E(1.0, "line_fault", "7-5", at=0.0), E(1.1, "clear_line_fault", "7-5")], keep=False)
    assert a.status == b.status == "ok"
    assert np.abs(a.delta - b.delta).max() < 1e-10
    assert np.abs(a.v - b.v).max() < 1e-10


def _split(case, name, at, bus_id=50):
    """``case`` with branch ``name`` (charging moved to end shunts) split at ``at`` by a
    new bus, and the same case unsplit."""
    bi = case.branch_index()[name]
    br = case.branches[bi]
    whole = dataclasses.replace(br, b=0.0, b_from=br.b / 2, b_to=br.b / 2)
    one = dataclasses.replace(whole, name=f"{name}a", to_bus=bus_id, r=br.r * at, x=br.x * at, b_to=0.0)
    two = dataclasses.replace(whole, name=f"{name}b", from_bus=bus_id, r=br.r * (1 - at), x=br.x * (1 - at),
                              b_from=0.0)
    kv = next(b.base_kv for b in case.buses if b.id == br.from_bus)
    others = [b for i, b in enumerate(case.branches) if i != bi]
    split = dataclasses.replace(case, buses=case.buses + (Bus(bus_id, base_kv=kv),),
                                branches=tuple(others + [one, two]))
    unsplit = dataclasses.replace(case, branches=tuple(others + [whole]))
    return unsplit, split


@pytest.mark.parametrize("at", [0.5, 0.25])
def test_a_fault_along_a_line_is_the_fault_at_a_bus_splitting_it(at):
    """Without charging on the line's series part, the faulted two-port is exactly the
    line split by a bus at the fault point (the bus without shunt is eliminated exactly
    before and after the fault)."""
    unsplit, split = _split(load_case("ieee11"), "10-11", at)
    ev_bus = [E(1.0, "fault", "50", x=0.01), E(1.1, "clear_fault", "50")]
    ev_line = [E(1.0, "line_fault", "10-11", at=at, x=0.01), E(1.1, "clear_line_fault", "10-11")]
    a = Simulator(split).run(events=ev_bus, keep=False)
    b = Simulator(unsplit).run(events=ev_line, keep=False)
    assert a.status == b.status == "ok"
    assert len(a.t) == len(b.t) and np.abs(a.t - b.t).max() < 1e-9
    assert np.abs(a.delta - b.delta).max() < 1e-8
    assert np.abs(a.v[:, :11] - b.v).max() < 1e-8


def test_a_fault_fed_from_the_remote_end_until_it_opens(ieee11):
    """Fault on line 7-5 at its bus-7 end; bus-7 breaker opens at 5 cycles, bus-5 breaker
    3 cycles later: between the two the fault is still fed from bus 5 through the line,
    after both the line is dead and the fault gone."""
    t1, t2 = 1.0 + 5 / 60, 1.0 + 8 / 60
    r = ieee11.run(events=[E(1.0, "line_fault", "7-5", at=0.0), E(t1, "open", "7-5", end="7"),
                           E(t2, "open", "7-5", end="5")])
    assert r.status == "ok"
    k = r.names["branches"].index("7-5")
    i_mid = np.searchsorted(r.t, (t1 + t2) / 2)
    v5 = r.v[:, 4]
    assert v5[i_mid] < 0.6                      # still fed
    assert r.p_branch[i_mid, k] == 0.0          # open at its from end: no flow enters there
    assert v5[np.searchsorted(r.t, t2 + 0.05)] > 0.85
    seg_t = [s["t"] for s in r.islands]
    assert seg_t == [1.0, t1, t2]


def test_trips_by_kind_and_the_recorded_segments(ieee11):
    tr_case = ieee11
    r = tr_case.run(events=[E(1.0, "trip_generator", "G4"), E(1.5, "trip_load", "8_1"), E(2.0, "open", "10-11")],
                    keep=False)
    assert r.status == "ok"
    with pytest.raises(InputError, match="unknown generator '8_1'"):
        tr_case.run(events=[E(1.0, "trip_generator", "8_1")], keep=False)
    with pytest.raises(InputError, match="unknown load 'G4'"):
        tr_case.run(events=[E(1.0, "trip_load", "G4")], keep=False)
    with pytest.raises(InputError, match="has no end '3'"):
        tr_case.run(events=[E(1.0, "open", "7-5", end="3")], keep=False)


def test_islands_recorded_per_point():
    from pfscreen.engine.simulation import integrate
    sim = Simulator(load_case("ieee11"))
    tr = integrate(sim.system, [E(1.0, "open", "10-11")], 2.0)
    g4 = sim.system.unit_names.index("G4")
    before, after = tr.t < 1.0, tr.segment == 1
    assert (tr.unit_island[before] == 0).all()
    assert (tr.unit_island[after][:, g4] == 1).all() and (np.delete(tr.unit_island[after], g4, axis=1) == 0).all()
    assert tr.islands[0]["energized_islands"] == 2
