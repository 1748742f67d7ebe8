"""The event machinery against the shared references: ANDES's fault-cleared-by-a-line-
trip (``c_fault_trip``) and generator-trip (``d_gen_trip``) scenarios on ieee14 and
kundur, and PSS/E's line trips (a parallel circuit of the OMIB, one circuit of the
three-bus GENROU case). What is checked is the machinery: the events happen at the
instants and on the elements given (in the file form a planner writes), the topology
after them is the right one (the opened line carries nothing, the tripped unit is out
and its share is picked up, one island), and the trajectories follow the references
around and after the events. The models' own accuracy is tested elsewhere.

Measured here (pfscreen against the reference): ieee14 c_fault_trip |ΔV| 6e-3 pu from
1.5 s, 1.5e-3 from 5 s; d_gen_trip 1.1e-2 / 1.3e-3 pu, speed dip 0.600 % against 0.599 %;
kundur c_fault_trip 3e-4 pu during the fault, 1.5e-2 pu from 1.5 s; d_gen_trip 4.3e-3 pu,
speed dip 1.70 % against ANDES's 1.80 %; OMIB angle 2.0e-3 rad over 20 s (PSID accepts
2e-3), GENROU 1.2e-4 rad (PSID accepts 0.1). During the ieee14 fault the voltages of
pfscreen and ANDES differ by up to 0.2 pu at the generator buses (from the first
post-fault instant, so not an event-timing matter; a question for the model validation).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pfscreen.io.contingencies import parse_contingencies
from pfscreen.io.yamlio import read_yaml
from pfscreen.studies.simulate import Simulator
from tests.conftest import interp_across_events
from tests.psse_support import SHARED, shared_case
from tests.shared_data import PSSE_REFERENCE

REF = SHARED / "reference" if SHARED else None


def _andes(name, scen):
    if REF is None or not (REF / "andes" / name).is_dir():
        pytest.skip("shared/reference/andes not found (set PFSCREEN_SHARED)")
    d = REF / "andes" / name
    cols = json.loads((d / "traj" / "columns.json").read_text())["generators"]
    return (json.loads((d / "events.json").read_text()), cols,
            np.genfromtxt(d / "traj" / f"{name}_{scen}.csv", delimiter=",", names=True))


_SIMS: dict = {}


def _sim(name):
    if name not in _SIMS:
        from pfscreen.io.psse import read_psse
        dyr = {"ieee14": "ieee14/ieee14.dyr", "kundur": "kundur/kundur_full.dyr"}[name]
        # ANDES simulates loads as constant impedance; the DYR's TOGGLE records are ignored by both
        case, _ = read_psse(shared_case(f"{name}/{name}.raw"), shared_case(dyr), load_model="z", unsupported="drop")
        _SIMS[name] = Simulator(case)
    return _SIMS[name]


def _contingency(sim, text):
    cs = parse_contingencies(read_yaml("ref.yaml", "contingencies:\n" + text))
    assert cs.check_against(sim.case) == []
    return cs.items[0]


def _window(t, lo, hi):
    return (t > lo) & (t < hi)


@pytest.mark.parametrize("name,tol_after,tol_late", [("ieee14", 0.012, 0.004), ("kundur", 0.025, 0.012)])
def test_andes_fault_cleared_by_a_line_trip(name, tol_after, tol_late):
    ev, cols, A = _andes(name, "c_fault_trip")
    c = ev["c"]
    rb = c["raw_branch"]
    line = f"{rb['I']}-{rb['J']}_{rb['CKT']}"
    sim = _sim(name)
    cont = _contingency(sim, f"""  - name: {name}-c
    events:
      - {{t: {c['t_fault']}, fault: {{bus: "{c['fault_bus']}", x: 1.0e-4}}}}
      - {{t: {c['t_trip_and_clear']}, clear_fault: true, open: ["{line}"]}}
""")
    r = sim.run(events=cont.sequence(sim.case), t_end=10.0)
    assert r.status == "ok" and r.t_clear == c["t_trip_and_clear"]
    # both instants recorded twice (before and after), nothing else in between moved
    for te in (c["t_fault"], c["t_trip_and_clear"]):
        assert np.sum(r.t == te) == 2
    assert [s["t"] for s in r.islands] == [c["t_fault"], c["t_trip_and_clear"]]
    assert all(s["energized_islands"] == 1 and not s["dead_buses"] for s in r.islands)
    k = r.names["branches"].index(line)
    after = r.t > c["t_trip_and_clear"]
    before = r.t < c["t_fault"]
    assert np.all(r.p_branch[after, k] == 0.0) and np.all(r.p_branch[before, k] != 0.0)
    fb = r.names["buses"].index(c["fault_bus"])
    during = (r.t > c["t_fault"]) & (r.t < c["t_trip_and_clear"])
    assert r.v[during, fb].max() < 0.01 and r.v[before, fb].min() > 0.9
    # against ANDES
    ta = A["t"]
    V = interp_across_events(r.t, r.v, ta, [c["t_fault"], c["t_trip_and_clear"]])
    Va = np.column_stack([A[f"V_{b}"] for b in r.names["buses"]])
    assert np.abs(V[ta < 0.999] - Va[ta < 0.999]).max() < 1e-4
    assert np.abs(V[_window(ta, 1.005, 1.075), fb] - Va[_window(ta, 1.005, 1.075), fb]).max() < 2e-3
    assert np.abs(V[_window(ta, 1.5, 10)] - Va[_window(ta, 1.5, 10)]).max() < tol_after
    assert np.abs(V[_window(ta, 5, 10)] - Va[_window(ta, 5, 10)]).max() < tol_late


@pytest.mark.parametrize("name,dip_rel", [("ieee14", 0.02), ("kundur", 0.1)])
def test_andes_generator_trip(name, dip_rel):
    ev, cols, A = _andes(name, "d_gen_trip")
    d = ev["d"]
    sim = _sim(name)
    unit = next(g.name for g in sim.case.generators if g.bus == d["bus"] and g.in_service)
    cont = _contingency(sim, f"""  - name: {name}-d
    events: [{{t: {d['t_trip']}, trip_generator: "{unit}"}}]
""")
    r = sim.run(events=cont.sequence(sim.case), t_end=10.0)
    assert r.status == "ok"
    u = r.names["generators"].index(unit)
    after = r.t > d["t_trip"]
    assert not r.alive[after, u].any() and r.alive[r.t < d["t_trip"], u].all()
    others = [i for i in range(len(r.names["generators"])) if i != u]
    # the others pick up the lost power (their governors open)
    assert np.all(r.pm[-1, others] > r.pm[0, others] + 0.01)
    assert r.islands[0]["energized_islands"] == 1
    # against ANDES: the speed dip and the voltages
    ta = A["t"]
    W = interp_across_events(r.t, r.omega, ta, [d["t_trip"]])
    idx = [(r.names["generators"].index(f"{g['bus']}_{g['raw_id']}"), g["idx"]) for g in cols
           if f"{g['bus']}_{g['raw_id']}" != unit]
    dip = 1 - W[ta > 1.0][:, [i for i, _ in idx]].min()
    dip_andes = 1 - min(A[f"omega_{n}"][ta > 1.0].min() for _, n in idx)
    assert dip == pytest.approx(dip_andes, rel=dip_rel)
    V = interp_across_events(r.t, r.v, ta, [d["t_trip"]])
    Va = np.column_stack([A[f"V_{b}"] for b in r.names["buses"]])
    assert np.abs(V[ta > 1.0] - Va[ta > 1.0]).max() < 0.015


def _psse_ref(folder, raw, dyr, csv):
    from pfscreen.io.psse import read_psse
    d = PSSE_REFERENCE / folder
    case, _ = read_psse(d / raw, d / dyr, load_model="z")
    return case, np.loadtxt(d / csv, delimiter=",")


@pytest.mark.parametrize("folder,raw,dyr,csv,tol", [
    ("Test01", "OMIB.raw", "OMIB.dyr", "Test01_delta.csv", 3e-3),
    ("GENROU", "ThreeBusMulti.raw", "ThreeBus_GENROU.dyr", "TEST_GENROU.csv", 5e-4)])
def test_psse_line_trips(folder, raw, dyr, csv, tol):
    """PSS/E trips circuit 1 of 101-102 at 1.0 s (on the OMIB, one of two identical
    parallel circuits: the name picks circuit 1, circuit 2 stays)."""
    case, ref = _psse_ref(folder, raw, dyr, csv)
    sim = Simulator(case)
    cont = _contingency(sim, "  - {name: trip, events: [{t: 1.0, open: ['101-102_1']}]}\n")
    r = sim.run(events=cont.sequence(case), t_end=20.0)
    assert r.status == "ok"
    names = r.names["branches"]
    k1 = names.index("101-102_1")
    after = r.t > 1.0
    assert np.all(r.p_branch[after, k1] == 0.0)
    if "101-102_2" in names:
        k2 = names.index("101-102_2")
        assert np.all(r.p_branch[after, k2] < -0.4)      # the remaining circuit carries the 50 MW (from 102)
    u = r.names["generators"].index("102_1")
    t, ang = ref[:, 0], np.radians(ref[:, 1])
    ours = interp_across_events(r.t, r.delta[:, u], t, [1.0])
    pre = t < 0.999
    assert np.abs(ours[pre] - ang[pre]).max() < 1e-5     # the same initial point, nothing before the event
    assert np.abs(ours - ang).max() < tol
