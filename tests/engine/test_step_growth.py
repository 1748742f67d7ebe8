"""Steps that grow where the local error allows (``Options.h_max``, integrator.advance):
fewer steps on quiet stretches, the same events and crossings, an error of the order of the
fixed step's. References: the PSS/E line-trip systems (tests/data/psse_reference), each run
for 20 s at the screening step h = 0.01 s against the engine at h = 0.0005 s (the exact
trajectory to within 1e-6 rad)."""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen.engine.events import Event
from pfscreen.engine.integrator import Options
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from tests.validation.support import PSSE_REFS, T_EVENT, psse_case

T_END = 20.0
# largest rotor-angle error against the fine run, rad: (fixed h = 0.01, growing to 0.04);
# tolerances about twice what growing achieved (5.4e-5, 3.7e-4 / 5.3e-5, 2.9e-4 / 7.5e-5,
# 5.1e-4 / 7.4e-4, 7.5e-4 / 8.9e-4, 2.0e-3: the OMIB's undamped swing keeps its phase error)
TOL = {"genrou": 8e-4, "tgov1": 6e-4, "ieeest": 1e-3, "exst1": 1.5e-3, "omib": 4e-3}


def _runs(key):
    ref = PSSE_REFS[key]
    s = System(psse_case(ref))
    ev = [Event(T_EVENT, "open", ref.branch)]
    return s, {name: integrate(s, ev, T_END, o) for name, o in
               (("fine", Options(h=0.0005)), ("fixed", Options(h=0.01)), ("grow", Options(h=0.01, h_max=0.04)))}


def _angle_error(s, tr, fine):
    tq = np.linspace(T_EVENT + 1e-3, T_END, 4000)

    def post(r, y):
        m = r.t > T_EVENT
        return np.interp(tq, r.t[m], y[m])
    return max(np.abs(post(tr, tr.delta[:, u]) - post(fine, fine.delta[:, u])).max() for u in range(s.ng))


@pytest.mark.parametrize("key", list(TOL))
def test_growing_steps_keep_the_angles(key):
    s, r = _runs(key)
    for tr in r.values():
        assert tr.status == "ok"
    assert r["grow"].stats["steps"] < 0.65 * r["fixed"].stats["steps"], (r["grow"].stats, r["fixed"].stats)
    err = _angle_error(s, r["grow"], r["fine"])
    assert err <= TOL[key], (key, err, _angle_error(s, r["fixed"], r["fine"]))


def test_steps_stay_within_h_max_and_restart_at_h_after_the_event():
    s, r = _runs("genrou")
    t = r["grow"].t
    h = np.diff(t)
    assert h.max() <= 0.04 + 1e-12
    assert h.max() > 0.03                                   # it did grow (before and after the event)
    k = int(np.flatnonzero(np.isclose(t, T_EVENT))[-1])     # the post-event point
    assert h[k] <= 0.01 + 1e-12


def test_fixed_step_unchanged_by_the_option():
    ref = PSSE_REFS["sexs"]
    s = System(psse_case(ref))
    ev = [Event(T_EVENT, "open", ref.branch)]
    a = integrate(s, ev, 3.0, Options(h=0.01))
    b = integrate(s, ev, 3.0, Options(h=0.01, h_max=0.01, lte_tol=1e-9))
    assert np.array_equal(a.t, b.t) and np.array_equal(a.delta, b.delta)


def test_the_adjoint_refuses_a_growing_step():
    from pfscreen.engine.adjoint import gains_gradient
    ref = PSSE_REFS["sexs"]
    s = System(psse_case(ref))
    tr = integrate(s, [Event(T_EVENT, "open", ref.branch)], 1.5, Options(h=0.01, h_max=0.04), states=True)
    with pytest.raises(ValueError, match="fixed step"):
        gains_gradient(s, tr, np.zeros((len(tr.t), s.ng)), np.zeros((len(tr.t), s.nb)),
                       opts=Options(h=0.01, h_max=0.04))


def test_no_long_step_crosses_a_limit_stepped_over():
    """A limit stepped over (``--kinks step-limits``) is a crossing the local error does not
    see: a step longer than h across it is redone, and none grows past it (over long steps
    such crossings rang on ACTIVSg2000, see ``integrator.advance``). SEXS's EMAX made tight:
    no step longer than h has the field voltage at its ceiling at one end only."""
    from tests.validation.support import with_params
    ref = PSSE_REFS["sexs"]
    emax = 2.45
    s = System(with_params(psse_case(ref), "102_1", "exciter", EMAX=emax))
    tr = integrate(s, [Event(T_EVENT, "open", ref.branch)], 8.0,
                   Options(h=0.01, h_max=0.04, locate_limits=False))
    assert tr.status == "ok"
    efd = tr.signals["EFD"][:, s.unit_names.index("102_1")]
    at = efd >= emax - 1e-9
    assert at.any() and not at.all()                     # reached, and left again
    long = np.flatnonzero(np.diff(tr.t) > 0.01 + 1e-9)
    assert len(long) > 0
    assert not np.any(at[long] != at[long + 1]), tr.t[long[at[long] != at[long + 1]]]
