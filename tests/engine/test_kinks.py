"""Stepping over kinks (``Options(locate_kinks=False)``, integrator module doc): a windup
clip crossed inside a step is not located, and the run stays second order in the step."""

from __future__ import annotations

import numpy as np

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
