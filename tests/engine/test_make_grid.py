"""The synthetic bench grid (``scripts/make_grid.py``) at a small size: deterministic,
its YAML text reads back to the case built in memory, its power flow is sound and it
starts at an equilibrium that holds."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from pfscreen.engine.events import Event
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from pfscreen.io.cases import parse_case_text

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
import make_grid  # noqa: E402


@pytest.mark.parametrize("loads", ["z", "zip"])
def test_small_synthetic_grid(loads):
    doc = make_grid.generate(300, 50, seed=3, loads=loads)
    text = make_grid.to_yaml(doc)
    assert text == make_grid.to_yaml(make_grid.generate(300, 50, seed=3, loads=loads))
    case = parse_case_text(text, "g.yaml")
    mem = make_grid.to_case(doc)
    assert case.branches == mem.branches and case.loads == mem.loads and case.shunts == mem.shunts
    assert [dataclasses.replace(g, machine=dataclasses.replace(g.machine, source="")) for g in case.generators] \
        == list(mem.generators)
    assert len(case.buses) == 300 and len(case.generators) == 50
    s = System(case)
    vm = np.abs(s.pf.V)
    assert 0.93 < vm.min() and vm.max() < 1.08
    tr = integrate(s, [Event(0.5, "fault", "10"), Event(0.6, "clear_fault", "10")], 3.0)
    assert tr.status == "ok"
    assert np.max(np.abs(tr.signals["OMEGA"][0] - 1.0)) == 0.0
