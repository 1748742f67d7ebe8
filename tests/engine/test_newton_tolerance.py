"""Newton's tolerance per kind of unknown: the bus voltages and the machines' states to
Options.tol, the control systems' states (exciters, governors, stabilizers) to
CONTROL_TOL times it (engine/integrator.py says why)."""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen.engine.events import Event
from pfscreen.engine.integrator import CONTROL_TOL, Options
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from tests.engine import cases
from tests.validation.support import PSSE_REFS, T_EVENT, psse_case


def _controls(s):
    m = np.zeros(s.nx, bool)
    for inst in s.instances:
        if inst.family.role != "machine":
            m[inst.xidx.ravel()] = True
    return m


def test_tolerance_per_unknown():
    s = System(cases.mixed())
    ctl = _controls(s)
    assert ctl.any() and (~ctl).any()
    inv = s.newton_inv_tol(Options(tol=1e-8))
    assert inv.shape == (s.N,)
    np.testing.assert_allclose(1.0 / inv[s.nx:], 1e-8)                  # bus voltages
    np.testing.assert_allclose(1.0 / inv[:s.nx][~ctl], 1e-8)            # machines
    np.testing.assert_allclose(1.0 / inv[:s.nx][ctl], CONTROL_TOL * 1e-8)
    assert s.newton_inv_tol(Options(tol=1e-6))[0] == pytest.approx(1e6)


# The solution at the default tolerance against Newton converged to round-off (tol 1e-12),
# same step grid, over 5 s after a line trip (2 s after a fault and a unit trip for the
# mixed case): largest difference of the bus voltages (pu) and machine states (pu, rad).
# Tolerance 5e-6; achieved 1.7e-6 / 2.8e-6 (exst1, KA = 200, TA = 0.1: 4.2e-7 /
# 7.5e-7 with its states held to 1e-8 too), 3e-7 or less on the others.
CASES = [(k, lambda ref=ref: (System(psse_case(ref)), [Event(T_EVENT, "open", ref.branch)], 5.0))
         for k, ref in PSSE_REFS.items()]
CASES.append(("mixed", lambda: (System(cases.mixed()), [Event(0.3, "fault", "7", r=0.05, x=0.1),
                                                         Event(0.4, "clear_fault", "7"), Event(0.4, "trip", "G2b")],
                                2.0)))


@pytest.mark.parametrize("key,make", CASES, ids=[k for k, _ in CASES])
def test_network_and_machines_within_tolerance_of_round_off(key, make):
    s, evs, t_end = make()
    a = integrate(s, evs, t_end, Options(), states=True)
    b = integrate(s, evs, t_end, Options(tol=1e-12), states=True)
    assert a.status == b.status == "ok" and len(a.t) == len(b.t)
    ctl = _controls(s)
    assert np.abs(a.V - b.V).max() <= 5e-6
    assert np.abs(a.x[:, ~ctl] - b.x[:, ~ctl]).max() <= 5e-6
