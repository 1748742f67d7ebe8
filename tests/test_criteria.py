"""The transient security criteria, each on a constructed run where it must trip and
one where it must not; the stability rules (the issue's 186° swing that returns); the
severity index and ranking; the damping estimator against known modes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pfscreen import load_case
from pfscreen.studies import criteria as crit
from pfscreen.studies.simulate import Fault, Simulator

T = np.round(np.arange(0.0, 8.0 + 1e-9, 0.01), 10)


def _dup(t, at):
    """Time points with each event instant recorded twice, as the engine records them."""
    out = list(t)
    for a in at:
        k = out.index(a)
        out.insert(k, a)
    return np.array(out)


# ---------------------------------------------------------------------------------
# voltage

def _voltage_run(shape):
    """Two load buses at 1.0 pu before a fault 1.0-1.1 s; bus 0 as ``shape(t)`` after."""
    t = _dup(T, [1.0, 1.1])
    v = np.ones((len(t), 2))
    fault = (t >= 1.0) & (t <= 1.1)
    fault[np.flatnonzero(t == 1.0)[0]] = False          # the pre-event row
    fault[np.flatnonzero(t == 1.1)[-1]] = False         # the post-clearing row
    v[fault] = 0.05
    after = t >= 1.1
    after[np.flatnonzero(t == 1.1)[0]] = False
    v[after, 0] = shape(t[after])
    return t, v


CV = crit.Voltage()


def _v(shape, cfg=CV):
    t, v = _voltage_run(shape)
    return crit.voltage(t, v, v[0], np.array([0, 1]), 1.1, cfg, ["A", "B"])


def test_voltage_recovers_and_passes():
    r = _v(lambda t: 1 - 0.25 * np.exp(-(t - 1.1) / 0.3))
    assert r["status"] == "pass" and r["stress"] < 1
    assert r["worst"] == "A" and r["worst_kind"] == "bus"


def test_voltage_dip_below_70_for_more_than_30_cycles_fails():
    # back above 0.8 at once, then a dip to 0.65 lasting 0.6 s (from 2.0 to 2.6 s)
    r = _v(lambda t: np.where((t > 2.0) & (t < 2.6), 0.65, 0.95))
    assert r["status"] == "fail" and "below 0.7" in r["message"] and r["worst"] == "A"
    assert r["t"] == pytest.approx(2.0, abs=0.011) and r["stress"] == pytest.approx(0.6 / 0.5, rel=0.05)
    # the same dip for 0.4 s passes, at the depth limit
    r = _v(lambda t: np.where((t > 2.0) & (t < 2.4), 0.65, 0.95))
    assert r["status"] == "pass" and r["stress"] == pytest.approx(1.0)


def test_voltage_below_80_for_more_than_2_s_fails():
    r = _v(lambda t: np.where((t > 2.0) & (t < 4.5), 0.75, 0.95))
    assert r["status"] == "fail" and "below 0.8" in r["message"]
    r = _v(lambda t: np.where((t > 2.0) & (t < 3.5), 0.75, 0.95))
    assert r["status"] == "pass"


def test_voltage_not_recovered():
    low = lambda t: 0.6 + 0 * t                                 # noqa: E731 - stays at 0.6 pu
    # the window (6.9 s after clearing) ends before the 10-s deadline: undetermined
    r = _v(low)
    assert r["status"] == "undetermined" and "simulate longer" in r["message"]
    # with a 5-s deadline it is a violation
    import dataclasses
    r = _v(low, dataclasses.replace(CV, recover_within_s=5.0))
    assert r["status"] == "fail" and "not back to 0.8" in r["message"] and "(never)" in r["message"]
    # a slow recovery after 6 s with a 5-s deadline fails too
    r = _v(lambda t: np.where(t < 7.1, 0.6, 0.95), dataclasses.replace(CV, recover_within_s=5.0))
    assert r["status"] == "fail" and r["stress"] == pytest.approx(6.0 / 5.0, rel=0.01)


def test_voltage_levels_relative_to_the_pre_contingency_voltage():
    import dataclasses
    t, v = _voltage_run(lambda t: 0.82 + 0 * t)
    v = v * 0.85                                       # pre-contingency 0.85 pu, after the fault 0.697 pu
    cfg = dataclasses.replace(CV, recover_within_s=5.0)
    r = crit.voltage(t, v, v[0], np.array([0, 1]), 1.1, cfg, ["A", "B"])
    assert r["status"] == "pass"                       # 0.82 of its pre-contingency voltage
    r = crit.voltage(t, v, v[0], np.array([0, 1]), 1.1, dataclasses.replace(cfg, relative=False), ["A", "B"])
    assert r["status"] == "fail" and "0.8 pu" in r["message"]      # never back to 0.8 pu


# ---------------------------------------------------------------------------------
# frequency

def _freq_run(f_of_t):
    """Bus voltages whose angle follows ∫ 2π (f − 60) dt, so bus_frequency must give f."""
    t = _dup(T, [1.0])
    f = f_of_t(t)
    th = np.concatenate([[0.0], np.cumsum(2 * np.pi * (0.5 * (f[1:] + f[:-1]) - 60.0) * np.diff(t))])
    V = np.exp(1j * th)[:, None] * np.ones((1, 3))
    return t, crit.bus_frequency(t, V, 60.0)


def test_bus_frequency_from_the_angle():
    t, fb = _freq_run(lambda t: 60 - 0.5 * np.sin(t))
    want = 60 - 0.5 * np.sin(t)
    ok = t > 0.05
    assert np.abs(fb[ok, 0] - want[ok]).max() < 3e-3
    # an event instant (recorded twice) repeats the previous value instead of dividing by zero
    assert np.all(np.isfinite(fb))


def test_frequency_below_the_floor_too_long_fails():
    dip = lambda w: (lambda t: np.where((t > 2.0) & (t < 2.0 + w), 59.5, 59.9))      # noqa: E731
    t, fb = _freq_run(dip(0.3))
    r = crit.frequency(t, fb, 1.0, 60.0, crit.Frequency(), ["1", "2", "3"])
    assert r["status"] == "fail" and "below 59.6 Hz" in r["message"] and r["worst_kind"] == "bus"
    assert r["t"] == pytest.approx(2.0, abs=0.02) and r["stress"] == pytest.approx(3.0, rel=0.1)
    t, fb = _freq_run(dip(0.05))
    r = crit.frequency(t, fb, 1.0, 60.0, crit.Frequency(), ["1", "2", "3"])
    assert r["status"] == "pass" and r["stress"] == pytest.approx(1.0)     # touched the floor, briefly
    t, fb = _freq_run(lambda t: 59.9 + 0 * t)
    r = crit.frequency(t, fb, 1.0, 60.0, crit.Frequency(), ["1", "2", "3"])
    assert r["status"] == "pass" and r["stress"] == pytest.approx(0.25, abs=0.01)   # 0.1 of the 0.4 Hz allowed
    # on a 50-Hz system the default floor scales
    r = crit.frequency(t, fb * 50 / 60, 1.0, 50.0, crit.Frequency(), ["1", "2", "3"])
    assert r["limit"] == pytest.approx(49.6667, abs=1e-4)


# ---------------------------------------------------------------------------------
# damping

def _modes(t, modes, nch=3):
    y = np.zeros((len(t), nch))
    for c in range(nch):
        for (f, z, a) in modes:
            w = 2 * np.pi * f
            s = -z * w / math.sqrt(1 - z * z)
            y[:, c] += a * (1 + 0.3 * c) * np.exp(s * t) * np.cos(w * math.sqrt(1 - 0 * z) * t + c)
    return y


def test_matrix_pencil_finds_two_beating_modes():
    dt = 0.04
    t = np.arange(0, 6, dt)
    y = _modes(t, [(0.6, 0.05, 1e-3), (1.3, 0.15, 6e-4)])
    s, R = crit.matrix_pencil(y, dt)
    f = np.abs(s.imag) / (2 * np.pi)
    zeta = -s.real / np.abs(s)
    for f0, z0 in ((0.6, 0.05), (1.3, 0.15)):
        i = np.argmin(np.abs(f - f0) + 10 * (s.imag < 0))
        assert f[i] == pytest.approx(f0, rel=1e-3) and zeta[i] == pytest.approx(z0, abs=2e-3)


def _damping_run(zeta, t_end=12.0, cfg=crit.Damping()):
    t = _dup(np.round(np.arange(0.0, t_end + 1e-9, 0.01), 10), [1.0])
    w = 2 * np.pi * 0.8
    s = -zeta * w / math.sqrt(1 - zeta ** 2)
    d = np.where(t > 1.0, np.exp(s * (t - 1.0)) * np.sin(w * (t - 1.0)), 0.0) * 2e-3
    omega = 1.0 + np.column_stack([d, -d, 0.2 * d])
    alive = np.ones(omega.shape, bool)
    island = np.zeros(omega.shape, np.int64)
    return crit.damping(t, omega, alive, island, np.array([10.0, 10.0, 50.0]), 1.0, cfg, ["G1", "G2", "G3"])


def test_damping_below_3_percent_fails_and_above_passes():
    r = _damping_run(0.01)
    assert r["status"] == "fail" and r["value"] == pytest.approx(0.01, abs=2e-3)
    assert r["worst"] in ("G1", "G2") and "0.80 Hz" in r["message"]
    r = _damping_run(0.10)
    assert r["status"] == "pass" and r["value"] == pytest.approx(0.10, abs=5e-3)
    assert r["stress"] == pytest.approx(0.3, rel=0.05)
    r = _damping_run(0.9)                               # died out before the analysis starts
    assert r["status"] == "pass" and r["value"] is None


def test_damping_needs_its_window():
    """A record shorter than ``window_s`` (10 s from 1 s after the last event) leaves the
    damping undetermined, saying how long to simulate; a shorter window set in the
    criteria decides it; swings that have died out pass whatever the record."""
    r = _damping_run(0.01, t_end=8.0)
    assert r["status"] == "undetermined" and r["value"] is None and math.isnan(r["stress"])
    assert "needs 10 s" in r["message"] and "simulate to t >= 12 s" in r["message"]
    r = _damping_run(0.01, t_end=8.0, cfg=crit.Damping(window_s=6.0))
    assert r["status"] == "fail" and r["value"] == pytest.approx(0.01, abs=2e-3)
    assert _damping_run(0.9, t_end=8.0)["status"] == "pass"
    assert crit.Damping().run_until(1.1) == pytest.approx(12.1)
    assert crit.Damping(enabled=False).run_until(1.1) == -math.inf


def test_a_run_given_criteria_reaches_the_damping_window(ieee11):
    """Without a given end, a run judged by the criteria lasts to the end of the damping
    window (here later than the metric window's); without criteria, or with damping off,
    to the metric window's end; a given end is kept."""
    sim = ieee11
    f = Fault("7", 0.1)
    t_cl = sim.case.fault_time + 0.1
    c = crit.Criteria()
    assert sim.run(f, keep=False, criteria=c).t[-1] == pytest.approx(t_cl + 11.0)
    assert sim.run(f, keep=False).t[-1] == pytest.approx(t_cl + sim.metric_options.T)
    off = crit.Criteria(damping=crit.Damping(enabled=False))
    assert sim.run(f, keep=False, criteria=off).t[-1] == pytest.approx(t_cl + sim.metric_options.T)
    # the extended run steps onto the metric window's end: the same penalty, bit for bit,
    # on a clearing off the step grid (without that step: 1e-8 apart)
    g = Fault("4", 0.2372)
    assert sim.run(g, keep=False, criteria=c).metric == sim.run(g, keep=False).metric
    r = sim.run(f, keep=False, criteria=c, t_end=t_cl + 6.0)
    assert r.t[-1] == pytest.approx(t_cl + 6.0) and r.criteria["damping"]["status"] in ("undetermined", "pass")


# ---------------------------------------------------------------------------------
# stability: the rules

def _swing(peak_deg, slip=False):
    """Two units of equal inertia swinging apart (spread = 2 × angle to the COI), peaking
    at ``peak_deg`` of spread at 1.3 s and coming back, or slipping on."""
    t = np.round(np.arange(0.0, 5.0 + 1e-9, 0.01), 10)
    a = np.radians(peak_deg) / 2 * np.sin(np.pi * np.clip(t - 1.0, 0, 0.6) / 0.6)
    if slip:
        a = np.where(t > 1.3, np.radians(peak_deg) / 2 + 3.0 * (t - 1.3), a)
    delta = np.column_stack([0.3 + a, 0.3 - a])
    return t, crit.coi_deviation(delta, np.zeros(delta.shape, np.int64), np.array([5.0, 5.0]))


def test_a_186_degree_swing_that_returns_is_stable_by_the_coi_rule():
    t, dev = _swing(186.0)
    assert crit.max_island_spread(dev) == pytest.approx(math.radians(186.0), rel=1e-3)   # the spread rule trips
    assert crit.coi_verdict(t, dev) == (False, None, None)                                # 93° to the COI
    t, dev = _swing(400.0)                       # 200° to the COI, then back: still a returning swing
    assert crit.coi_verdict(t, dev)[0] is False
    t, dev = _swing(400.0, slip=True)            # past 180° and on to 360°: a pole slipped
    lost, t_u, u = crit.coi_verdict(t, dev)
    assert lost and 1.0 < t_u < 1.3 and u in (0, 1)


def test_the_centre_of_inertia_and_an_infinite_bus():
    delta = np.array([[0.0, 1.0, 2.0]])
    isl = np.zeros((1, 3), np.int64)
    dev = crit.coi_deviation(delta, isl, np.array([1.0, 1.0, 2.0]))
    assert dev[0] == pytest.approx([-1.25, -0.25, 0.75])
    dev = crit.coi_deviation(delta, isl, np.array([np.inf, 1.0, 2.0]))       # the infinite bus is the centre
    assert dev[0] == pytest.approx([0.0, 1.0, 2.0])
    dev = crit.coi_deviation(delta, np.array([[0, 1, 1]]), np.array([1.0, 1.0, 1.0]))   # per island
    assert dev[0] == pytest.approx([0.0, -0.5, 0.5])
    dev = crit.coi_deviation(delta, np.array([[0, -1, 0]]), np.array([1.0, 1.0, 1.0]))  # -1: not energized
    assert np.isnan(dev[0, 1]) and dev[0, 0] == pytest.approx(-1.0)


@pytest.fixture(scope="module")
def ieee11():
    return Simulator(load_case("ieee11"))


def test_the_issue_example_on_ieee11(ieee11):
    """Buses 7/8 at 0.26-0.30 s: the first swing passes 180° of spread and returns. The
    spread rule calls it unstable, the centre-of-inertia rule stable; a longer fault
    slips a pole under both. The verdict says which rule made it."""
    c = crit.Criteria()
    spread = ieee11.run(Fault(7, 0.26), criteria=c)
    coi = ieee11.run(Fault(7, 0.26), criteria=c, rule="coi")
    assert spread.status == "unstable" and spread.stability_rule == "spread"
    assert coi.status == "ok" and coi.stability_rule == "coi" and coi.criteria["stability"]["status"] == "pass"
    assert spread.criteria["stability"]["status"] == "fail" and spread.severity_class == 3
    lost = ieee11.run(Fault(7, 0.40), criteria=c, rule="coi")
    assert lost.status == "unstable" and "slipped a pole" in lost.message and lost.unstable_unit
    assert lost.criteria["voltage"]["status"] == "not_assessed"
    assert lost.summary()["stability_rule"] == "coi" and lost.summary()["t_unstable"] == lost.t_unstable


def test_cct_uses_the_chosen_rule():
    from pfscreen.run.pool import Pool, cct_event_task
    case = load_case("ieee11")
    seq = Fault(7, 0.2).events(case)
    gains = list(case.gains().values())
    with Pool(case, jobs=0) as pool:
        a, b = pool.map([cct_event_task(1.0, seq, [1], gains, crit.Criteria(), 0.2, 2e-3, 2.0),
                         cct_event_task(1.0, seq, [1], gains, crit.Criteria().with_rule("coi"), 0.2, 2e-3, 2.0)])
    assert a["status"] == b["status"] == "ok", (a, b)
    assert 0.25 < a["cct"] < 0.26 and a["cct_upper"] <= 0.26       # 0.26 s passes 180° of spread: unstable
    assert b["cct"] > a["cct"] + 1e-3                  # under the coi rule that swing returns: a longer CCT


# ---------------------------------------------------------------------------------
# severity and ranking

def test_severity_classes_and_ranking():
    def res(*stresses, status=("pass",) * 4):
        return {k: {"status": st, "stress": s} for k, s, st in zip(("stability", "voltage", "frequency", "damping"),
                                                                    stresses, status)}
    assert crit.severity(res(0.5, 0.2, 0.1, 0.3), "ok") == (0, pytest.approx(1.1))
    assert crit.severity(res(0.5, 1.5, 0.1, 0.3, status=("pass", "fail", "pass", "pass")), "ok")[0] == 1
    assert crit.severity(res(1.0, math.nan, math.nan, math.nan), "unstable") == (3, 1.0)
    assert crit.severity(res(0.1, 0.1, 0.1, 0.1), "incomplete")[0] == 2
    order = crit.rank([("a", 0, 2.0), ("b", 3, 1.0), ("c", 1, 0.5), ("d", 0, 3.0), ("e", 2, math.nan)])
    assert [("abcde")[i] for i in order] == ["b", "e", "c", "d", "a"]


def test_screen_cct_of_a_fault_and_trip_moves_the_remote_end():
    """The CCT of a line-end fault whose far end opens 50 ms after the near end: the
    near-end clearing is bisected and the far end follows 50 ms behind, so the CCT is
    shorter than with both ends opening together."""
    from pfscreen.io.contingencies import parse_contingencies
    from pfscreen.io.yamlio import read_yaml
    from pfscreen.studies.screening import screen
    case = load_case("ieee11")
    cs = parse_contingencies(read_yaml("f.yaml", """
criteria: {stability: {rule: spread}}
contingencies:
  - name: delayed
    events:
      - {t: 1.0, fault: {branch: "7-5", end: "7"}}
      - {t: 1.1, open: [{branch: "7-5", end: "7"}], clearing: true}
      - {t: 1.15, open: [{branch: "7-5", end: "5"}]}
  - name: together
    events:
      - {t: 1.0, fault: {branch: "7-5", end: "7"}}
      - {t: 1.1, open: [7-5], clearing: true}
"""))
    res = screen(case, cs, jobs=0, cct=True, cct_tol=2e-3)
    d, t = res.contingencies
    assert d.kind == "events" and d.duration == pytest.approx(0.1)
    assert 0.05 < d.cct < t.cct                      # the far end's 50 ms feed of the fault costs margin
    assert res.ranking[0].rank == 1 and d.criteria["stability"]["status"] == "pass"


# ---------------------------------------------------------------------------------
# damping on a real grid: the window's length decides, not the integrator's settings

def test_wecc240_damping_verdict_needs_the_window():
    """wecc240, the line 2409-2503 faulted at 2503 and opened after 5 cycles: its 0.86 Hz
    swing is damped 2.0 % on a 28-s record. With the 10-s window the defaults and the
    screening settings (steps growing to 0.04 s, limits stepped over, Newton at 1e-7) both
    find it and fail it, within 0.5 points of the 28-s ratio (achieved: 0.16 and 0.25).
    The metric's 4-s record gave 2.3 % and, with the screening settings, 6.1 % (a pass)."""
    from pfscreen.engine.integrator import Options
    from pfscreen.io.contingencies import parse_contingencies
    from pfscreen.io.psse import read_psse
    from pfscreen.io.yamlio import read_yaml
    from pfscreen.studies.nminus1 import generate, to_yaml
    from tests.psse_support import shared_case
    case, _ = read_psse(shared_case("wecc240/240busWECC_2018_PSS_fixedshunt.raw"),
                        shared_case("wecc240/240busWECC_2018_PSS_mod.dyr"), unsupported="drop")
    cset = parse_contingencies(read_yaml("n1.yaml", to_yaml(generate(case, "lines", clearing=5.0), crit.Criteria())))
    c = next(c for c in cset.items if c.name == "2409-2503_1@2503")
    ev = c.sequence(case)
    t_last = max(e.t for e in ev)
    long = crit.Criteria(damping=crit.Damping(window_s=28.0))
    ref = Simulator(case).run(events=ev, keep=False, criteria=long, t_end=long.damping.run_until(t_last))
    z_ref = ref.criteria["damping"]["value"]
    assert z_ref == pytest.approx(0.020, abs=1e-3)
    fast = Options(locate_kinks=False, locate_limits=False, h_max=0.04, lte_tol=3e-5, tol=1e-7)
    for opts in (Options(), fast):
        r = Simulator(case, opts).run(events=ev, keep=False, criteria=c.criteria)
        d = r.criteria["damping"]
        assert r.t[-1] == pytest.approx(t_last + 11.0)
        assert d["status"] == "fail" and abs(d["value"] - z_ref) < 0.005, d["message"]
        assert "0.86 Hz" in d["message"]
