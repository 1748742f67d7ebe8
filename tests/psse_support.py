"""Helpers for the PSS/E tests: where the shared cases are, and small stand-in model
families so the DYR tests do not depend on which PSS/E models pfscreen has."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pfscreen.models import base
from tests.shared_data import SHARED

PSSE = SHARED / "cases" / "psse" if SHARED else None
DATA = Path(__file__).parent / "data" / "psse"
EDGE = DATA / "raw-edge-cases"


def shared_case(rel: str) -> Path:
    """A file under shared/cases/psse, or skip the test saying what is missing."""
    if PSSE is None:
        pytest.skip("shared/cases/psse not found (set PFSCREEN_SHARED to the shared folder)")
    p = PSSE / rel
    if not p.exists():
        pytest.skip(f"{p} not present")
    return p


def _init(p, sig):
    return np.zeros((1, p.shape[1])), {}


def make_family(name: str, role: str, n: int, min_params: int | None = None, positive: tuple = (),
                check=None) -> base.Family:
    """A stand-in family with parameters p1..pn (``positive`` lists 1-based indices
    that must be > 0)."""
    lo = n if min_params is None else min_params
    params = tuple(base.Param(f"p{k}", "pu", "", default=None if k <= lo else 0.0, positive=k in positive)
                   for k in range(1, n + 1))
    outputs = base.ROLE_OUTPUT[role]
    return base.Family(name=name, role=role, params=params, states=("x",), inputs=(), outputs=outputs,
                       initialize=_init, kernel=None, min_params=min_params, check=check)


# DYR parameter counts of the PSS/E models in the shared cases (PSS/E Model Library)
STANDARD = {
    "GENROU": ("machine", 14), "GENSAL": ("machine", 12), "GENCLS": ("machine", 2),
    "SEXS": ("exciter", 6), "ESST3A": ("exciter", 21), "EXST1": ("exciter", 12), "EXDC2": ("exciter", 16),
    "IEEET1": ("exciter", 14), "TGOV1": ("governor", 7), "GAST": ("governor", 9), "HYGOV": ("governor", 12),
    "IEEEG1": ("governor", 22), "IEEEST": ("stabilizer", 19), "ST2CUT": ("stabilizer", 20),
}


def install_families(monkeypatch, names=None, extra: dict | None = None):
    """Make ``registry.family`` know (only) the given stand-in families."""
    from pfscreen.models import registry
    fams = {k: make_family(k, *STANDARD[k]) for k in (STANDARD if names is None else names)}
    for k, v in (extra or {}).items():
        fams[k] = v
    monkeypatch.setattr(registry, "family", lambda name: fams.get(str(name).strip().upper()))
    monkeypatch.setattr(registry, "role_of", lambda name: (fams[str(name).strip().upper()].role
                                                           if str(name).strip().upper() in fams else None))
    monkeypatch.setattr(registry, "names", lambda: sorted(fams))
    return fams
