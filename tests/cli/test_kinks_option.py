"""``--kinks locate|step`` on simulate and screen: recorded in the result file, and
stepping over a crossed clip changes the run by a step error only."""

from __future__ import annotations

import json

import h5py

from tests.cli.support import cli, copy_case, edit, out_json


def _tight_clip_case(tmp_path):
    """The IEEEST reference case with the stabilizer's output clip at ±0.004 pu: crossed on
    every swing of a fault at bus 103."""
    raw, dyr = copy_case(tmp_path, "IEEEST")
    edit(dyr, "0.1  -0.1", "0.004  -0.004")
    return raw, dyr


def test_simulate_records_the_choice_and_agrees(tmp_path):
    raw, dyr = _tight_clip_case(tmp_path)
    metric = {}
    for k in ("locate", "step"):
        out = tmp_path / f"{k}.h5"
        r = cli("simulate", raw, "--dyr", dyr, "--fault", "103:0.1", "--kinks", k, "-o", out, "--json")
        assert r.exit_code == 0, r.output
        metric[k] = out_json(r)["metric"]
        with h5py.File(out) as f:
            assert json.loads(f.attrs["options"])["kinks"] == k
    assert metric["locate"] != metric["step"]                     # the clips were crossed
    assert abs(metric["locate"] - metric["step"]) <= 0.02 * abs(metric["locate"]) + 1e-9


def test_screen_takes_it_and_refuses_others(tmp_path):
    raw, dyr = _tight_clip_case(tmp_path)
    faults = tmp_path / "f.yaml"
    faults.write_text("contingencies:\n  - {bus: 103, duration: 0.1, threshold: 10.0}\n")
    out = tmp_path / "s.h5"
    r = cli("screen", raw, faults, "--dyr", dyr, "--kinks", "step", "-j", 1, "-q", "-o", out)
    assert r.exit_code == 0, r.output
    with h5py.File(out) as f:
        assert json.loads(f.attrs["options"])["kinks"] == "step"
    r = cli("screen", raw, faults, "--dyr", dyr, "--kinks", "skip", "-j", 1, "-q")
    assert r.exit_code == 2 and "--kinks" in r.output
