"""A YAML case that points at PSS/E files and adds what they lack: the paper's feedback
gains, load model, unsupported-model treatment, init policy, model substitutions,
metric and fault settings. Paths relative to the YAML; errors name file, line, field."""

from __future__ import annotations

import json

import h5py
import pytest

from pfscreen.case.model import LoadModel
from pfscreen.io.cases import CaseOptions, open_case
from pfscreen.io.yaml_write import first_difference, without_provenance
from tests.cli.support import FAULTS, assert_error, cli, copy_case, edit, out_json

OVERLAY = """name: three-bus
psse: {raw: ThreeBusMulti.raw, dyr: ThreeBus_TGOV1.dyr}
loads: i/z
init_limits: error
feedback:
  "102_1":
    - {branch: 102-103_1, at_bus: 102, gain: 0.2}
    - {branch: 101-102_1, at_bus: 102}
metric: {alpha: 500, T: 4}
fault: {x: 2.0e-4}
"""


@pytest.fixture
def overlay(tmp_path):
    copy_case(tmp_path, "TGOV1")
    p = tmp_path / "case.yaml"
    p.write_text(OVERLAY)
    return p


def _write(path, old, new):
    text = path.read_text()
    assert old in text, old
    bad = path.with_name("bad.yaml")
    bad.write_text(text.replace(old, new, 1))
    return bad


def test_overlay_reads_psse_files_and_adds_the_feedback(overlay):
    case, warnings = open_case(overlay)
    assert case.name == "three-bus" and case.gains() == {"102_1/102-103_1": 0.2, "102_1/101-102_1": 0.0}
    assert case.metric.alpha == 500 and case.metric.T == 4 and case.fault_x == 2e-4
    assert case.load_model == LoadModel("i", "z", False)
    assert [f.rsplit("/", 1)[1] for f, _ in case.sources] == ["case.yaml", "ThreeBusMulti.raw", "ThreeBus_TGOV1.dyr"]
    assert case.text == overlay.read_text() and case.file == str(overlay)
    r = cli("simulate", overlay, "--fault", "103:0.1", "--gains", _gains(overlay), "--json")
    assert r.exit_code == 0, r.output
    assert out_json(r)["gains"] == {"102_1/102-103_1": 0.5, "102_1/101-102_1": 0.0}


def _gains(overlay):
    g = overlay.with_name("g.yaml")
    g.write_text("gains: {102_1/102-103_1: 0.5}\n")
    return g


def test_gains_change_the_run(overlay):
    a = out_json(cli("simulate", overlay, "--fault", "103:0.1", "--json"))
    b = out_json(cli("simulate", overlay, "--fault", "103:0.1", "--json", "--gains", _gains(overlay)))
    assert a["metric"] != b["metric"]


def test_command_line_overrides_the_overlay(overlay):
    case, _ = open_case(overlay, CaseOptions(loads="z", init_limits="extend"))
    assert case.load_model.spec == "z" and case.init_limits == "extend"
    assert_error(cli("simulate", overlay, "--dyr", overlay.with_name("ThreeBus_TGOV1.dyr")), r"--dyr")


def test_settings_and_several_dyr_files(overlay, tmp_path):
    dyr = tmp_path / "ThreeBus_TGOV1.dyr"
    lines = dyr.read_text().splitlines(keepends=True)
    (tmp_path / "m.dyr").write_text("".join(lines[:4]))
    (tmp_path / "c.dyr").write_text("".join(lines[4:]))
    p = _write(overlay, "dyr: ThreeBus_TGOV1.dyr", "dyr: [m.dyr, c.dyr]")
    p.write_text(p.read_text().replace("loads: i/z", "loads: {model: p/z, v_low_p: 0.6}")
                 .replace("init_limits: error", "init_limits: extend\nunsupported: drop\nnet_as: i"))
    a, _ = open_case(overlay)
    b, _ = open_case(p)
    assert [f.rsplit("/", 1)[1] for f, _ in b.sources][2:] == ["m.dyr", "c.dyr"]
    assert b.load_model == LoadModel("p", "z", False, 0.6, 0.5) and b.init_limits == "extend"
    assert without_provenance(b).generators == without_provenance(a).generators


IEESGO = "{model: IEESGO, params: {T1: 0.1, T2: 0.0, T3: 0.3, T4: 0.1, T5: 5.0, T6: 0.5, K1: %s, K2: 0.5, K3: 0.5, " \
         "PMAX: 1.2, PMIN: 0.0%s}}"


def test_substitution_by_model(tmp_path):
    copy_case(tmp_path, "TGOV1")
    base = tmp_path / "case.yaml"
    base.write_text(OVERLAY + f"substitute:\n  TGOV1: {IEESGO % (20.0, '')}\n")
    case, warnings = open_case(base)
    g = case.generators[case.generator_index()["102_1"]]
    assert g.governor.model == "IEESGO" and g.governor.params["K1"] == 20.0
    subs = [d for d in case.dropped if d.treatment.startswith("substituted")]
    assert [(d.model, d.bus, d.id) for d in subs] == [("TGOV1", 102, "1")]
    assert subs[0].treatment == f"substituted by IEESGO ({base}:12)" and subs[0].source.endswith("TGOV1.dyr:5")
    assert any("read as another model" in w for w in warnings)
    r = cli("simulate", base, "--fault", "103:0.05", "-o", tmp_path / "s.h5")
    assert r.exit_code == 0, r.output
    assert "TGOV1 bus 102 id '1'" in r.stderr and "substituted by IEESGO" in r.stderr
    with h5py.File(tmp_path / "s.h5") as f:
        d = json.loads(f.attrs["case_dropped"])
        assert [x["treatment"] for x in d] == [subs[0].treatment]
        assert [s["file"].rsplit("/", 1)[1] for s in json.loads(f.attrs["case_sources"])] == \
            ["case.yaml", "ThreeBusMulti.raw", "ThreeBus_TGOV1.dyr"]
    assert_error(cli("info", _write(base, "TGOV1: {model: IEESGO", "TGOV1: {model: TGOV1")),
                 r"bad\.yaml:12: substitute\.TGOV1\.model: substitutes TGOV1 by itself")
    assert_error(cli("info", _write(base, "PMIN: 0.0}", "PMIN: 0.0, R: 1}")),
                 r"substitute\.TGOV1\.params\.R: not a parameter of IEESGO \(its parameters: T1, T2")


def test_a_units_own_rule_wins(tmp_path):
    raw, dyr = copy_case(tmp_path, "TGOV1")
    dyr.write_text(dyr.read_text() + "    101 'TGOV1'  1   0.05  0.2  1.2  0.1  0.3  0.8  0 /\n")
    p = tmp_path / "case.yaml"
    p.write_text(OVERLAY + f'substitute:\n  TGOV1: {IEESGO % (20.0, "")}\n'
                           f'  "102_1":\n    TGOV1: {IEESGO % (25.0, "")}\n')
    case, _ = open_case(p)
    k1 = {g.name: g.governor.params["K1"] for g in case.generators}
    assert k1 == {"101_1": 20.0, "102_1": 25.0}
    assert sorted(d.treatment for d in case.dropped) == [f"substituted by IEESGO ({p}:12)",
                                                          f"substituted by IEESGO ({p}:14)"]
    # a model-wide rule that every record escapes is an error too
    dyr.write_text("".join(dyr.read_text().splitlines(keepends=True)[:-1]))
    assert_error(cli("info", p), r"case\.yaml:12: substitute\.TGOV1: no TGOV1 record for any unit",
                 r"taken by a unit's own rule")


def test_converted_overlay_is_the_same_case(overlay, tmp_path):
    out = tmp_path / "flat.yaml"
    r = cli("convert", overlay, "-o", out)
    assert r.exit_code == 0, r.output
    a, _ = open_case(overlay)
    b, _ = open_case(out)
    assert first_difference(a, b) is None and b.gains() == a.gains()


@pytest.mark.parametrize("old,new,where,what", [
    ('"102_1":\n', "102_1:\n", r"feedback\.1021", r"write the name in quotes"),
    ('"102_1":\n', '"103_1":\n', r"feedback\.103_1", r"unknown generator '103_1'"),
    ("branch: 102-103_1", "branch: 102-104_1", r"feedback\.102_1\[0\]\.branch", r"unknown branch '102-104_1'"),
    ("at_bus: 102, gain", "at_bus: 101, gain", r"feedback\.102_1\[0\]\.at_bus", r"bus 101 is not an end"),
    ("at_bus: 102, gain", "at_bus: 7, gain", r"feedback\.102_1\[0\]\.at_bus", r"unknown bus 7"),
    ("gain: 0.2", "gain: lots", r"feedback\.102_1\[0\]\.gain", r"expected a number"),
    ("{branch: 101-102_1, at_bus: 102}", "{branch: 102-103_1, at_bus: 102}", r"feedback\.102_1\[1\]\.branch",
     r"monitored twice"),
    ("raw: ThreeBusMulti.raw", "raw: nothere.raw", r"psse\.raw", r"no such file"),
    ("raw: ThreeBusMulti.raw, ", "", r"psse\.raw", r"missing required field"),
    ("dyr: ThreeBus_TGOV1.dyr", "dyr: [ThreeBus_TGOV1.dyr, 3]", r"psse\.dyr\[1\]", r"expected a file name"),
    ("loads: i/z", "loads: zip", r"loads", r"expected z, i, p, raw or P/Q"),
    ("init_limits: error", "init_limits: loose", r"init_limits", r"must be one of error, extend"),
    ("init_limits: error", "unsupported: maybe", r"unsupported", r"must be one of error, drop"),
    ("init_limits: error", "net_as: z", r"net_as", r"must be one of p, i"),
    ("metric: {alpha: 500, T: 4}", "metric: {alpha: 500, T: -4}", r"metric\.T", r"must be positive"),
    ("fault: {x: 2.0e-4}", "faults: {x: 2.0e-4}", r"faults", r"unknown field"),
    ("fault: {x: 2.0e-4}", "substitute:\n  GGOV1: {model: TGOV1, params: {R: 0.05, T1: 0.2, VMAX: 1.2, VMIN: 0, "
     "T2: 0.3, T3: 0.8}}", r"substitute\.GGOV1", r"no GGOV1 record for any unit"),
    ("fault: {x: 2.0e-4}", "substitute:\n  TGOV1: {model: SEXS, params: {TA_TB: 0.4, TB: 5, K: 20, TE: 1, "
     "EMIN: -5, EMAX: 5}}", r"substitute\.TGOV1",
     r"SEXS \(exciter model\) cannot take the place of TGOV1 \(governor model"),
    ("fault: {x: 2.0e-4}", "substitute:\n  TGOV1: {model: NOPE}", r"substitute\.TGOV1\.model", r"no model 'NOPE'"),
    ("fault: {x: 2.0e-4}", "substitute:\n  TGOV1: {model: TGOV1X}", r"substitute\.TGOV1\.model", r"no model"),
    ("fault: {x: 2.0e-4}", "substitute:\n  TGOV1: {model: IEESGO, params: {T1: -1}}",
     r"substitute\.TGOV1\.params\.T2", r"missing required field"),
    ("fault: {x: 2.0e-4}", f"substitute:\n  \"103_1\": {{TGOV1: {IEESGO % (20.0, '')}}}", r"substitute\.103_1",
     r"no TGOV1 record for unit 103_1"),
])
def test_errors_name_file_line_and_field(overlay, old, new, where, what):
    bad = _write(overlay, old, new)
    r = cli("simulate", bad, "--fault", "103:0.1")
    msg = assert_error(r, rf"bad\.yaml:\d+: {where}", what)
    assert str(bad) in msg


def test_feedback_needs_a_governor(tmp_path):
    copy_case(tmp_path, "SEXS")
    p = tmp_path / "case.yaml"
    p.write_text('psse: {raw: ThreeBusMulti.raw, dyr: ThreeBus_SEXS.dyr}\n'
                 'feedback: {"102_1": [{branch: 102-103_1, at_bus: 102}]}\n')
    assert_error(cli("info", p), r"case\.yaml:2: feedback\.102_1: the paper's feedback acts on a governor")


def test_screen_with_an_overlay(overlay, tmp_path):
    faults = tmp_path / "f.yaml"
    faults.write_text(FAULTS)
    out = tmp_path / "s.h5"
    r = cli("screen", overlay, faults, "-j", "1", "-q", "-o", out, "--json")
    assert r.exit_code in (0, 3), r.output
    with h5py.File(out) as f:
        assert f.attrs["case_text"] == overlay.read_text()
        assert len(json.loads(f.attrs["case_sources"])) == 3


def test_optimize_and_sweep_with_an_overlay(overlay, tmp_path):
    faults = tmp_path / "f.yaml"
    faults.write_text("defaults: {duration: 0.15, threshold: 0.0001}\ncontingencies:\n  - {buses: [103]}\n")
    opt = tmp_path / "opt.h5"
    r = cli("optimize", overlay, faults, "-j", "1", "-q", "-o", opt, "--max-simulations", "200", "--json")
    assert r.exit_code in (0, 3), r.output
    assert set(out_json(r)["gains"]) == {"102_1/102-103_1", "102_1/101-102_1"}
    assert (tmp_path / "opt.gains.yaml").exists()
    sw = tmp_path / "sw.h5"
    r = cli("sweep-load", overlay, faults, "--scales", "0.9:1.0:0.1", "-j", "1", "-q", "-o", sw,
            "--max-simulations", "200", "--json")
    assert r.exit_code in (0, 3), r.output
    for out in (opt, sw):
        with h5py.File(out) as f:
            assert [s["file"].rsplit("/", 1)[1] for s in json.loads(f.attrs["case_sources"])] == \
                ["case.yaml", "ThreeBusMulti.raw", "ThreeBus_TGOV1.dyr"]
            assert json.loads(f.attrs["init_notes"]) == [] and json.loads(f.attrs["case_dropped"]) == []
    raw = tmp_path / "ThreeBusMulti.raw"
    assert_error(cli("sweep-load", raw, faults, "--dyr", tmp_path / "ThreeBus_TGOV1.dyr", "--scales", "0.9:1:0.1"),
                 r"no gains to optimize", r"overlay")


def test_sweep_records_each_scales_widened_limits(overlay, tmp_path):
    edit(tmp_path / "ThreeBus_TGOV1.dyr", "0.05  0.2  1.2  0.1", "0.05  0.2  0.8  0.1")
    faults = tmp_path / "f.yaml"
    faults.write_text("defaults: {duration: 0.1, threshold: 0.1}\ncontingencies:\n  - {buses: [103]}\n")
    sw = tmp_path / "sw.h5"
    args = ("sweep-load", overlay, faults, "--scales", "0.9:1.0:0.1", "-j", "1", "-q", "-o", sw, "--json")
    r = cli(*args)                                       # the sweep stops at its first scale
    assert r.exit_code == 3 and "no valid operating point at scale 0.9" in out_json(r)["stopped"]
    assert "--init-limits extend would widen VMAX" in out_json(r)["scales"][0]["message"]
    sw.unlink()
    r = cli(*args, "--init-limits", "extend")
    assert r.exit_code in (0, 3), r.output
    scales = out_json(r)["scales"]
    new = [s["init_notes"][0]["new"] for s in scales]
    assert len(new) == 2 and new[0] < new[1]             # more dispatch, a wider VMAX
    assert r.stderr.count("init_limits = extend widened 1 limit(s)") == 2
    with h5py.File(sw) as f:
        work = [json.loads(v)["record"]["init_notes"] for _, v in sorted(f["work"].attrs.items())]
        assert [w[0]["new"] for w in work] == new
