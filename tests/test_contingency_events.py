"""Contingency files with event lists: the forms, what they become, and every check
(reading, and against a case) with the message naming the contingency and event."""

from __future__ import annotations

import pytest

from pfscreen import load_case
from pfscreen.errors import InputError
from pfscreen.io.contingencies import load_contingencies, parse_contingencies, write_contingencies
from pfscreen.io.yamlio import read_yaml
from pfscreen.studies.sequence import first_clearing, replay, shift_clearing

FILE = """
criteria:
  stability: {rule: coi}
  damping: {min_ratio: 0.05}
contingencies:
  - {buses: [4, 5], duration: 0.1, threshold: 0.05}
  - name: F7-L7-5
    threshold: 0.05
    events:
      - {t: 1.0, fault: {branch: "7-5", end: "7"}}
      - {t: 1.0833, open: [{branch: "7-5", end: "7"}], clearing: true}
      - {t: 1.1, open: [{branch: "7-5", end: "5"}]}
  - name: bus7-trip
    events:
      - {t: 1.0, fault: {bus: "7", x: 1.0e-4}}
      - {t: 1.0833, clear_fault: true, open: ["7-5"]}
  - name: mid
    events:
      - {t: 1.0, fault: {branch: "9-6", at: 0.3, r: 0.001, x: 0.01}}
      - {t: 1.1, open: 9-6}
      - {t: 1.6, close: 9-6}
  - name: G4
    criteria: {frequency: {floor_hz: 59.5}}
    events: [{t: 1.0, trip_generator: G4}]
  - name: steps
    events: [{t: 1.0, step_vref: {G1: 0.02}, step_pref: {G2: 0.05}, scale_load: {"8_1": 1.1}, trip_load: "6_1"}]
  - name: never
    events: [{t: 1.0, fault: 7}]
"""


@pytest.fixture(scope="module")
def ieee11():
    return load_case("ieee11")


def _parse(text, name="f.yaml"):
    return parse_contingencies(read_yaml(name, text))


def test_the_forms_and_what_they_become(ieee11):
    cs = _parse(FILE)
    assert [c.name for c in cs] == ["bus4", "bus5", "F7-L7-5", "bus7-trip", "mid", "G4", "steps", "never"]
    assert cs.check_against(ieee11) == ["never: the fault at bus 7 is never cleared (the run will be reported "
                                        "incomplete)"]
    by = {c.name: c for c in cs}
    # the old form is unchanged and shares the file's criteria
    b4 = by["bus4"]
    assert (b4.kind, b4.bus, b4.duration, b4.threshold) == ("bus_fault", 4, 0.1, 0.05)
    assert [(e.t, e.action, e.target) for e in b4.sequence(ieee11)] == [(1.0, "fault", "4"), (1.1, "clear_fault", "4")]
    assert b4.criteria.stability.rule == "coi" and b4.criteria.damping.min_ratio == 0.05 and b4.judge
    # a fault at a line end, on the line side: the end becomes the position along the line
    f = by["F7-L7-5"]
    seq = f.sequence(ieee11)
    assert (seq[0].action, seq[0].target, seq[0].at, seq[0].x) == ("line_fault", "7-5", 0.0, ieee11.fault_x)
    assert [(e.action, e.end) for e in seq[1:]] == [("open", "7"), ("open", "5")]
    assert f.clearing == (1,) and f.clearing_events(ieee11) == [1]
    assert f.bus == 7 and f.duration == pytest.approx(0.0833)
    # clear_fault: true expands to the faults applied; the default clearing is the first instant acting on it
    t = by["bus7-trip"]
    assert [(e.action, e.target) for e in t.events] == [("fault", "7"), ("clear_fault", "7"), ("open", "7-5")]
    assert t.clearing == () and t.clearing_events(ieee11) == [1]
    m = by["mid"].sequence(ieee11)
    assert (m[0].at, m[0].r, m[0].x) == (0.3, 0.001, 0.01)
    assert by["G4"].criteria.frequency.floor_hz == 59.5 and by["G4"].criteria.stability.rule == "coi"
    assert [e.action for e in by["steps"].events] == ["trip_load", "scale_load", "step_vref", "step_pref"]
    assert by["steps"].duration == 0.0 and by["G4"].bus == -1
    assert "1.0833 s open 7-5 (end 7)" in f.describe()


def test_replay_clearing_and_the_shifted_sequence(ieee11):
    cs = _parse(FILE)
    by = {c.name: c for c in cs}
    rp = replay(ieee11, by["F7-L7-5"].sequence(ieee11))
    assert rp.t_fault == 1.0 and rp.t_clear == 1.1 and rp.clearing == [1] and not rp.problems
    rp = replay(ieee11, by["mid"].sequence(ieee11))
    assert rp.t_clear == 1.1                      # isolated by opening the line; reclosing later changes nothing
    assert replay(ieee11, by["never"].sequence(ieee11)).uncleared == ["the fault at bus 7"]
    assert replay(ieee11, by["G4"].sequence(ieee11)).t_clear == 1.0       # no fault: the disturbance starts it
    seq = by["F7-L7-5"].sequence(ieee11)
    moved = shift_clearing(seq, [1], 0.2)
    assert [round(e.t, 9) for e in moved] == [1.0, 1.2, 1.2167]            # the remote end keeps its delay
    assert first_clearing(seq) == (0, [1])


def test_the_shipped_files_keep_their_meaning(ieee11):
    cs = load_contingencies("ieee11-faults")
    assert [(c.name, c.bus, c.duration, c.kind, c.judge) for c in cs][:2] == [
        ("bus4", 4, 0.24, "bus_fault", False), ("bus5", 5, 0.24, "bus_fault", False)]
    assert cs.check_against(ieee11) == []


def test_write_and_read_back(tmp_path, ieee11):
    cs = _parse(FILE)
    out = tmp_path / "w.yaml"
    write_contingencies(out, cs, [0.01] * len(cs))
    back = load_contingencies(out)
    assert [c.name for c in back] == [c.name for c in cs]
    for a, b in zip(cs, back):
        assert a.sequence(ieee11) == b.sequence(ieee11)
        assert a.criteria == b.criteria and b.threshold == 0.01 and a.clearing == b.clearing


BAD_READ = [
    ("- name: A\n    events:\n      - {t: 1.0, fault: 7}\n      - {t: 0.9, clear_fault: true}",
     "f.yaml:5: contingencies[0].events[1].t: A, event 2: t = 0.9 s is before the previous event (t = 1 s); "
     "list the events in time order"),
    ("- name: A\n    events:\n      - {t: 1.0, trip: G1}", "f.yaml:4: contingencies[0].events[0].trip: unknown field"),
    ("- name: A\n    events:\n      - {t: 1.0}", "no action"),
    ("- name: A\n    bus: 4\n    events: [{t: 1.0, trip_generator: G1}]",
     "contingencies[0].bus: give either events or bus, not both"),
    ("- name: A\n    events: [{t: 1.0, clear_fault: true}]", "A, event 1: no fault to clear"),
    ("- name: A\n    events: [{t: 1.0, fault: {branch: 7-5, at: 1.5}}]",
     "fault.at: the fault position is a fraction of the line from its from end (0 to 1), got 1.5"),
    ("- name: A\n    events: [{t: 1.0, fault: {bus: 7, r: 0, x: 0}}]", "r + jx"),
    ("- name: A\n    events: [{t: 1.0, fault: {bus: 7, branch: 7-5}}]", "either bus or branch"),
    ("- name: A\n    events: [{t: 1.0, trip_generator: G1, clearing: true}]", "must come after a fault"),
    ("- name: A\n    events: []", "no events listed"),
    ("- name: A\n    events: [{t: 1.0, trip_generator: G1}]\n  - name: A\n    events: [{t: 1.0, trip_generator: G2}]",
     "duplicate contingency name 'A'"),
]


@pytest.mark.parametrize("body,msg", BAD_READ)
def test_errors_when_reading(body, msg):
    with pytest.raises(InputError) as e:
        _parse("contingencies:\n  " + body + "\n")
    assert msg in str(e.value)


def test_criteria_errors():
    with pytest.raises(InputError, match=r"f.yaml:1: criteria.voltage: dip_pu \(0.9\) must be below recover_pu"):
        _parse("criteria: {voltage: {dip_pu: 0.9}}\ncontingencies:\n  - {bus: 4, duration: 0.1}\n")
    with pytest.raises(InputError, match="criteria.stability.rule: must be one of spread, coi; got 'pole'"):
        _parse("criteria: {stability: {rule: pole}}\ncontingencies:\n  - {bus: 4, duration: 0.1}\n")
    with pytest.raises(InputError, match="criteria.damping.ratio: unknown field"):
        _parse("criteria: {damping: {ratio: 0.1}}\ncontingencies:\n  - {bus: 4, duration: 0.1}\n")


BAD_CASE = [
    ("[{t: 1.0, fault: 7}, {t: 1.1, clear_fault: true, open: [7-55]}]",
     "f.yaml:3: contingencies[0].events[1].open[0]: A, event 2 (t = 1.1 s): unknown branch '7-55'"),
    ("[{t: 1.0, open: [7-5]}, {t: 1.1, open: [{branch: 7-5, end: '5'}]}]",
     "A, event 2 (t = 1.1 s): branch '7-5' is already open at its to end (bus 5)"),
    ("[{t: 1.0, close: [7-5]}]", "branch '7-5' is already closed"),
    ("[{t: 1.0, fault: {branch: 7-5, end: '8'}}, {t: 1.1, open: 7-5}]",
     "branch '7-5' has no end '8' (its ends: from, to, or buses 7 and 5)"),
    ("[{t: 1.0, fault: {branch: 2-7, at: 0.5}}, {t: 1.1, open: 2-7}]", "branch '2-7' is a transformer"),
    ("[{t: 1.0, fault: 7}, {t: 1.05, fault: 7}, {t: 1.1, clear_fault: true}]", "bus 7 is already faulted (by event 1)"),
    ("[{t: 1.0, fault: 7}, {t: 1.1, clear_fault: 5}]", "no fault at bus 5 to clear"),
    ("[{t: 1.0, fault: 77}, {t: 1.1, clear_fault: true}]", "unknown bus '77'"),
    ("[{t: 1.0, trip_generator: G1}, {t: 1.1, trip_generator: [G1]}]", "generator 'G1' is already tripped"),
    ("[{t: 1.0, trip_generator: '8_1'}]", "unknown generator '8_1'"),
    ("[{t: 1.0, trip_load: 8_1}]", "unknown load '81' (YAML reads an unquoted name such as 102_1 as the number 1021"),
    ("[{t: 1.0, trip_load: G1}]", "unknown load 'G1'"),
    ("[{t: 1.0, step_pref: {G9: 0.1}}]", "unknown generator 'G9'"),
]


@pytest.mark.parametrize("events,msg", BAD_CASE)
def test_errors_against_the_case(ieee11, events, msg):
    cs = _parse(f"contingencies:\n  - name: A\n    events: {events}\n")
    with pytest.raises(InputError) as e:
        cs.check_against(ieee11)
    assert msg in str(e.value)


def test_a_unit_without_the_controller_cannot_be_stepped():
    smib = load_case("smib")
    g = smib.generators[0].name if smib.generators[0].governor is None else None
    if g is None:
        pytest.skip("every smib unit has a governor")
    cs = _parse(f"contingencies:\n  - name: A\n    events: [{{t: 1.0, step_pref: {{{g}: 0.1}}}}]\n")
    with pytest.raises(InputError, match=f"generator '{g}' has no governor model"):
        cs.check_against(smib)


def test_an_entry_without_name_or_threshold_rules():
    with pytest.raises(InputError, match=r"contingencies\[0\].name: missing required field"):
        _parse("contingencies:\n  - events: [{t: 1.0, trip_generator: G1}]\n")
    # without criteria a threshold is needed to screen; with criteria P̄ defaults to M̄ (screening.py)
    cs = _parse("contingencies:\n  - {name: A, events: [{t: 1.0, trip_generator: G1}]}\n")
    assert cs.items[0].threshold is None and not cs.items[0].judge
