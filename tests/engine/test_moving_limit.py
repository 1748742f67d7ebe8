"""A non-windup limit that moves with the terminal voltage (EXDC2: VT·VRMAX) while the
voltage recovers after a fault clears. The state held at the limit lags the rising
limit, and the step-start update used to release it (x < limit) although its raw
derivative still pointed outward; free, it crossed the limit at once, the step was cut
to the crossing, and so on: ~20 times the nominal number of steps. Held states now stay
held while the raw derivative at the limit points outward, as the switching function
of a held limit already said."""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen.engine.events import Event
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from pfscreen.io.cases import parse_case_text
from tests.engine import cases
from tests.engine.support import psse_case

# kundur's record with a lower ceiling (reached during the recovery)
EXDC2 = ("{model: EXDC2, TR: 0.02, KA: 20, TA: 0.02, TB: 1.0, TC: 1.0, VRMAX: 3.0, VRMIN: -4.16, KE: 1.0, "
         "TE: 0.83, KF: 0.0754, TF1: 1.246}")


def _steps_after(tr, t):
    return int(np.count_nonzero(np.diff(tr.t[tr.t >= t]) > 0))


def test_held_at_a_voltage_scaled_ceiling_while_the_voltage_recovers():
    units = cases.MIXED_UNITS.replace("exciter: *avr", "exciter: " + EXDC2)
    s = System(parse_case_text("name: mixed_exdc2\n" + cases.NETWORK + units, "mixed_exdc2.yaml"))
    evs = [Event(0.05, "fault", "5"), Event(0.25, "clear_fault", "5")]
    tr = integrate(s, evs, 1.2)
    assert tr.status == "ok", tr.message
    assert _steps_after(tr, 0.25) <= 1.3 * 95, tr.stats       # 0.95 s at h = 0.01, a few located switchings
    assert _steps_after(tr, 0.25) >= 95


def test_kundur_exdc2():
    s = System(psse_case("kundur/kundur.raw", "kundur/kundur_full.dyr"))
    tr = integrate(s, [Event(0.05, "fault", "7"), Event(0.15, "clear_fault", "7")], 0.5)
    assert tr.status == "ok", tr.message
    assert _steps_after(tr, 0.15) <= 1.3 * 35, tr.stats
