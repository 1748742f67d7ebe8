"""Second-order convergence of the trapezoidal integrator.

Runs with h, h/2, h/4 (Newton tol 1e-11, far below the O(h^2) error) are compared at
the coarse run's time points; for a second-order method the ratio of the differences
(h vs h/2) / (h/2 vs h/4) is 4. Asserted in [3, 5].

The premise is a smooth trajectory between events that land on every grid: fault
durations are multiples of h/4, and no discrete element switches at an off-grid time.
The discrete elements are the exciter amplifier limit (vr in [-5, 5]) and the governor
output limit (pm in [pmin, pmax]); the tests check neither engages. Where one does
(ieee9, bus 7, 0.10 s: vr of gen 2 reaches vrmax = 5) the measured ratio drops to 3.02,
since the limiter switches at the start of a step, not at the crossing instant; with
vrmax raised to 50 the same run gives 3.999.
"""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen import Fault, Simulator, load_case
from pfscreen.integrator import Event, Options, integrate

H0 = 0.01
T_END = 4.0


def _post_event_rows(t):
    """Mask dropping the pre-event duplicate at each event time."""
    keep = np.ones(len(t), bool)
    keep[:-1] = t[:-1] != t[1:]
    return keep


def _sample(res, tc):
    """Relative rotor angles (rad), speeds and bus voltages at the times tc (which are
    grid points of every run)."""
    keep = _post_event_rows(res.t)
    t = res.t[keep]
    i = np.searchsorted(t, tc - 1e-9)
    assert np.all(np.abs(t[i] - tc) < 1e-9), "coarse grid points missing from a finer run"
    y = {"angle": (res.delta - res.delta[:, [0]])[keep][i],
         "omega": res.omega[keep][i],
         "v": res.v[keep][i]}
    return y


def _limits_not_engaged(case, fault, res):
    """The premise: vr strictly inside its limits and pm strictly inside [pmin, pmax]."""
    sim = Simulator(case, Options(h=H0, tol=1e-11))
    sysm = sim.system
    b = case.bus_index()[fault.bus]
    ev = [Event(case.fault_time, (b, case.fault_x)), Event(case.fault_time + fault.duration, None)]
    tr = integrate(sysm, T_END, ev, sim.options)
    if sysm.exc.n:
        vr = tr.z[:, sysm.ix["vr"]]
        assert np.all(vr < sysm.exc.vrmax - 0.1) and np.all(vr > sysm.exc.vrmin + 0.1)
    if sysm.gov.n:
        pm = res.pm[:, sysm.v_gen]
        assert np.all(pm < sysm.gov.pmax - 1e-3) and np.all(pm > sysm.gov.pmin + 1e-3)


@pytest.mark.parametrize("name, fault", [
    ("smib", Fault(bus=2, duration=0.05)),
    ("ieee11", Fault(bus=4, duration=0.05)),
])
def test_second_order(name, fault):
    case = load_case(name)
    runs = [Simulator(case, Options(h=H0 / k, tol=1e-11)).run(fault, t_end=T_END)
            for k in (1, 2, 4)]
    assert all(r.status == "ok" for r in runs)
    _limits_not_engaged(case, fault, runs[0])
    tc = runs[0].t[_post_event_rows(runs[0].t)]
    t_clear = case.fault_time + fault.duration
    tc = tc[(np.abs(tc - case.fault_time) > 1e-6) & (np.abs(tc - t_clear) > 1e-6)]
    y = [_sample(r, tc) for r in runs]
    ratios = {}
    for key in ("angle", "omega", "v"):
        e1 = np.max(np.abs(y[0][key] - y[1][key]))
        e2 = np.max(np.abs(y[1][key] - y[2][key]))
        assert e2 > 1e-9, f"{key}: difference too small to measure an order"
        ratios[key] = e1 / e2
    print(name, {k: round(v, 4) for k, v in ratios.items()})
    for key, r in ratios.items():
        assert 3.0 < r < 5.0, f"{key}: ratio {r:.3f}"
