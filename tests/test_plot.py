"""pfscreen plot: figure names per result kind, and clear errors (exit 2) for other files."""

from __future__ import annotations

import json
import sys

import h5py
import pytest
from click.testing import CliRunner

pytest.importorskip("matplotlib")

from pfscreen.cli import main  # noqa: E402
from pfscreen.plotting import plot_file  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def names(paths):
    return sorted(p.name for p in paths)


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "sim.h5"
    r = cli("simulate", "smoke", "--fault", "3:0.08", "-o", out, "--json")
    assert r.exit_code == 0, r.output
    return out


@pytest.fixture(scope="module")
def screened(tmp_path_factory):
    out = tmp_path_factory.mktemp("screen") / "scr.h5"
    r = cli("screen", "smoke", "smoke-faults", "--scan", "0.04:0.12:0.04", "--cct", "-o", out, "-q", "-j", 1,
            "--json")
    assert r.exit_code == 0, r.output
    return out


def test_simulate_file(simulated, tmp_path):
    files = plot_file(simulated, tmp_path)
    assert names(files) == ["speeds_fault_bus3_0.08s.png", "voltage_bus1_fault_bus3_0.08s.png"]
    for f in files:
        assert f.parent == tmp_path and f.read_bytes()[:8] == PNG


def test_simulate_cli_bus_prefix_json(simulated, tmp_path):
    r = cli("plot", simulated, "-o", tmp_path, "--bus", 3, "--prefix", "fig4_", "--json")
    assert r.exit_code == 0, r.output
    got = json.loads(r.output)["files"]
    assert sorted(p.rsplit("/", 1)[-1] for p in got) == ["fig4_speeds_fault_bus3_0.08s.png",
                                                         "fig4_voltage_bus3_fault_bus3_0.08s.png"]
    r = cli("plot", simulated, "-o", tmp_path, "--bus", 99)
    assert r.exit_code == 2 and "no bus 99" in r.output


def test_screen_file_with_scan(screened, tmp_path):
    r = cli("plot", screened, "-o", tmp_path)
    assert r.exit_code == 0, r.output
    listed = sorted(line.rsplit("/", 1)[-1] for line in r.output.split())
    assert listed == ["cct_by_contingency.png", "penalties_by_contingency.png",
                      "penalty_vs_duration_bus1.png", "penalty_vs_duration_bus3.png"]
    assert all((tmp_path / n).read_bytes()[:8] == PNG for n in listed)


def test_non_pfscreen_hdf5_exit_2(tmp_path):
    f = tmp_path / "other.h5"
    with h5py.File(f, "w") as h5:
        h5["x"] = [1, 2, 3]
    r = cli("plot", f, "-o", tmp_path)
    assert r.exit_code == 2
    assert "not a pfscreen result file" in r.output and "Traceback" not in r.output
    assert not list(tmp_path.glob("*.png"))


@pytest.mark.parametrize("content", ["not hdf5 at all\n", None])
def test_unreadable_or_unknown_kind_exit_2(tmp_path, content):
    f = tmp_path / "bad.h5"
    if content is None:
        with h5py.File(f, "w") as h5:
            h5.attrs["kind"] = "banana"
            h5.attrs["pfscreen_version"] = "0"
        expected = "unknown result kind"
    else:
        f.write_text(content)
        expected = "not a readable HDF5 file"
    r = cli("plot", f)
    assert r.exit_code == 2 and expected in r.output


def test_missing_matplotlib_exit_2(simulated, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)     # import matplotlib -> ImportError
    r = cli("plot", simulated, "-o", tmp_path)
    assert r.exit_code == 2
    assert "pip install 'pfscreen[plot]'" in r.output
