"""The YAML fields added so that a YAML case can hold every PSS/E case: accepted where
they fit, refused (file, line, field) where they do not."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pfscreen.errors import InputError
from pfscreen.io.cases import parse_case_text

SMOKE = (Path(__file__).resolve().parents[2] / "pfscreen" / "configs" / "smoke.yaml").read_text()


def case_of(old: str, new: str):
    assert old in SMOKE, old
    return parse_case_text(SMOKE.replace(old, new, 1), "c.yaml")


def refused(old: str, new: str, field: str, what: str):
    with pytest.raises(InputError) as ei:
        case_of(old, new)
    msg = str(ei.value)
    assert re.search(rf"c\.yaml:\d+: {field}: ", msg) and re.search(what, msg), msg


def test_new_fields_are_read():
    c = case_of("- {id: 3, base_kv: 230}", "- {id: 3, base_kv: 230, type: pv, owner: 7, label: three, vm: 1.01}")
    b = c.buses[2]
    assert (b.kind, b.owner, b.label, b.key, b.vm) == ("pv", 7, "three", "three", 1.01)
    c = case_of("loads:\n  - {bus: 3, p_mw: 150, q_mvar: 40}",
                "loads:\n  - {bus: 3, p_pu: 1.5, iq_mvar: 4, yq_pu: 0.1, area: 2, scalable: false}\n"
                "shunts:\n  - {bus: 3, id: sw1, b_mvar: 20, kind: switched}")
    ld = c.loads[0]
    assert (ld.p, ld.iq, ld.yq, ld.area, ld.scalable) == (1.5, 0.04, 0.1, 2, False)
    assert (c.shunts[0].kind, c.shunts[0].b, c.shunts[0].name) == ("switched", 0.2, "3_sw1")
    c = case_of("    type: pv\n", "    type: pv\n    id: A\n    reg_bus: 3\n    q_share: 50\n    q_max_mvar: 60\n"
                                 "    p_max_mw: .inf\n    x_source: 0.2\n")
    g = c.generators[1]
    assert (g.id, g.reg_bus, g.q_share, g.q_max, g.x_source) == ("A", 3, 50.0, 0.6, 0.2)
    c = case_of("x: 0.085, b: 0.176}", "x: 0.085, b: 0.176, ckt: '2', tap_to: 0.98, g_mag: 0.001, kind: transformer}")
    assert (c.branches[0].ckt, c.branches[0].tap_to, c.branches[0].kind) == ("2", 0.98, "transformer")
    c = case_of("name: smoke\n", "name: smoke\ninit_limits: extend\nload_model: {model: i/z, v_low_p: 0.6}\n"
                                 "dropped:\n  - {model: REGCA1, bus: 3, id: '1', source: 'x.dyr:4', "
                                 "treatment: netted}\n")
    assert c.init_limits == "extend" and (c.load_model.spec, c.load_model.v_low_p) == ("i/z", 0.6)
    assert c.dropped[0].model == "REGCA1" and c.dropped[0].bus == 3


def test_slack_units_and_islands():
    # two slack units at one bus (PSS/E's swing plant)
    c = case_of("    bus: 2\n    type: pv", "    bus: 1\n    type: slack")
    assert [g.kind for g in c.generators] == ["slack", "slack"]
    refused("    type: pv", "    type: slack", "generators", r"exactly one generator must be the slack")
    # two swing buses, each typed slack
    text = SMOKE.replace("    type: pv", "    type: slack", 1).replace("- {id: 1, base_kv: 230}",
                                                                      "- {id: 1, base_kv: 230, type: slack}") \
        .replace("- {id: 2, base_kv: 230}", "- {id: 2, base_kv: 230, type: slack}")
    assert len(parse_case_text(text, "c.yaml").generators) == 2
    # an isolated bus may hang alone; another bus may not
    c = case_of("- {id: 3, base_kv: 230}", "- {id: 3, base_kv: 230}\n  - {id: 9, type: isolated}")
    assert c.buses[-1].kind == "isolated"
    refused("- {id: 3, base_kv: 230}", "- {id: 3, base_kv: 230}\n  - {id: 9}", "branches",
            r"bus\(es\) \[9\] cannot be reached from a slack bus")


@pytest.mark.parametrize("old,new,field,what", [
    ("- {id: 3, base_kv: 230}", "- {id: 3, base_kv: 230, type: swing}", r"buses\[2\]\.type", "must be one of"),
    ("{bus: 3, p_mw: 150", "{bus: 3, p_mw: 150, p_pu: 1.5", r"loads\[0\]\.p_pu", "give p_mw or p_pu, not both"),
    ("{bus: 3, p_mw: 150", "{bus: 3, p_mw: 150, scalable: 1", r"loads\[0\]\.scalable", "expected true or false"),
    ("r: 0.01, x: 0.085", "r: -0.01, x: 0.085", r"branches\[0\]\.r", "must not be negative"),
    ("r: 0.01, x: 0.085", "r: 0.01, x: 0.085, kind: star", r"branches\[0\]\.kind", "must be one of"),
    ("    type: pv\n", "    type: pv\n    reg_bus: 8\n", r"generators\[1\]\.reg_bus", "unknown bus 8"),
    ("    type: pv\n", "    type: pv\n    q_share: 0\n", r"generators\[1\]\.q_share", "must be positive"),
    ("name: smoke\n", "name: smoke\ninit_limits: maybe\n", "init_limits", "must be one of error, extend"),
    ("name: smoke\n", "name: smoke\nload_model: {model: q}\n", r"load_model\.model", "expected z, i, p, raw"),
    ("name: smoke\n", "name: smoke\ndropped: [{model: X}]\n", r"dropped\[0\]\.treatment", "missing required"),
])
def test_refused(old, new, field, what):
    refused(old, new, field, what)


def test_a_winding_may_have_negative_resistance():
    c = case_of("r: 0.01, x: 0.085", "r: -0.01, x: 0.085, kind: winding")
    assert c.branches[0].r == -0.01


def test_machines_all_or_none():
    text = SMOKE
    start = text.index("    machine: {model: two_axis, H: 6.4")
    end = text.index("    exciter: *avr", start)
    no_machine = text[:start] + text[end:]
    with pytest.raises(InputError, match=r"generators\[1\]\.machine: missing required field \(the generator has "
                                         r"controllers but no machine\)"):
        parse_case_text(no_machine, "c.yaml")
    bare = no_machine[:no_machine.index("    exciter: *avr", start)] + "    in_service: true\n"
    with pytest.raises(InputError, match=r"every in-service generator needs a machine model; 1 have none: G2"):
        parse_case_text(bare, "c.yaml")
