"""Stepping over kinks (``Options(locate_kinks=False)``, integrator module doc): a windup
clip crossed inside a step is not located, and the run stays second order in the step."""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen.engine.events import Event
from pfscreen.engine.integrator import Options
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from tests.validation.support import PSSE_REFS, psse_case, with_params

LSMAX = 0.004       # the PSS/E IEEEST reference's stabilizer, its output clip made tight


def _system():
    ref = PSSE_REFS["ieeest"]
    case = with_params(psse_case(ref), "102_1", "stabilizer", LSMAX=LSMAX, LSMIN=-LSMAX)
    return System(case), [Event(1.0, "open", ref.branch)]


def test_kinks_are_declared_for_pointwise_clips_only():
    s, _ = _system()
    names = [n for n, k in zip(s.zc_names, s.zc_kink) if k]
    assert names == ["IEEEST[102_1].zc0"]          # the output clip; not the VT cut-offs (a jump)
    assert s.zc_locate(Options()).all() and not s.zc_locate(Options(locate_kinks=False))[s.zc_kink].any()


def test_stepping_over_kinks_stays_second_order():
    s, ev = _system()
    t_end = 4.0
    ref = integrate(s, ev, t_end, Options(h=0.0002))
    tq = np.linspace(1.01, t_end, 300)
    post = lambda tr, y: np.interp(tq, tr.t[tr.t > 1.0], y[tr.t > 1.0])
    iv = s.unit_names.index("102_1")
    err = {}
    for lk in (True, False):
        for h in (0.01, 0.005):
            tr = integrate(s, ev, t_end, Options(h=h, locate_kinks=lk))
            assert tr.status == "ok"
            located = tr.stats.get("located_by", {}).get("IEEEST[102_1].zc0", 0)
            assert (located > 0) == lk                         # the clip is crossed, located only if asked
            err[(lk, h)] = np.abs(post(tr, tr.delta[:, iv]) - post(ref, ref.delta[:, iv])).max()
    for lk in (True, False):
        assert err[(lk, 0.01)] / err[(lk, 0.005)] > 3.0, err      # second order: ≈ 4 per halving
    assert err[(False, 0.01)] < 2e-4, err       # rad (achieved 5.8e-5; located: 5.3e-5)


# ---------------------------------------------------------------------------------
# non-windup limits stepped over (Options(locate_limits=False), ``--kinks step-limits``)

def test_every_held_state_declares_its_switching_function():
    """A family's non-windup limits (one mode each) are the switching functions it lists in
    ``nonwindup``: a family added without them would be located always, never wrong."""
    from pfscreen.models import registry
    for name in registry.names():
        fam = registry.family(name)
        assert len(fam.nonwindup) == fam.n_modes, (name, fam.nonwindup, fam.n_modes)


# (reference, device, parameter, value): a limit made tight enough to be reached after the
# line trip; the largest rotor-angle error against h = 0.2 ms at h = 0.01 / 0.005, located
# and stepped over: SEXS EMAX 4.9e-5 / 1.2e-5 both ways; TGOV1 VMAX 1.004 4.9e-5 / 1.1e-5
# located, 4.7e-5 / 1.1e-5 stepped (below 5 ms the stepped error halves per halving of h:
# 1.06e-5 at 2.5 ms, 5.0e-6 at 1.25 ms, against 2.7e-6 located: first order there, the
# valve sitting on its limit with its input grazing it)
LIMITS = [("sexs", "exciter", "EMAX", 2.45, "SEXS[102_1].zc0"),
          ("tgov1", "governor", "VMAX", 1.004, "TGOV1[102_1].zc0")]


@pytest.mark.parametrize("key, dev, par, val, zc", LIMITS, ids=[x[0] for x in LIMITS])
def test_stepping_over_nonwindup_limits(key, dev, par, val, zc):
    ref = PSSE_REFS[key]
    s = System(with_params(psse_case(ref), "102_1", dev, **{par: val}))
    ev = [Event(1.0, "open", ref.branch)]
    t_end = 4.0
    fine = integrate(s, ev, t_end, Options(h=0.0002))
    tq = np.linspace(1.01, t_end, 300)
    post = lambda tr, y: np.interp(tq, tr.t[tr.t > 1.0], y[tr.t > 1.0])
    iu = s.unit_names.index("102_1")
    assert s.zc_nonwindup[s.zc_names.index(zc)]
    err = {}
    for ll in (True, False):
        for h in (0.01, 0.005):
            tr = integrate(s, ev, t_end, Options(h=h, locate_limits=ll))
            assert tr.status == "ok"
            assert (tr.stats.get("located_by", {}).get(zc, 0) > 0) == ll      # reached; located only if asked
            err[(ll, h)] = np.abs(post(tr, tr.delta[:, iu]) - post(fine, fine.delta[:, iu])).max()
    assert err[(False, 0.01)] <= 1.5 * err[(True, 0.01)] and err[(False, 0.01)] < 1e-4, err
    assert err[(False, 0.01)] / err[(False, 0.005)] > 3.0, err


def test_the_adjoint_refuses_stepped_limits():
    from pfscreen.engine.adjoint import gains_gradient
    s, ev = _system()
    tr = integrate(s, ev, 1.5, Options(h=0.01, locate_limits=False), states=True)
    with pytest.raises(ValueError, match="non-windup"):
        gains_gradient(s, tr, np.zeros((len(tr.t), s.ng)), np.zeros((len(tr.t), s.nb)),
                       opts=Options(h=0.01, locate_limits=False))
