"""The per-unit sparse LU (engine/unitlu.py) against numpy's dense solves, and the
property that makes it safe to reorder per run: same inputs, same numbers."""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen.engine import unitlu
from pfscreen.engine.events import Event
from pfscreen.engine.integrator import Options
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from tests.validation.support import PSSE_REFS, psse_case

M = 32
SPARSE = unitlu.DENSE_MAX + 1     # the smallest block the sparse LU takes


def _arrays(ng=1, m=M):
    """The unit-pattern arrays of one EL tuple (kernels.build_and_factor's layout)."""
    return dict(Fu=np.zeros((ng, m, m)), Lc=np.zeros((ng, m * m)), Uc=np.zeros((ng, m * m)), Dg=np.zeros((ng, m)),
                Fw=np.zeros((m, m)), perm=np.zeros((ng, m), np.int64), ipos=np.zeros((ng, m), np.int64),
                pat=np.zeros((ng, m, m), np.uint8), opat=np.zeros((ng, m, m), np.uint8),
                nbr=np.zeros((ng, m * m), np.int64), cnt=np.zeros((ng, m), np.int64),
                usym=np.zeros(ng, np.int64), umode=np.zeros(ng, np.int64), piv=np.zeros(m, np.int64),
                fidx=np.zeros((ng, m * m, 2), np.int32), ftot=np.zeros(ng, np.int64))


def _factor(a, A, u=0):
    return unitlu.factor(u, A.shape[0], np.ascontiguousarray(A), a["Fw"], a["Fu"], a["Lc"], a["Uc"], a["Dg"],
                         a["perm"], a["ipos"], a["pat"],
                         a["opat"], a["nbr"], a["cnt"], a["usym"], a["umode"], a["piv"], a["fidx"], a["ftot"])


def _solve(a, b, transposed=False, u=0, o=3):
    """The solve on a segment at offset o of a longer vector, the rest left untouched."""
    v = np.full(M + 2 * o, 9.0)
    v[o:o + len(b)] = b
    f = unitlu.solve_t if transposed else unitlu.solve
    f(u, len(b), v, o, a["Fu"], a["Lc"], a["Uc"], a["Dg"], a["fidx"], a["ftot"], a["umode"], np.zeros(M))
    assert (v[:o] == 9.0).all() and (v[o + len(b):] == 9.0).all()
    return v[o:o + len(b)]


def _block(rng, n, density=0.15, c=0.005):
    """I - c J with a sparse J like a unit's (a few couplings per state, stiff entries)."""
    J = np.where(rng.random((n, n)) < density, rng.normal(0, 50.0, (n, n)), 0.0)
    return np.eye(n) - c * J


@pytest.mark.parametrize("seed", range(6))
def test_solves_match_dense(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(SPARSE, M + 1))
    A = _block(rng, n)
    a = _arrays()
    assert _factor(a, A) and a["umode"][0] == 0
    b = rng.normal(size=n)
    assert np.allclose(_solve(a, b), np.linalg.solve(A, b), rtol=0, atol=1e-12 * np.abs(b).max() * 10)
    assert np.allclose(_solve(a, b, True), np.linalg.solve(A.T, b), rtol=0, atol=1e-11)
    # the LU works on the pattern: fewer stored entries than the dense block
    assert a["pat"][0, :n, :n].sum() < n * n


def test_a_new_nonzero_redoes_the_ordering():
    rng = np.random.default_rng(7)
    n = SPARSE + 4
    A = _block(rng, n, density=0.1)
    a = _arrays()
    assert _factor(a, A) and a["usym"][0] == 1
    assert _factor(a, A) and a["usym"][0] == 1          # same pattern: no symbolic step
    B = A.copy()
    i, j = next((i, j) for i in range(n) for j in range(n) if a["pat"][0, a["ipos"][0, i], a["ipos"][0, j]] == 0)
    B[i, j] = 0.3                                         # outside the filled pattern
    assert _factor(a, B) and a["usym"][0] == 2
    b = rng.normal(size=n)
    assert np.allclose(_solve(a, b), np.linalg.solve(B, b), atol=1e-12)


def test_a_zero_pivot_falls_back_to_the_dense_inverse():
    # a permutation-like block: every diagonal entry zero, the unpivoted LU cannot start
    n = SPARSE + 2
    A = np.zeros((n, n))
    for r in range(n):
        A[r, (r + 1) % n] = 1.0 + r
    A[0, 0] = 0.0
    a = _arrays()
    assert _factor(a, A) and a["umode"][0] == 1
    b = np.arange(1.0, n + 1)
    assert np.allclose(_solve(a, b), np.linalg.solve(A, b), atol=1e-12)
    assert np.allclose(_solve(a, b, True), np.linalg.solve(A.T, b), atol=1e-12)


def test_singular_block_is_refused():
    for n in (3, SPARSE):
        assert not _factor(_arrays(), np.ones((n, n)))


def test_small_blocks_stay_dense():
    rng = np.random.default_rng(3)
    A = _block(rng, unitlu.DENSE_MAX)
    a = _arrays()
    assert _factor(a, A) and a["umode"][0] == 1
    b = rng.normal(size=len(A))
    assert np.allclose(_solve(a, b), np.linalg.solve(A, b), atol=1e-12)
    assert np.allclose(_solve(a, b, True), np.linalg.solve(A.T, b), atol=1e-12)


def test_same_numbers_whatever_ran_before():
    """A run's orderings come from its own Jacobians (System.reset forgets them), so a run
    after another contingency is bit-identical to the same run in a fresh process."""
    ref = PSSE_REFS["ieeest"]
    s = System(psse_case(ref))
    ev = [Event(1.0, "open", ref.branch)]
    first = integrate(s, ev, 3.0, Options(h=0.005))
    other = integrate(s, [Event(0.5, "fault", "102", x=0.01), Event(0.6, "clear_fault", "102")], 3.0, Options(h=0.005))
    assert other.status == "ok"
    s.EL[13][:] = 7                                           # as if ordered by the last run
    s.EL[10][:] = 1
    s.reset()
    assert not s.EL[13].any() and not s.EL[10].any()          # forgotten: the next run orders afresh
    again = integrate(s, ev, 3.0, Options(h=0.005))
    assert np.array_equal(first.t, again.t) and np.array_equal(first.delta, again.delta)
    assert np.array_equal(first.V, again.V)
