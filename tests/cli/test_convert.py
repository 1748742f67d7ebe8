"""pfscreen convert: the same case as a pfscreen YAML file. It reads back to an identical
case (every field but provenance) and a fault simulation of the converted file gives
arrays identical to the bit to those of the RAW + DYR case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pfscreen.io.cases import CaseOptions, open_case
from pfscreen.io.yaml_write import case_to_yaml, first_difference, fnum, mw_exact
from pfscreen.studies.simulate import Fault, Simulator
from tests.cli.support import REF_CASES, assert_error, cli, copy_case, ref, shared_case

ARRAYS = ("t", "delta", "omega", "v", "theta", "p_branch", "pm", "efd")


def _convert(tmp_path, case_arg, *opts, name="case.yaml"):
    out = tmp_path / name
    r = cli("convert", case_arg, *opts, "-o", out)
    assert r.exit_code == 0, r.output
    assert "read back and checked: the same case" in r.stdout
    return out


def _identical_runs(a, b, bus, duration=0.1, t_end=3.0):
    ra = Simulator(a).run(Fault(bus, duration), t_end=t_end)
    rb = Simulator(b).run(Fault(bus, duration), t_end=t_end)
    assert ra.status == rb.status
    for k in ARRAYS:
        x, y = getattr(ra, k), getattr(rb, k)
        assert x.shape == y.shape and np.array_equal(x, y), k
    assert ra.metric == rb.metric
    return ra


@pytest.mark.parametrize("name", REF_CASES)
def test_reference_cases_round_trip_and_simulate_identically(tmp_path, name):
    raw, dyr = ref(name)
    out = _convert(tmp_path, raw, "--dyr", dyr)
    a, _ = open_case(raw, CaseOptions(dyr=(str(dyr),)))
    b, _ = open_case(out)
    assert first_difference(a, b) is None
    res = _identical_runs(a, b, a.loads[0].bus if a.loads else a.buses[-1].id)
    assert res.status == "ok"


def test_ieee14_round_trip_and_simulation(tmp_path):
    raw = shared_case("ieee14/ieee14.raw")
    dyr = raw.with_suffix(".dyr")
    out = _convert(tmp_path, raw, "--dyr", dyr, "--unsupported", "drop", "--loads", "z/i")
    a, _ = open_case(raw, CaseOptions(dyr=(str(dyr),), unsupported="drop", loads="z/i"))
    b, _ = open_case(out)
    assert first_difference(a, b) is None and b.load_model.spec == "z/i"
    assert [d.model for d in b.dropped] == ["TOGGLE", "TOGGLE"]
    _identical_runs(a, b, 4)


def test_wecc240_and_activsg2000_round_trip(tmp_path):
    """Large cases: netted renewables (some values only in pu), star buses, switched
    shunts, widened-limit policy, every model with its parameters."""
    for raw, dyr, opts in (("wecc240/240busWECC_2018_PSS_fixedshunt.raw", "240busWECC_2018_PSS_mod.dyr",
                            CaseOptions(unsupported="drop", net_as="i")),
                           ("activsg2000/ACTIVSg2000.RAW", "ACTIVSg2000_dynamics.dyr",
                            CaseOptions(unsupported="drop", init_limits="extend"))):
        raw = shared_case(raw)
        a, _ = open_case(raw, CaseOptions(dyr=(str(raw.with_name(dyr)),), **{
            k: getattr(opts, k) for k in ("unsupported", "net_as", "init_limits")}))
        out = _convert(tmp_path, raw, "--dyr", raw.with_name(dyr), "--unsupported", "drop",
                       *(["--net-as", opts.net_as] if opts.net_as else []),
                       *(["--init-limits", opts.init_limits] if opts.init_limits else []), name=raw.stem + ".yaml")
        b, _ = open_case(out)
        assert first_difference(a, b) is None


def test_three_winding_transformers_and_switched_shunts(tmp_path):
    from tests.psse_support import EDGE
    raw = EDGE / "correct__powermodels__three_winding_test_2.raw"
    out = _convert(tmp_path, raw)
    a, _ = open_case(raw)
    b, _ = open_case(out)
    assert first_difference(a, b) is None
    assert any(bus.label.endswith("/star") for bus in b.buses) and any(br.kind == "winding" for br in b.branches)


def test_yaml_and_overlay_cases_convert_too(tmp_path):
    a, _ = open_case("ieee11")
    b, _ = open_case(_convert(tmp_path, "ieee11"))
    assert first_difference(a, b) is None and b.gains() == a.gains()


def test_no_silent_overwrite(tmp_path):
    raw, dyr = copy_case(tmp_path, "GENROU")
    out = _convert(tmp_path, raw, "--dyr", dyr)
    before = out.read_text()
    assert_error(cli("convert", raw, "--dyr", dyr, "-o", out), r"case\.yaml: file exists; pass --overwrite")
    assert out.read_text() == before
    assert cli("convert", raw, "--dyr", dyr, "-o", out, "--overwrite", "--loads", "z").exit_code == 0
    assert 'load_model: "z"' in out.read_text()
    assert_error(cli("convert", raw, "--dyr", dyr, "-o", dyr, "--overwrite"), r"is one of this run's inputs")
    assert_error(cli("convert", raw, "--dyr", dyr, "-o", tmp_path), r"is a directory")
    assert_error(cli("convert", raw, "--dyr", dyr), r"-o")


def test_refuses_what_a_yaml_case_cannot_hold(tmp_path):
    from tests.psse_support import EDGE
    r = cli("convert", EDGE / "correct__powermodels__parser_test_a.raw", "-o", tmp_path / "x.yaml")
    assert_error(r, r"no generators")
    assert not (tmp_path / "x.yaml").exists()


def test_numbers_and_powers_read_back_exactly():
    import yaml
    for v in (0.1, 1e-05, -2.5e-300, 5e-324, 1e22, 123456789.125, -0.0, 3.0, math.inf, -math.inf):
        text = fnum(v)
        back = yaml.safe_load(f"x: {text}")["x"]
        assert isinstance(back, float) and (back == v) and math.copysign(1, back) == math.copysign(1, v), text
    rng = np.random.default_rng(1)
    for v in rng.normal(0, 3, 2000):
        for base in (100.0, 1000.0, 37.5):
            m = mw_exact(float(v), base)
            assert m is None or m / base == v


def test_writer_covers_every_field():
    """Every field of the case model is written where it differs from the default."""
    from pfscreen.case.model import Branch, Bus, Case, Device, Dropped, Generator, Load, LoadModel, Monitor, Shunt
    from pfscreen.io.cases import parse_case_text
    mach = Device("GENCLS", {"H": 3.0, "D": 0.5})
    case = Case("every", (Bus(1, "A", 20.0, "slack", 1.01, 0.0, 2, 3, 4, "one"), Bus(2, "B", 20.0, "pq", 0.99, -1.5)),
                (Branch("1-2_x", 1, 2, 0.01, 0.1, 0.02, 0.001, 0.002, 0.003, 0.004, 1.02, 3.0, 0.98, -2.0, 0.0005,
                        -0.01, "transformer", True, "x", 150.0),),
                (Generator("1_1", 1, "1", "slack", 0.5, 0.1, 1.01, 2, 3.0, -2.0, 4.0, 0.0, 60.0, 120.0, 0.001,
                           0.2, True, mach, feedback=()),
                 Generator("2_g", 2, "g", "pq", 0.2, 0.05, 1.0, None, 1.0, -1.0, mbase=50.0, machine=mach,
                           governor=Device("TGOV1", {"R": 0.05, "T1": 0.5, "VMAX": 1.2, "VMIN": 0.0, "T2": 1.0,
                                                     "T3": 5.0, "Dt": 0.0}),
                           feedback=(Monitor("1-2_x", 2, 0.25),))),
                (Load("2_1", 2, 0.5, 0.1, 0.2, 0.03, 0.1, -0.02, "1", True, False, 5, 6),),
                (Shunt("2_sw1", 2, 0.01, 0.2, "sw1", False, "switched"),),
                "desc", 200.0, 50.0, load_model=LoadModel("p", "i", False, 0.6, 0.4), fault_time=0.5,
                fault_x=2e-4, dropped=(Dropped("REGCA1", 2, "9", "x.dyr:3", "netted"),), init_limits="extend")
    back = parse_case_text(case_to_yaml(case), "every.yaml")
    assert first_difference(case, back) is None
