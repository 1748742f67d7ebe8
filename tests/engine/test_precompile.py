"""The cold-cache parallel compilation plan (engine/precompile.py): which kernels go to
which child. (No timing here: scripts/bench_kernels.py measures.)"""

from __future__ import annotations

import pytest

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


def test_groups_share_no_compiled_function(cold):
    case = _case([("GENROU", "IEEET1", "GGOV1", "IEEEST"), ("GENSAL", "ESDC1A", "HYGOV", None),
                  ("GENROU", "ESST4B", "IEEEG1", "ST2CUT")])
    plan = precompile._plan(case)
    assert plan is not None and len(plan) == 2
    names = plan[0] + plan[1]
    assert sorted(names) == sorted(["engine", "GENROU", "GENSAL", "IEEET1", "ESDC1A", "GGOV1", "IEEEST",
                                    "ST2CUT", "ESST4B", "HYGOV", "IEEEG1"])
    # families reaching a common non-inlined helper are in the same child
    for a, b in (("GENROU", "GENSAL"), ("IEEET1", "ESDC1A"), ("IEEEST", "ST2CUT")):
        assert (a in plan[0]) == (b in plan[0]), (a, b)
    res = [set().union(*(precompile._callees(registry.family(n).kernel) for n in p if n != "engine"))
           for p in plan]
    assert not (res[0] & res[1])


def test_one_kernel_for_several_models(cold):
    # EXAC1, EXAC2 and ESAC1A share one kernel: compiled once, under one name
    plan = precompile._plan(_case([("GENROU", "EXAC1", None, None), ("GENROU", "EXAC2", None, None),
                                   ("GENROU", "ESAC1A", None, None)]))
    names = plan[0] + plan[1]
    assert sum(n in names for n in ("EXAC1", "EXAC2", "ESAC1A")) == 1


def test_uneven_work_stays_in_process(cold):
    # the engine and a few cheap families (ieee11's): one child would wait for the other
    assert precompile._plan(_case([("two_axis", "ieee_dc1", "tg2", None)])) is None


def test_turned_off(monkeypatch):
    monkeypatch.setenv(precompile.ENV, "0")
    precompile.start(_case([("GENROU", None, None, None)]))
    assert not precompile._pending
