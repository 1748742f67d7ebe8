"""RAW + DYR cases on the command line: every case option (--dyr, --loads, --unsupported,
--unsupported-network, --net-as, --init-limits), its errors (exit 2 naming file, line and
field) and what the result files record (sources with SHA-256, dropped records, init
notes) and --resume checks."""

from __future__ import annotations

import hashlib
import json

import h5py
import pytest

from pfscreen.io.cases import CaseOptions, open_case
from pfscreen.io.yaml_write import same_case
from tests.cli.support import FAULTS, assert_error, cli, copy_case, edit, out_json, ref
from tests.psse_support import EDGE

GENROU = ref("GENROU")
TGOV1 = ref("TGOV1")


def test_simulate_raw_with_dyr_records_sources(tmp_path):
    raw, dyr = GENROU
    out = tmp_path / "sim.h5"
    r = cli("simulate", raw, "--dyr", dyr, "--fault", "103:0.05",  "-o", out, "--json")
    assert r.exit_code == 0, r.output
    s = out_json(r)
    assert s["status"] == "ok" and s["load_model"] == "i/z" and s["dropped"] == [] and s["init_notes"] == []
    want = [{"file": str(p), "sha256": hashlib.sha256(p.read_bytes()).hexdigest()} for p in (raw, dyr)]
    assert s["case_sources"] == want
    with h5py.File(out) as f:
        assert json.loads(f.attrs["case_sources"]) == want
        assert json.loads(f.attrs["case_dropped"]) == [] and json.loads(f.attrs["init_notes"]) == []
        assert json.loads(f.attrs["case_load_model"])["spec"] == "i/z"
        assert f.attrs["case_init_limits"] == "error"


def test_raw_without_dyr_is_refused_by_simulating_commands(tmp_path):
    raw, _ = GENROU
    assert_error(cli("simulate", raw, "--fault", "103:0.1"), r"no dynamic models", r"--dyr FILE")
    (tmp_path / "f.yaml").write_text(FAULTS)
    assert_error(cli("screen", raw, tmp_path / "f.yaml"), r"--dyr FILE")


def test_case_options_that_do_not_apply(tmp_path):
    raw, dyr = GENROU
    assert_error(cli("simulate", "smoke", "--dyr", dyr), r"--dyr goes with a PSS/E RAW file")
    assert_error(cli("simulate", "smoke", "--unsupported", "drop"), r"smoke\.yaml: --unsupported: ",
                 "applies to PSS/E files")
    assert_error(cli("simulate", "smoke", "--net-as", "i"), r"--net-as")
    assert_error(cli("simulate", tmp_path / "nothere.raw", "--dyr", dyr), r"nothere\.raw: file not found")
    assert_error(cli("simulate", raw, "--dyr", tmp_path / "no.dyr"), r"no\.dyr: file not found")


@pytest.mark.parametrize("opt,bad,pattern", [("--loads", "q", r"--loads.*expected z, i, p, raw or P/Q"),
                                             ("--loads", "i/q", r"--loads"),
                                             ("--unsupported", "keep", r"--unsupported"),
                                             ("--unsupported-network", "yes", r"--unsupported-network"),
                                             ("--net-as", "z", r"--net-as"),
                                             ("--init-limits", "widen", r"--init-limits")])
def test_bad_option_values(opt, bad, pattern):
    raw, dyr = GENROU
    assert_error(cli("simulate", raw, "--dyr", dyr, opt, bad), pattern)


def test_unsupported_models_error_then_drop(tmp_path):
    raw, dyr = copy_case(tmp_path, "SEXS")
    text = dyr.read_text() + "    102 'REECA1' 1  1 2 3 /\n    102 'FOO' 1  1 2 /\n"
    dyr.write_text(text)
    n = len(text.splitlines())
    msg = assert_error(cli("simulate", raw, "--dyr", dyr, "--fault", "103:0.05"),
                       rf"ThreeBus_SEXS\.dyr:{n - 1}: DYR data", r"REECA1 bus 102 id '1' line \d+",
                       rf"FOO bus 102 id '1' line {n}", r"--unsupported drop")
    assert "2 record(s)" in msg
    r = cli("simulate", raw, "--dyr", dyr, "--unsupported", "drop", "--fault", "103:0.05", 
            "-o", tmp_path / "s.h5")
    assert r.exit_code == 0, r.output
    assert "REECA1 bus 102 id '1'" in r.stderr and "dropped: the unit runs without this controller" in r.stderr
    with h5py.File(tmp_path / "s.h5") as f:
        d = json.loads(f.attrs["case_dropped"])
        assert [(x["model"], x["bus"], x["source"].rsplit(":", 1)[1]) for x in d] == \
            [("REECA1", 102, str(n - 1)), ("FOO", 102, str(n))]
        assert json.loads(f.attrs["options"])["unsupported"] == "drop"


def test_net_as_current_or_power(tmp_path):
    """A unit without a machine record is netted as -(P + jQ), constant power by default
    or constant current (at its stored voltage) with --net-as i; info lists it."""
    raw, dyr = copy_case(tmp_path, "GENROU")
    lines = dyr.read_text().splitlines()
    dyr.write_text(lines[0] + "\n")                                # GENCLS at 101 only: 102_1 has no machine
    assert_error(cli("info", raw, "--dyr", dyr), r"without a DYR machine record: 102_1")
    for net, part in (("p", "p"), ("i", "ip")):
        case, _ = open_case(raw, CaseOptions(dyr=(str(dyr),), unsupported="drop", net_as=net))
        ld = next(ld for ld in case.loads if ld.name == "102_1/netted")
        vm = next(b.vm for b in case.buses if b.id == 102)
        assert getattr(ld, part) == pytest.approx(-1.0 / (vm if net == "i" else 1.0), rel=1e-12)
        assert (ld.ip, ld.iq) == (0.0, 0.0) if net == "p" else (ld.p, ld.q) == (0.0, 0.0)
        r = cli("info", raw, "--dyr", dyr, "--unsupported", "drop", "--net-as", net, "--json")
        assert r.exit_code == 0, r.output
        u = out_json(r)["unsupported"]
        assert [(x["model"], x["bus"], x["id"]) for x in u] == [("(none)", 102, "1")]
        how = "constant power" if net == "p" else "constant current"
        assert f"netted as a negative {how} load 102_1/netted" in u[0]["treatment"]


def test_unsupported_network_devices():
    hvdc = EDGE / "correct__powermodels__two-terminal-hvdc_test.raw"
    assert_error(cli("info", hvdc), r"two-terminal-hvdc_test\.raw:\d+: two-terminal dc data",
                 r"--unsupported-network drop")
    r = cli("info", hvdc, "--unsupported-network", "drop", "--json")
    s = out_json(r)
    assert [d["device"] for d in s["dropped_network"]] == ["two-terminal dc"]
    assert r.exit_code in (0, 2) and "Traceback" not in r.output


def test_several_dyr_files_are_read_together(tmp_path):
    raw, dyr = copy_case(tmp_path, "SEXS")
    lines = dyr.read_text().splitlines(keepends=True)
    (tmp_path / "machines.dyr").write_text("".join(lines[:4]))
    (tmp_path / "exciters.dyr").write_text("".join(lines[4:]))
    whole, _ = open_case(raw, CaseOptions(dyr=(str(dyr),)))
    split, _ = open_case(raw, CaseOptions(dyr=(str(tmp_path / "machines.dyr"), str(tmp_path / "exciters.dyr"))))
    assert same_case(whole, split)
    assert [f for f, _ in split.sources][1:] == [str(tmp_path / "machines.dyr"), str(tmp_path / "exciters.dyr")]
    # the same unit's exciter in both files: an error naming the second record
    assert_error(cli("simulate", raw, "--dyr", dyr, "--dyr", tmp_path / "exciters.dyr"),
                 r"exciters\.dyr:1: SEXS bus 102 id '1'", r"a second exciter record for unit 102_1")


def test_init_limits_error_and_extend(tmp_path):
    """TGOV1's VMAX below the unit's dispatch: refused with the limit named, or (extend)
    widened to 105 % of the value needed, printed, and stored in the result file."""
    raw, dyr = copy_case(tmp_path, "TGOV1")
    edit(dyr, "0.05  0.2  1.2  0.1", "0.05  0.2  0.9  0.1")
    msg = assert_error(cli("simulate", raw, "--dyr", dyr, "--fault", "103:0.05"),
                       r"ThreeBus_TGOV1\.dyr:5", r"102_1 \(TGOV1", r"--init-limits extend would widen VMAX")
    assert "cannot start at an equilibrium" in msg
    out = tmp_path / "s.h5"
    r = cli("simulate", raw, "--dyr", dyr, "--init-limits", "extend", "--fault", "103:0.05", 
            "-o", out, "--json")
    assert r.exit_code == 0, r.output
    notes = out_json(r)["init_notes"]
    assert [(n["generator"], n["model"], n["param"], n["old"]) for n in notes] == [("102_1", "TGOV1", "VMAX", 0.9)]
    assert notes[0]["new"] > 1.0 and notes[0]["source"].endswith("ThreeBus_TGOV1.dyr:5")
    assert "init_limits = extend widened 1 limit(s)" in r.stderr and "102_1 TGOV1 VMAX: 0.9 ->" in r.stderr
    with h5py.File(out) as f:
        assert json.loads(f.attrs["init_notes"]) == notes and f.attrs["case_init_limits"] == "extend"


def test_screen_resume_digest_covers_the_psse_files(tmp_path):
    raw, dyr = copy_case(tmp_path, "TGOV1")
    faults = tmp_path / "f.yaml"
    faults.write_text(FAULTS)
    out = tmp_path / "s.h5"
    r = cli("screen", raw, faults, "--dyr", dyr, "-j", "1", "-o", out, "-q")
    assert r.exit_code in (0, 3), r.output
    with h5py.File(out) as f:
        assert len(json.loads(f.attrs["case_sources"])) == 2
    assert cli("screen", raw, faults, "--dyr", dyr, "-j", "1", "-o", out, "-q", "--resume").exit_code in (0, 3)
    before = out.read_bytes()
    # another load model, or an edited DYR file (same path): another case, refused
    assert_error(cli("screen", raw, faults, "--dyr", dyr, "-j", "1", "-o", out, "-q", "--resume", "--loads", "z"),
                 r"cannot resume")
    edit(dyr, "0.05  0.2  1.2", "0.06  0.2  1.2")
    assert_error(cli("screen", raw, faults, "--dyr", dyr, "-j", "1", "-o", out, "-q", "--resume"),
                 r"cannot resume: the file was made from other inputs")
    assert out.read_bytes() == before
