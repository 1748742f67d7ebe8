"""Second-order convergence of the trapezoidal rule through events: the ``mixed`` case
(ZIP loads with every part, two-axis and classical machines, DC1 and SEXS exciters,
tg2 and TGOV1 governors, the paper's feedback) with an impedance fault at a load bus and,
at its clearing, a unit trip. With steps h, h/2, h/4 (events on every grid) the
differences of successive solutions shrink by 4."""

from __future__ import annotations

import numpy as np

from pfscreen.engine.events import Event
from pfscreen.engine.integrator import Options
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from tests.engine import cases


def test_second_order_with_zip_loads_and_a_trip():
    s = System(cases.mixed())
    evs = [Event(0.3, "fault", "7", r=0.05, x=0.1), Event(0.4, "clear_fault", "7"), Event(0.4, "trip", "G2b")]
    runs = {}
    for h in (0.02, 0.01, 0.005):
        tr = integrate(s, evs, 2.0, Options(h=h, tol=1e-12), states=True)
        assert tr.status == "ok" and tr.stats["step_rejections"] == 0
        assert tr.stats["steps"] == round(2.0 / h)                 # no step shortened by a switching
        runs[h] = tr

    def at(tr, t):
        k = np.flatnonzero(np.abs(tr.t - t) < 1e-9)[-1]
        return np.concatenate([tr.x[k], tr.V[k].real, tr.V[k].imag])

    for t in (0.36, 0.6, 1.0, 2.0):
        e1 = np.max(np.abs(at(runs[0.02], t) - at(runs[0.01], t)))
        e2 = np.max(np.abs(at(runs[0.01], t) - at(runs[0.005], t)))
        assert e1 > 1e-6                                            # well above the Newton tolerance
        assert 3.6 < e1 / e2 < 4.4, (t, e1, e2)
