"""The command-line paths of real contingencies: ``pfscreen contingencies``,
``simulate --contingency/--name/--trip/--stability-rule``, ``screen`` of an event list
with its ranking; exit codes, messages, no tracebacks. The main paths run in a real
process (``run``), the error paths in-process (``cli``: the same command, faster)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import h5py
import pytest
from click.testing import CliRunner

from pfscreen.cli.main import main
from tests.proc import run
from tests.psse_support import shared_case


def cli(*args):
    r = CliRunner().invoke(main, [str(a) for a in args])
    return SimpleNamespace(returncode=r.exit_code, stdout=r.stdout, stderr=r.stderr,
                           exception=r.exception if not isinstance(r.exception, SystemExit) else None)


def _ok(r, code=0):
    assert r.returncode == code, r.stderr + r.stdout
    assert "Traceback" not in r.stderr and getattr(r, "exception", None) is None
    return r


@pytest.fixture(scope="module")
def lines(tmp_path_factory):
    d = tmp_path_factory.mktemp("n1")
    out = d / "lines.yaml"
    r = _ok(run("contingencies", "ieee11", "--kind", "lines", "--remote-clearing", "6", "-o", out, "--json"))
    s = json.loads(r.stdout)
    assert s["contingencies"] == 16 and s["islanding"] == 4
    return out


def test_contingencies_command(lines, tmp_path):
    text = lines.read_text()
    assert text.startswith("# N-1 lines of ieee11 (16 contingencies) written by: pfscreen contingencies ieee11")
    assert "islanding: true" in text and "clearing: true" in text
    r = _ok(cli("contingencies", "ieee11", "--kind", "lines", "-o", lines), 2)
    assert "file exists; pass --overwrite" in r.stderr
    r = _ok(cli("contingencies", "ieee11", "--kind", "lines", "--kv-min", "300", "-o", tmp_path / "x.yaml"), 2)
    assert "no lines to list (8 below 300 kV)" in r.stderr
    r = _ok(cli("contingencies", "ieee11", "--kind", "transformers", "-o", tmp_path / "x.yaml"), 2)
    assert "Invalid value for '--kind'" in r.stderr
    r = _ok(cli("contingencies", "ieee11", "--dyr", lines, "--kind", "lines", "-o", tmp_path / "y.yaml"), 2)
    assert "--dyr goes with a PSS/E RAW file" in r.stderr


def test_contingencies_from_raw_and_dyr(tmp_path):
    raw = shared_case("wecc240/240busWECC_2018_PSS_fixedshunt.raw")
    dyr = shared_case("wecc240/240busWECC_2018_PSS_mod.dyr")
    r = _ok(cli("contingencies", raw, "--dyr", dyr, "--unsupported", "drop", "--kind", "generators",
                "-o", tmp_path / "g.yaml", "--json"))
    assert json.loads(r.stdout)["contingencies"] == 103
    r = _ok(cli("contingencies", raw, "--dyr", dyr, "--kind", "generators", "-o", tmp_path / "h.yaml"), 2)
    assert "--unsupported drop" in r.stderr


def test_simulate_a_contingency_of_the_file(lines):
    r = _ok(run("simulate", "ieee11", "--contingency", lines, "--name", "7-5@7", "--json"))
    s = json.loads(r.stdout)
    assert s["contingency"] == "7-5@7" and s["status"] == "ok" and s["stability_rule"] == "spread"
    assert s["events"] == ["1 s line_fault 7-5 (end 7)", "1.08333 s open 7-5 (end 7)", "1.1 s open 7-5 (end 5)"]
    assert set(s["criteria"]) == {"stability", "voltage", "frequency", "damping"} and s["criteria_judged"]
    assert s["t_clear"] == pytest.approx(1.1)
    r = _ok(cli("simulate", "ieee11", "--contingency", lines, "--name", "7-5@7", "--stability-rule", "coi"))
    assert "coi" in r.stdout and "damping criterion" in r.stdout
    r = _ok(cli("simulate", "ieee11", "--contingency", lines), 2)
    assert "holds 16 contingencies: choose one with --name" in r.stderr
    r = _ok(cli("simulate", "ieee11", "--contingency", lines, "--name", "7-5"), 2)
    assert "no contingency named '7-5' (did you mean 7-5@7, 7-5@5?)" in r.stderr
    r = _ok(cli("simulate", "ieee11", "--contingency", lines, "--fault", "4:0.1"), 2)
    assert "give --fault or --contingency, not both" in r.stderr


def test_simulate_trips():
    r = _ok(run("simulate", "ieee11", "--fault", "7:0.0833", "--trip", "branch:7-5@clear", "--json"))
    s = json.loads(r.stdout)
    assert s["events"] == ["1 s fault 7", "1.0833 s clear_fault 7", "1.0833 s open 7-5"]
    r = _ok(cli("simulate", "ieee11", "--trip", "generator:G4@1.0", "--trip", "load:8_1@2", "--json"))
    s = json.loads(r.stdout)
    assert s["events"] == ["1 s trip_generator G4", "2 s trip_load 8_1"] and s["status"] == "ok"
    for bad, msg in (("branch:7-55@clear", "unknown branch '7-55'"),
                     ("unit:G4@1", "expected branch:NAME@T"),
                     ("generator:G4@soon", "must be a number of seconds or 'clear'")):
        r = _ok(cli("simulate", "ieee11", "--fault", "7:0.1", "--trip", bad), 2)
        assert msg in r.stderr, (bad, r.stderr)
    r = _ok(cli("simulate", "ieee11", "--trip", "generator:G4@clear"), 2)
    assert "@clear needs --fault" in r.stderr


def test_a_fault_never_cleared_is_incomplete(tmp_path):
    f = tmp_path / "never.yaml"
    f.write_text("contingencies:\n  - {name: held, events: [{t: 1.0, fault: {bus: '4', x: 0.2}}]}\n")
    r = _ok(run("simulate", "ieee11", "--contingency", f, "--t-end", "3", "--json"), 3)
    s = json.loads(r.stdout)
    assert s["status"] == "incomplete" and s["penalty"] is None and not s["fault_cleared"]
    assert "the fault at bus 4 is never cleared" in s["message"] and "never judged stable" in s["message"]
    assert "pfscreen: warning: held: the fault at bus 4 is never cleared" in r.stderr


def test_screen_ranks_and_stores(lines, tmp_path):
    out = tmp_path / "s.h5"
    r = _ok(run("screen", "ieee11", lines, "-q", "-o", out, "--json", "-j", "2"), 3)
    s = json.loads(r.stdout)
    rank = s["ranking"]
    assert [x["rank"] for x in rank] == list(range(1, 17))
    classes = [x["severity_class"] for x in rank]
    assert classes == sorted(classes, reverse=True)
    # the lines feeding G4 island it: its island overspeeds, the rest loses 60 MW: under-frequency
    top = {x["name"] for x in rank[:4]}
    assert top == {"10-11@10", "10-11@11", "11-8@11", "11-8@8"}
    assert all(x["criteria"]["frequency"] == "fail" for x in rank[:4]) and not s["all_secure"]
    with h5py.File(out) as h5:
        g = h5["ranking"]
        assert [n.decode() for n in g["name"][:4]] == [x["name"] for x in rank[:4]]
        assert list(g["rank"][:]) == list(range(1, 17))
        assert g["frequency_status"][0].decode() == "fail"
    from pfscreen.cli import render
    import io
    from rich.console import Console
    buf = io.StringIO()
    render.print_ranking(s, Console(file=buf, width=160))
    assert "ranking by severity (most severe first)" in buf.getvalue() and "frequency: bus" in buf.getvalue()


def test_screen_refuses_a_bad_event_list(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("contingencies:\n  - name: A\n    events:\n      - {t: 1.0, fault: 7}\n"
                 "      - {t: 1.1, clear_fault: true, open: ['7-5', '7-5']}\n")
    r = _ok(cli("screen", "ieee11", f, "-q"), 2)
    assert "contingencies[0].events[1].open[1]: A, event 2 (t = 1.1 s): branch '7-5' is already open" in r.stderr
