"""Undisturbed 20-s runs stay at the initial equilibrium: |ω - 1| < 1e-8 throughout, on
every shipped case (and the constructed ones and the PSS/E cases, which are as cheap)."""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen import load_case
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from tests.engine import cases
from tests.engine.support import psse_case, shipped_cases


def test_every_shipped_case_is_covered():
    assert set(shipped_cases()) >= {"smib", "smoke", "ieee9", "ieee11"}


LOADERS = {name: (lambda n=name: load_case(n)) for name in shipped_cases()}
LOADERS.update({
    "mixed": cases.mixed, "droop": cases.droop, "islands": cases.islands,
    "ieee14": lambda: psse_case("ieee14/ieee14.raw", "ieee14/ieee14.dyr"),
    "kundur": lambda: psse_case("kundur/kundur.raw", "kundur/kundur_full.dyr"),
    "wecc240": lambda: psse_case("wecc240/240busWECC_2018_PSS_fixedshunt.raw", "wecc240/240busWECC_2018_PSS_mod.dyr"),
})


@pytest.mark.parametrize("name", list(LOADERS))
def test_flat_run(name):
    s = System(LOADERS[name]())
    tr = integrate(s, [], 20.0)
    assert tr.status == "ok", tr.message
    assert tr.t[-1] == pytest.approx(20.0)
    assert np.max(np.abs(tr.signals["OMEGA"] - 1.0)) < 1e-8
    assert np.max(np.abs(tr.V - tr.V[0])) < 1e-8
    assert tr.stats["step_rejections"] == 0
