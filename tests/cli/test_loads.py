"""--loads MODEL: what each RAW load part becomes in the time domain, with the documented
default i/z for RAW cases (constant current P, constant admittance Q) and z for YAML
cases. The checks read the engine's load arrays, so swapping P and Q fails them."""

from __future__ import annotations

import json

import h5py
import pytest

from pfscreen.case.model import LoadModel
from pfscreen.engine.system import System
from pfscreen.io.cases import CaseOptions, open_case
from tests.cli.support import cli, copy_case, edit, out_json, ref

RAW, DYR = ref("GENROU")


def _system(loads=None, raw=RAW):
    case, _ = open_case(raw, CaseOptions(dyr=(str(DYR),), loads=loads))
    return case, System(case)


def _parts(sysm, k):
    """(admittance y, current i, power s) of load k, load convention, pu."""
    return sysm.load_y[k], sysm.load_i[k], sysm.load_s[k]


def test_default_for_raw_cases_is_i_z():
    """Bus 103: 250 MW + 30 Mvar constant power in the RAW. Default: P constant current
    (250/100/V at the solved V), Q constant admittance (0.3/V²)."""
    case, sysm = _system()
    assert case.load_model == LoadModel("i", "z", False)
    k = [ld.name for ld in case.loads].index("103_1")
    v = abs(sysm.pf.V[case.bus_index()[103]])
    y, i, s = _parts(sysm, k)
    assert i == pytest.approx(complex(2.5 / v, 0.0), rel=1e-12)       # P as constant current
    assert y == pytest.approx(complex(0.0, 0.3 / v ** 2), rel=1e-12)   # Q as constant admittance
    assert s == 0
    assert y.real == 0.0 and i.imag == 0.0                              # not the other way round


@pytest.mark.parametrize("spec,expect", [
    ("z", lambda v: (complex(2.5, 0.3) / v ** 2, 0, 0)),
    ("i", lambda v: (0, complex(2.5, 0.3) / v, 0)),
    ("p", lambda v: (0, 0, complex(2.5, 0.3))),
    ("raw", lambda v: (0, 0, complex(2.5, 0.3))),
    ("z/i", lambda v: (complex(2.5 / v ** 2, 0), complex(0, 0.3 / v), 0)),
    ("p/z", lambda v: (complex(0, 0.3 / v ** 2), 0, complex(2.5, 0))),
    ("i/p", lambda v: (0, complex(2.5 / v, 0), complex(0, 0.3))),
])
def test_each_load_model(spec, expect):
    case, sysm = _system(spec)
    assert case.load_model == LoadModel.parse(spec)
    k = [ld.name for ld in case.loads].index("103_1")
    v = abs(sysm.pf.V[case.bus_index()[103]])
    for got, want in zip(_parts(sysm, k), expect(v)):
        assert got == pytest.approx(want, rel=1e-12, abs=1e-15)


def test_zip_parts_stay_unless_z_or_i_converts_all(tmp_path):
    """A load with constant-current and admittance parts in the RAW: i/z and raw keep
    them as written; z (and i) turn the whole load at the solved voltage into one model."""
    raw, _ = copy_case(tmp_path, "GENROU")
    edit(raw, "250.000,    30.000,     0.000,     0.000,     0.000,     0.000",
         "200.000,    30.000,    40.000,     5.000,    10.000,    -2.000")
    for spec in ("i/z", "raw", "z", "i"):
        case, sysm = _system(spec, raw)
        k = [ld.name for ld in case.loads].index("103_1")
        v = abs(sysm.pf.V[case.bus_index()[103]])
        ip, yp = complex(0.4, 0.05), complex(0.1, 0.02)          # RAW YQ = -2 Mvar: inductive, Q > 0 consumed
        total = complex(2.0, 0.3) + ip * v + yp * v * v
        y, i, s = _parts(sysm, k)
        if spec == "z":
            assert (y, i, s) == (pytest.approx(total / v ** 2, rel=1e-12), 0, 0)
        elif spec == "i":
            assert (y, i, s) == (0, pytest.approx(total / v, rel=1e-12), 0)
        elif spec == "raw":
            assert (y, i, s) == (pytest.approx(yp), pytest.approx(ip), pytest.approx(complex(2.0, 0.3)))
        else:
            assert y == pytest.approx(yp + complex(0, 0.3) / v ** 2, rel=1e-12)
            assert i == pytest.approx(ip + complex(2.0, 0) / v, rel=1e-12)
            assert s == 0


def test_yaml_cases_keep_z_and_take_the_option():
    case, _ = open_case("smoke")
    assert case.load_model.spec == "z"
    case, _ = open_case("smoke", CaseOptions(loads="i/z"))
    assert case.load_model == LoadModel("i", "z", False)


def test_the_option_on_the_command_line_and_in_the_result_file(tmp_path):
    penalties = {}
    for spec in ("i/z", "z", "i"):
        out = tmp_path / f"{spec.replace('/', '_')}.h5"
        args = ["simulate", RAW, "--dyr", DYR, "--fault", "103:0.1", "-o", out, "--json"]
        r = cli(*args, *(["--loads", spec] if spec != "i/z" else []))
        assert r.exit_code == 0, r.output
        s = out_json(r)
        assert s["load_model"] == spec
        penalties[spec] = s["metric"]
        with h5py.File(out) as f:
            assert json.loads(f.attrs["case_load_model"])["spec"] == spec
    assert len(set(penalties.values())) == 3          # the load model changes the dynamics
