"""Bad case files: one clear message naming file, field (and line), exit code 2, no traceback."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from pfscreen.case import load_case
from pfscreen.cli import main
from pfscreen.errors import InputError

SMOKE = (Path(__file__).parent.parent / "pfscreen" / "configs" / "smoke.yaml").read_text()


def run_cli(*args):
    return CliRunner().invoke(main, list(args))


def write(tmp_path, text, name="case.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def check_error(tmp_path, text, field_re, what_re, line=None):
    p = write(tmp_path, text)
    with pytest.raises(InputError) as ei:
        load_case(p)
    msg = str(ei.value)
    assert str(p) in msg
    assert re.search(field_re, msg), msg
    assert re.search(what_re, msg), msg
    if line is not None:
        assert f"{p}:{line}:" in msg, msg
    r = run_cli("simulate", str(p))
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output
    assert msg in r.output
    return msg


def test_shipped_smoke_case_is_valid():
    assert load_case("smoke").name == "smoke"


def test_unknown_bus(tmp_path):
    text = SMOKE.replace("{bus: 3, p_mw: 150", "{bus: 33, p_mw: 150")
    line = next(i for i, s in enumerate(text.splitlines(), 1) if "bus: 33" in s)
    check_error(tmp_path, text, r"loads\[0\]\.bus", r"unknown bus 33", line)


def test_missing_parameter(tmp_path):
    text = SMOKE.replace("H: 6.4, ", "")
    check_error(tmp_path, text, r"generators\[1\]\.machine\.H", r"missing required field")


def test_negative_parameter(tmp_path):
    text = SMOKE.replace("Td0_prime: 6.0", "Td0_prime: -6.0")
    check_error(tmp_path, text, r"generators\[1\]\.machine\.Td0_prime", r"must be positive, got -6")


def test_branch_to_itself(tmp_path):
    text = SMOKE.replace("{name: 2-3, from: 2, to: 3,", "{name: 2-3, from: 2, to: 2,")
    check_error(tmp_path, text, r"branches\[1\]\.to", r"to itself")


def test_governor_monitors_unknown_branch(tmp_path):
    text = SMOKE.replace("monitored: [{branch: 2-3, at_bus: 2}]", "monitored: [{branch: 9-9, at_bus: 2}]")
    check_error(tmp_path, text, r"generators\[1\]\.governor\.monitored\[0\]\.branch", r"unknown branch")


def test_governor_on_missing_machine(tmp_path):
    # a governor block outside any generator is an unknown field at the top level
    text = SMOKE + "governors:\n  - {generator: G9, R: 0.04}\n"
    check_error(tmp_path, text, r"governors", r"unknown field")


def test_unknown_field_is_rejected(tmp_path):
    text = SMOKE.replace("Td0_prime: 6.0", "Tdo_prime: 6.0")
    check_error(tmp_path, text, r"generators\[1\]\.machine\.(Td0_prime|Tdo_prime)", r"missing required field|unknown field")


def test_malformed_yaml(tmp_path):
    text = SMOKE.replace("buses:\n", "buses:\n  - {id: 1, base_kv: [230\n", 1)
    msg = check_error(tmp_path, text, r"", r"malformed YAML")
    assert re.search(r"case\.yaml:\d+:", msg)


def test_wrong_type(tmp_path):
    text = SMOKE.replace("x: 0.085", "x: fast")
    check_error(tmp_path, text, r"branches\[0\]\.x", r"expected a number")


def test_missing_file():
    r = run_cli("simulate", "no/such/case.yaml")
    assert r.exit_code == 2
    assert "no such file" in r.output


def test_two_slacks(tmp_path):
    text = SMOKE.replace("type: pv", "type: slack")
    check_error(tmp_path, text, r"generators", r"exactly one generator must be the slack")


def test_bad_fault_option():
    r = run_cli("simulate", "smoke", "--fault", "7:0.1")
    assert r.exit_code == 2 and "unknown bus 7" in r.output
    r = run_cli("simulate", "smoke", "--fault", "3:-0.1")
    assert r.exit_code == 2 and "duration must be positive" in r.output
    r = run_cli("simulate", "smoke", "--fault", "three")
    assert r.exit_code == 2 and "BUS:DURATION" in r.output
