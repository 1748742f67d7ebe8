"""Load sweep: adaptive beats fixed gains, agrees with screen, deterministic, resumable;
event lists (N-1 lists), alone or mixed with bus faults, as the Simulator runs them."""

from __future__ import annotations

import json
import os
import signal
import subprocess

import h5py
import pytest
from click.testing import CliRunner

from pfscreen import Fault, Simulator, load_case
from pfscreen.cli import main
from pfscreen.io.contingencies import load_contingencies
from pfscreen.studies.metrics import penalty_of, run_status
from tests import proc


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "sw.h5"
    r = cli("sweep-load", "ieee11", "ieee11-faults", "--scales", "0.9:1.2:0.1", "-o", out, "--json", "-j", 2)
    assert r.exit_code == 0, r.output
    return out, json.loads(r.output)


def test_adaptive_carries_more_load(swept):
    _, s = swept
    assert s["max_scale_fixed"] == pytest.approx(0.9)
    assert s["max_scale_adaptive"] == pytest.approx(1.2)
    assert len(s["gain_sets"]) >= 2 and s["gain_sets"][1]["found_at"] == pytest.approx(1.0)
    for r in s["scales"]:
        assert r["converged"] and r["p_sys"] == 0.0


def test_penalties_match_screen_on_scaled_case(swept, tmp_path):
    out, s = swept
    rec = next(r for r in s["scales"] if r["scale"] == pytest.approx(1.1))
    k = rec["active_set"]
    gy = tmp_path / "g.yaml"
    from pfscreen.io.gains import write_gains
    write_gains(gy, s["gain_sets"][k]["gains"])
    r = cli("screen", "ieee11", "ieee11-faults", "--scale", "1.1", "--gains", gy, "--json", "-j", 1)
    scr = json.loads(r.output)
    assert [c["penalty"] for c in scr["contingencies"]] == rec["penalties"][k]     # bit for bit


def test_hdf5_layout(swept):
    out, s = swept
    with h5py.File(out) as f:
        assert f.attrs["status"] == "complete" and f.attrs["kind"] == "sweep"
        assert f["penalties"].shape == (4, len(s["gain_sets"]), 6)
        assert list(f["scales"][()]) == pytest.approx([0.9, 1.0, 1.1, 1.2])
        assert f["gains/sets"].shape == (len(s["gain_sets"]), 7)
    from pfscreen.io.gains import load_gains
    assert load_gains(out) == pytest.approx(s["gain_sets"][-1]["gains"])     # warm start for the next run


def test_deterministic_across_workers(swept):
    _, s2 = swept
    r = cli("sweep-load", "ieee11", "ieee11-faults", "--scales", "0.9:1.2:0.1", "--json", "-j", 1)
    s1 = json.loads(r.output)
    assert [g["gains"] for g in s1["gain_sets"]] == [g["gains"] for g in s2["gain_sets"]]
    assert [r["penalties"] for r in s1["scales"]] == [r["penalties"] for r in s2["scales"]]


def test_power_flow_failure_ends_sweep_cleanly():
    r = cli("sweep-load", "ieee11", "ieee11-faults", "--scales", "1:6:5", "--json", "-j", 1)
    assert r.exit_code == 3, r.output
    s = json.loads(r.output)
    assert "no power-flow solution" in s["stopped"]
    assert "no power-flow solution" in s["scales"][-1]["message"]


def test_interrupted_sweep_resumes(tmp_path):
    # 18 scales (~1.5 s once compiled): long enough to be killed part-way between polls
    out = tmp_path / "k.h5"
    args = ["sweep-load", "ieee11", "ieee11-faults", "--scales", "0.5:1.35:0.05", "-j", "2", "-q", "--json"]
    p = proc.popen(*args, "-o", out, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)

    def started():      # the file is being written: a read may fail, and then we look again
        with h5py.File(out, "r", locking=False) as f:
            return "work" in f and len(f["work"].attrs) >= 2
    proc.poll(started, timeout=120)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "incomplete"
        assert 2 <= len(f["work"].attrs) < 18
    r = cli(*args[:-2], "--json", "-o", out, "--resume")
    assert r.exit_code == 0, r.output
    resumed = json.loads(r.output)
    fresh = json.loads(cli(*args[:-2], "--json").output)
    assert [g["gains"] for g in resumed["gain_sets"]] == [g["gains"] for g in fresh["gain_sets"]]
    assert [x["penalties"] for x in resumed["scales"]] == [x["penalties"] for x in fresh["scales"]]


def test_dispatch_beyond_governor_limit_ends_sweep():
    """Above scale 1.5 a unit's dispatch exceeds its governor's pmax: no equilibrium."""
    r = cli("sweep-load", "ieee11", "ieee11-faults", "--scales", "1.5:1.6:0.1", "--json", "-j", 1)
    s = json.loads(r.output)
    assert r.exit_code == 3 and "no valid operating point at scale 1.6" in s["stopped"]
    assert "governor limits" in s["scales"][-1]["message"]
    r = cli("simulate", "ieee11", "--scale", "1.6", "--fault", "4:0.1")
    assert r.exit_code == 2 and "generators[1].governor" in r.output and "G2 (tg2" in r.output and "outside its governor limits" in r.output


# --- event lists ---------------------------------------------------------------------
# On ieee11 with λ⁰: every margin holds at 0.9; at 1.0 the fault on 9-6 (cleared by opening
# the line after 0.2 s) passes its threshold, so the gains are re-optimized there. With it: a
# unit trip (no fault, no clearing) and a fault whose remote end opens later.
EVENT_LISTS = """\
  - {name: G4, threshold: 0.02, events: [{t: 1.0, trip_generator: G4}]}
  - name: 9-6@9
    threshold: 0.02
    events:
      - {t: 1.0, fault: {branch: '9-6', end: '9'}}
      - {t: 1.2, open: ['9-6'], clearing: true}
  - name: 7-5@7
    threshold: 0.025
    events:
      - {t: 1.0, fault: {branch: '7-5', end: '7'}}
      - {t: 1.1, open: [{branch: '7-5', end: '7'}], clearing: true}
      - {t: 1.15, open: [{branch: '7-5', end: '5'}]}
"""
BUS7 = "  - {name: bus7, bus: 7, duration: 0.24, threshold: 0.0351383}\n"     # as in ieee11-faults
BUS8 = "  - {name: bus8, bus: 8, duration: 0.24, threshold: 0.0310746}\n"


@pytest.fixture(scope="module")
def event_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("events")
    ev, mixed = d / "events.yaml", d / "mixed.yaml"
    ev.write_text("contingencies:\n" + EVENT_LISTS)
    mixed.write_text("contingencies:\n" + BUS7 + EVENT_LISTS + BUS8)
    return ev, mixed


def _sweep(faults, scales, *more):
    r = cli("sweep-load", "ieee11", faults, "--scales", scales, "-j", 1, "-q", "--json", *more)
    assert r.exit_code == 0, r.output
    return json.loads(r.output)


@pytest.fixture(scope="module")
def event_sweep(event_files):
    return _sweep(event_files[0], "0.9:1.1:0.1")


def _direct(faults, scale, gains):
    """(P, status) of every contingency of ``faults`` run through the Simulator on ieee11
    at ``scale`` with ``gains``: an event list by its own events, a bus fault by its bus."""
    case = load_case("ieee11").scaled(scale)
    sim = Simulator(case)
    out = []
    for c in load_contingencies(faults):
        run = {"events": c.sequence(case)} if c.events is not None else {"fault": Fault(c.bus, c.duration, x=c.x)}
        summary = sim.run(gains=gains, keep=False, **run).summary()
        out.append((penalty_of(summary, case.metric.m_bar), run_status(summary)[0]))
    return out


def _check_against_simulator(faults, s):
    """Every penalty and status the sweep recorded, for every scale and gain set, is the
    Simulator's to the bit."""
    for rec in s["scales"]:
        assert len(rec["penalties"]) >= 1
        for k, (P, st) in enumerate(zip(rec["penalties"], rec["statuses"])):
            assert list(zip(P, st)) == _direct(faults, rec["scale"], s["gain_sets"][k]["gains"]), (rec["scale"], k)


def test_event_list_sweep_runs_the_events(event_files, event_sweep):
    ev, _ = event_files
    s = event_sweep
    assert s["contingencies"] == ["G4", "9-6@9", "7-5@7"]
    assert [r["scale"] for r in s["scales"]] == pytest.approx([0.9, 1.0, 1.1])
    # the event lists forced a re-optimization at 1.0 (whether the gains found there hold at
    # 1.1 is the optimizer's business: the sweep screens them there itself either way)
    assert [r["optimized"] for r in s["scales"][:2]] == [False, True]
    assert s["gain_sets"][1]["found_at"] == pytest.approx(1.0) and len(s["scales"][2]["penalties"]) >= 2
    assert s["max_scale_fixed"] == pytest.approx(0.9) and s["max_scale_adaptive"] == pytest.approx(1.1)
    assert all(r["converged"] and r["p_sys"] == 0.0 for r in s["scales"])
    _check_against_simulator(ev, s)
    # the events matter: the fault on 9-6 is not the bus fault at 9 of the same duration
    bus9 = Simulator(load_case("ieee11").scaled(1.0)).run(Fault(9, 0.2), keep=False).metric.penalty
    assert s["scales"][1]["penalties"][0][1] != bus9


def test_mixed_file_sweep(event_files, event_sweep):
    """Bus faults and event lists in one file: each runs as its kind, in file order."""
    ev, mixed = event_files
    s = _sweep(mixed, "0.9:1.1:0.1")
    assert s["contingencies"] == ["bus7", "G4", "9-6@9", "7-5@7", "bus8"]
    # bus7 and 9-6@9 pass their thresholds at 1.0; at 1.1 bus7 loses synchronism under λ⁰
    assert [r["optimized"] for r in s["scales"][:2]] == [False, True]
    assert s["scales"][2]["statuses"][0][0] == "unstable" and len(s["scales"][2]["penalties"]) >= 2
    assert all(r["converged"] and r["p_sys"] == 0.0 for r in s["scales"])
    _check_against_simulator(mixed, s)
    # under λ⁰ the event lists give what they give alone (the gain sets depend on the file)
    assert [r["penalties"][0][1:4] for r in s["scales"]] == [r["penalties"][0] for r in event_sweep["scales"]]


def test_event_list_sweep_resumes(event_files, event_sweep, tmp_path, monkeypatch):
    """Interrupted once the scale with the re-optimization is saved, the sweep resumes
    from the file: it runs only the scale left, with the gain set found, and ends as the
    uninterrupted run."""
    from pfscreen.store import studies
    out = tmp_path / "r.h5"
    args = ("sweep-load", "ieee11", event_files[0], "--scales", "0.9:1.1:0.1", "-j", 1, "-q", "--json", "-o", out)
    save = studies.SweepRecorder.__call__
    seen = []

    def interrupted(self, rec, sets):
        save(self, rec, sets)
        seen.append(rec.scale)
        if len(seen) == 2:
            raise KeyboardInterrupt            # as Ctrl-C right after scale 1.0 is saved
    monkeypatch.setattr(studies.SweepRecorder, "__call__", interrupted)
    r = cli(*args)
    assert r.exit_code == 130, r.output
    with h5py.File(out) as f:
        assert f.attrs["status"] == "incomplete" and len(f["work"].attrs) == 2
    seen.clear()
    monkeypatch.setattr(studies.SweepRecorder, "__call__", lambda self, rec, sets: (seen.append(rec.scale),
                                                                                    save(self, rec, sets)))
    r = cli(*args, "--resume")
    assert r.exit_code == 0, r.output
    assert seen == [pytest.approx(1.1)]
    resumed = json.loads(r.output)
    assert resumed["gain_sets"] == event_sweep["gain_sets"]
    assert resumed["scales"] == event_sweep["scales"]
    with h5py.File(out) as f:
        assert f.attrs["status"] == "complete" and f["penalties"].shape == (3, len(event_sweep["gain_sets"]), 3)


@pytest.mark.parametrize("command", ["optimize", "sweep-load"])
def test_missing_threshold_named_with_its_line(tmp_path, command):
    """optimize and sweep-load need every P̄_i: the error names the file, the line of the
    first contingency without one and how to calibrate them (exit 2, no traceback)."""
    p = tmp_path / "f.yaml"
    p.write_text("defaults: {duration: 0.1}\ncontingencies:\n  - {bus: 4, threshold: 0.01}\n  - {bus: 5}\n"
                 "  - {bus: 6}\n")
    args = [command, "ieee11", str(p)] + (["--scales", "1.0:1.1:0.1"] if command == "sweep-load" else [])
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 2, r.output
    assert f"{p}:4: contingencies[1]" in r.output and "no threshold for bus5 (and 1 more)" in r.output
    assert "--calibrate-thresholds" in r.output and "Traceback" not in r.output


def test_library_optimizer_and_sweep_refuse_missing_thresholds():
    from pfscreen.errors import InputError
    from pfscreen.io.contingencies import parse_contingencies
    from pfscreen.io.yamlio import read_yaml
    from pfscreen.studies.optimization import Optimizer
    from pfscreen.studies.sweep import sweep
    case = load_case("ieee11")
    cs = parse_contingencies(read_yaml("f.yaml", "contingencies:\n  - {bus: 4, duration: 0.1}\n"))
    with pytest.raises(InputError, match="no threshold for bus4"):
        Optimizer(case, cs, pool=None)
    with pytest.raises(InputError, match="no threshold for bus4"):
        sweep(case, cs, [1.0])
