"""Bad numbers and absurd sizes: exit 2 with one message naming the option, at once.

Each of these was an exit 1 (OverflowError, MemoryError, ValueError), a run with NaN
results, or a run that never ended.
"""

from __future__ import annotations

import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from pfscreen.cli import main

SMOKE = (Path(__file__).parent.parent / "pfscreen" / "configs" / "smoke.yaml").read_text()


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


BAD = [
    # (command line, what the message names)
    (["simulate", "smoke", "--fault", "3:1e308"], "--fault"),
    (["simulate", "smoke", "--fault", "3:inf"], "--fault"),
    (["simulate", "smoke", "--fault", "3:0.1", "--window", "1e308"], "--window"),
    (["simulate", "smoke", "--fault", "3:0.1", "--t-end", "1e6"], "--t-end"),
    (["simulate", "smoke", "--fault", "3:0.1", "--step", "1e-9"], "--step"),
    (["simulate", "smoke", "--fault", "3:0.1", "--step", "1e-5"], "more than the limit of 1000000 per run"),
    (["simulate", "smoke", "--fault", "3:0.1", "--h-max", "0.005"], "--h-max"),     # below --step
    (["simulate", "smoke", "--fault", "3:0.1", "--h-max", "0.04", "--lte-tol", "0"], "--lte-tol"),
    (["screen", "smoke", "smoke-faults", "--h-max", "inf"], "--h-max"),
    (["simulate", "smoke", "--alpha", "nan"], "--alpha"),
    (["simulate", "smoke", "--alpha", "inf"], "--alpha"),
    (["simulate", "smoke", "--alpha", "-1"], "--alpha"),
    (["simulate", "smoke", "--tau", "0"], "--tau"),
    (["simulate", "smoke", "--m-bar", "nan"], "--m-bar"),
    (["simulate", "smoke", "--scale", "inf"], "--scale"),
    (["simulate", "smoke", "--fault-x", "nan"], "--fault-x"),
    (["screen", "smoke", "smoke-faults", "--scan", "0.1:inf:0.1"], "--scan"),
    (["screen", "smoke", "smoke-faults", "--scan", "0.01:1e9:0.01"], "--scan"),
    (["screen", "smoke", "smoke-faults", "--cct", "--cct-tol", "1e-16"], "--cct-tol"),
    (["screen", "smoke", "smoke-faults", "--calibrate-thresholds", "--calibrate-fraction", "nan"],
     "--calibrate-fraction"),
    (["screen", "smoke", "smoke-faults", "-j", "-1"], "--jobs"),
    (["screen", "smoke", "smoke-faults", "--alpha", "nan"], "--alpha"),
    (["sweep-load", "smoke", "smoke-faults", "--scales", "0.5:inf:0.05"], "--scales"),
    (["sweep-load", "smoke", "smoke-faults", "--scales", "0.5:1e9:1e-6"], "--scales"),
    (["sweep-load", "smoke", "smoke-faults", "--scales", "0.9:1.1:0.1", "-j", "-1"], "--jobs"),
    (["sweep-load", "smoke", "smoke-faults", "--scales", "0.9:1.1:0.1", "--max-iterations", "0"],
     "--max-iterations"),
    (["optimize", "smoke", "smoke-faults", "--bounds", "nan:1"], "--bounds"),
    (["optimize", "smoke", "smoke-faults", "--fd-step", "inf"], "--fd-step"),
    (["optimize", "smoke", "smoke-faults", "-j", "0"], "--jobs"),
    (["plot", "x.h5", "--dpi", "100000"], "--dpi"),
]


@pytest.mark.parametrize("args, what", BAD, ids=[" ".join(a[2:] if a[0] != "plot" else a[1:]) for a, _ in BAD])
def test_bad_number_exit_2(args, what, tmp_path):
    if args[-1] == "1e-5":          # 6.08 s / 1e-5 s is 608 000 steps: within the bounds, so give a long run
        args = args + ["--t-end", "100"]
    t0 = time.perf_counter()
    r = cli(*args)
    assert r.exit_code == 2, r.output
    assert what in r.output and "Traceback" not in r.output and "internal error" not in r.output, r.output
    assert r.output.count("\n") == 1, r.output
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize("command", [["screen"], ["optimize"], ["sweep-load", "--scales", "1:1:0.1"]],
                         ids=["screen", "optimize", "sweep-load"])
def test_late_event_bounds_the_run(command, tmp_path):
    """An event list's last event sets its run's length: a trip at 3500 s at a 1 ms step
    (3.5e6 steps) is refused at once by every study, as a fault that long would be.
    screen judges the criteria, whose damping window (1 + 10 s) outlasts the metric's 5 s."""
    f = tmp_path / "late.yaml"
    f.write_text("contingencies:\n  - {name: late, threshold: 0.02, events: [{t: 3500.0, trip_generator: G4}]}\n")
    t0 = time.perf_counter()
    r = cli(command[0], "ieee11", f, *command[1:], "--step", "0.001", "-j", 1)
    assert r.exit_code == 2, r.output
    length = "3511 s at a step of 0.001 s is 3.51e+06" if command[0] == "screen" else "3505 s at a step of 0.001 s is 3.5e+06"
    assert f"run length: {length} steps" in r.output, r.output
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize("field, value, what", [
    ("fault", "{time: 1.0e308}", "fault.time"),
    ("metric", "{T: 1.0e308}", "metric.T"),
    ("metric", "{T: 1.0e6}", "metric.T"),
    ("fault", "{time: 1.0e6}", "fault.time"),
])
def test_case_times_bounded(tmp_path, field, value, what):
    p = tmp_path / "c.yaml"
    p.write_text(SMOKE + f"{field}: {value}\n")
    for cmd in (["simulate", p, "--fault", "3:0.1"], ["screen", p, "smoke-faults", "-j", 1]):
        r = cli(*cmd)
        assert r.exit_code == 2, r.output
        assert what in r.output and "Traceback" not in r.output, r.output


def _gains_h5(path, names, values):
    with h5py.File(path, "w") as f:
        f.attrs["kind"] = "optimize"
        f.attrs["pfscreen_version"] = "0"
        g = f.create_group("gains")
        g.attrs["names"] = np.array(names, dtype=h5py.string_dtype())
        g.attrs["final"] = np.array(values, dtype=float)


@pytest.mark.parametrize("names, values, what", [
    (["G1/1-3", "G2/2-3"], [0.1, float("nan")], "gains.G2/2-3: must be a finite number"),
    (["G1/1-3", "G2/2-3"], [float("inf"), 0.1], "gains.G1/1-3: must be a finite number"),
    (["G1/1-3", "G2/2-3"], [0.1], "2 gain names but 1 values"),
    (["G1/1-3"], [0.1, 0.2], "1 gain names but 2 values"),
])
def test_gains_from_h5_validated(tmp_path, names, values, what):
    p = tmp_path / "g.h5"
    _gains_h5(p, names, values)
    r = cli("simulate", "smoke", "--gains", p)
    assert r.exit_code == 2 and what in r.output, r.output


def test_gains_yaml_magnitude_bounded(tmp_path):
    p = tmp_path / "g.yaml"
    p.write_text("gains: {G1/1-3: 1.0e+6}\n")
    r = cli("simulate", "smoke", "--gains", p)
    assert r.exit_code == 2 and "gains.G1/1-3: must be of magnitude at most" in r.output, r.output


def test_cct_bisection_ends_at_float_resolution():
    """The pool's bisection stops where the float resolution of a time is reached, even
    when asked for less (the API has no --cct-tol floor of its own)."""
    from pfscreen import load_case
    from pfscreen.run.pool import Pool
    with Pool(load_case("smib"), jobs=0) as pool:
        t0 = time.perf_counter()
        r = pool.map([("cct", 1.0, 2, None, (), 0.1, 1e-18, 2.0)])[0]
    assert r["status"] == "ok" and 0.1 < r["cct"] < 0.5
    assert r["simulations"] < 80          # bounded work, whatever the machine load


@pytest.mark.parametrize("study", ["screen", "optimize", "sweep"])
def test_api_studies_check_bounds(study):
    """The Python API refuses the same absurd sizes (an hour-long window at a 10 µs step
    would be 3.6e8 steps) instead of allocating them."""
    from pfscreen import load_case
    from pfscreen.case import MetricOptions
    from pfscreen.errors import InputError
    from pfscreen.io.contingencies import load_contingencies
    from pfscreen.engine.integrator import Options
    from pfscreen.studies import optimization, screening, sweep
    case, cs = load_case("smoke"), load_contingencies("smoke-faults")
    kw = dict(jobs=1, metric=MetricOptions(T=3000.0), options=Options(h=1e-5))
    call = {"screen": lambda: screening.screen(case, cs, **kw),
            "optimize": lambda: optimization.optimize(case, cs, **kw),
            "sweep": lambda: sweep.sweep(case, cs, [1.0], **kw)}[study]
    t0 = time.perf_counter()
    with pytest.raises(InputError, match="more than the limit of 1000000 per run"):
        call()
    assert time.perf_counter() - t0 < 5
