"""The cold-cache parallel compilation plan (engine/precompile.py): which kernels go to
which child. (No timing here: scripts/bench_kernels.py measures.)"""

from __future__ import annotations

import pytest

from pfscreen import load_case
from pfscreen.engine import precompile
from pfscreen.models import registry


def _case(models):
    """A stand-in with the generator fields _case_families reads."""
    class Dev:
        def __init__(self, model):
            self.model = model

    class Gen:
        def __init__(self, m, e, g, s):
            self.in_service = True
            self.machine, self.exciter, self.governor, self.stabilizer = (Dev(x) if x else None for x in (m, e, g, s))

    class Case:
        generators = [Gen(*row) for row in models]
    return Case()


@pytest.fixture
def cold(monkeypatch):
    monkeypatch.setattr(precompile, "_cached", lambda disp, sig=None: False)


def test_warm_cache_plans_nothing():
    # the test session has compiled (or loaded) these already
    from pfscreen import Simulator, load_case
    Simulator(load_case("smib"))
    assert precompile._plan(_case([("classical", None, None, None)])) is None


ENGINE = sorted(precompile._engine_parts())


def _resources(name):
    """The compiled functions an item may compile (and write to the cache)."""
    parts = precompile._engine_parts()
    entries = parts[name][0] if name in parts else [registry.family(name).kernel]
    return set().union(*(precompile._callees(d) for d in entries))


def test_groups_share_no_compiled_function(cold):
    case = _case([("GENROU", "IEEET1", "GGOV1", "IEEEST"), ("GENSAL", "ESDC1A", "HYGOV", None),
                  ("GENROU", "ESST4B", "IEEEG1", "ST2CUT")])
    plan = precompile._plan(case)
    assert plan is not None and len(plan) == 2
    names = plan[0] + plan[1]
    assert sorted(names) == sorted(ENGINE + ["GENROU", "GENSAL", "IEEET1", "ESDC1A", "GGOV1", "IEEEST",
                                             "ST2CUT", "ESST4B", "HYGOV", "IEEEG1"])
    # families reaching a common non-inlined helper are in the same child
    for a, b in (("GENROU", "GENSAL"), ("IEEET1", "ESDC1A"), ("IEEEST", "ST2CUT")):
        assert (a in plan[0]) == (b in plan[0]), (a, b)
    res = [set().union(*(_resources(n) for n in p)) for p in plan]
    assert not (res[0] & res[1])


def test_engine_parts_share_nothing():
    # the integrator reaches the residual and the factorization only through pointers
    a, b, c = (_resources(n) for n in ENGINE)
    assert not (a & b) and not (a & c) and not (b & c)


def test_one_kernel_for_several_models(cold):
    # EXAC1, EXAC2 and ESAC1A share one kernel: compiled once, under one name
    plan = precompile._plan(_case([("GENROU", "EXAC1", None, None), ("GENROU", "EXAC2", None, None),
                                   ("GENROU", "ESAC1A", None, None)]))
    names = plan[0] + plan[1]
    assert sum(n in names for n in ("EXAC1", "EXAC2", "ESAC1A")) == 1


def test_engine_is_split_over_both_children(cold):
    # ieee11's few cheap families: the engine's parts are what is worth sharing out
    plan = precompile._plan(_case([("two_axis", "ieee_dc1", "tg2", None)]))
    assert plan is not None
    assert all(any(n in ENGINE for n in p) for p in plan)


def test_precompiled_signatures_are_those_used():
    """What a child compiles must be what the parent then loads: the engine table's type
    and run_segments' signature as integrate calls it (with events and without)."""
    from numba import typeof
    from pfscreen.engine.events import Event
    from pfscreen.engine.integrator import run_segments
    from pfscreen.engine.kernels import engine_table_type
    from pfscreen.engine.simulation import integrate, run_segments_signature
    from pfscreen.engine.system import System
    from pfscreen.io.cases import parse_case_text
    s = System(parse_case_text(precompile._WARMUP_CASE))
    assert typeof(s.ENG) == engine_table_type(s.z0, s.FAM, s.UN, s.NET, s.MON, s.LU, s.EL)
    integrate(s, [Event(1.0, "fault", "2", x=0.01), Event(1.05, "clear_fault", "2")], 1.2, states=True)
    assert run_segments_signature(s) in run_segments.signatures
    big = System(load_case("ieee11"))
    assert run_segments_signature(big) == run_segments_signature(s)


def test_turned_off(monkeypatch):
    monkeypatch.setenv(precompile.ENV, "0")
    precompile.start(_case([("GENROU", None, None, None)]))
    assert not precompile._pending
