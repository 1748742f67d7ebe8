"""Sparse direct solution of the network equations: 2×2-block LU with a static
minimum-degree ordering.

The Newton matrix of the network (after the device states are eliminated unit by unit)
has one 2×2 real block per pair of buses coupled by a branch or a unit: rows (Re, Im)
of a bus's current mismatch, columns (vr, vi) of a bus voltage. Its pattern is fixed
for a case (every branch, in service or not, and every unit's coupling is in it; an open
branch or a tripped unit only zeroes values), so the ordering and the symbolic
factorization are done once (``Symbolic``), and each refactorization is a tight loop
over precomputed block triples (``factor``). No pivoting beyond the 2×2 diagonal block:
the diagonal blocks of a bus admittance matrix are dominant (|Y_kk| ≥ Σ|Y_kj| for
passive networks), which is what power-flow and stability programs rely on too.

Cost: the ordering is O(Σ d²) in Python once per pattern; ``factor`` is Σ_k |N_k|²
block updates (N_k the not-yet-eliminated neighbours of pivot k); ``solve`` is
Σ_k |N_k| block products.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
from numba import njit

from pfscreen.models.scratch import noref


@dataclass
class Symbolic:
    """Ordering and filled block pattern of a symmetric bus graph.

    ``slot(i, j)`` numbers every stored block (diagonal, original off-diagonal and
    fill-in, both triangles). Arrays are numba-ready (int64)."""
    n: int
    order: np.ndarray          # pivot sequence (bus indices)
    diag: np.ndarray           # (n,) slot of block (k, k)
    nb_ptr: np.ndarray         # (n+1,) CSR over pivot positions: the pivot's later neighbours
    nb_bus: np.ndarray         # neighbour bus j of pivot k
    nb_low: np.ndarray         # slot (j, k): the L block
    nb_up: np.ndarray          # slot (k, j): the U block
    tr_ptr: np.ndarray         # (n+1,) CSR over pivot positions: update triples
    tr: np.ndarray             # (ntr, 3): slot(i, j) -= slot(i, k) · slot(k, j)
    nslot: int
    _map: dict

    def slot(self, i: int, j: int) -> int:
        return self._map[(i, j)]

    def slots(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        m = self._map
        return np.fromiter((m[(int(i), int(j))] for i, j in zip(rows, cols)), dtype=np.int64, count=len(rows))

    @property
    def fill(self) -> int:
        """Stored off-diagonal blocks (both triangles), original and fill-in."""
        return self.nslot - self.n


def analyze(n: int, rows: np.ndarray, cols: np.ndarray) -> Symbolic:
    """Minimum-degree ordering and symbolic factorization of the pattern given by the
    block entries (rows[k], cols[k]) (symmetrized; the diagonal is always stored).
    Ties are broken by the lower bus index, so the result is deterministic."""
    adj: list[set[int]] = [set() for _ in range(n)]
    for i, j in zip(rows.tolist(), cols.tolist()):
        if i != j:
            adj[i].add(j)
            adj[j].add(i)
    heap = [(len(a), i) for i, a in enumerate(adj)]
    heapq.heapify(heap)
    done = np.zeros(n, bool)
    order: list[int] = []
    later: list[list[int]] = [[] for _ in range(n)]
    while heap:
        d, v = heapq.heappop(heap)
        if done[v] or d != len(adj[v]):
            continue                      # stale heap entry
        done[v] = True
        order.append(v)
        nb = adj[v]
        later[v] = sorted(nb)
        for a in nb:
            s = adj[a]
            s.discard(v)
            s |= nb
            s.discard(a)
            heapq.heappush(heap, (len(s), a))
        adj[v] = set()
    assert len(order) == n
    # slots: diagonal first, then (k, j) and (j, k) for every later neighbour j of k
    m: dict[tuple[int, int], int] = {(i, i): i for i in range(n)}
    for k in order:
        for j in later[k]:
            if (k, j) not in m:
                m[(k, j)] = len(m)
                m[(j, k)] = len(m)
    nb_ptr = np.zeros(n + 1, np.int64)
    nb_bus, nb_low, nb_up = [], [], []
    tr_ptr = np.zeros(n + 1, np.int64)
    tr = []
    for p, k in enumerate(order):
        nbk = later[k]
        nb_ptr[p + 1] = nb_ptr[p] + len(nbk)
        nb_bus += nbk
        nb_low += [m[(j, k)] for j in nbk]
        nb_up += [m[(k, j)] for j in nbk]
        for i in nbk:
            sik = m[(i, k)]
            for j in nbk:
                tr.append((m[(i, j)], sik, m[(k, j)]))
        tr_ptr[p + 1] = len(tr)
    a = lambda v: np.asarray(v, dtype=np.int64)
    return Symbolic(n, a(order), a(range(n)), nb_ptr, a(nb_bus), a(nb_low), a(nb_up), tr_ptr,
                    np.asarray(tr, dtype=np.int64).reshape(-1, 3), len(m), m)


@njit(cache=True, inline="always", error_model="numpy")
def _inv2(a, out):
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    if det == 0.0 or not np.isfinite(det):
        return False
    r = 1.0 / det
    out[0, 0] = a[1, 1] * r
    out[0, 1] = -a[0, 1] * r
    out[1, 0] = -a[1, 0] * r
    out[1, 1] = a[0, 0] * r
    return True


@njit(cache=True, error_model="numpy")
def factor(lu, dinv, order, diag, nb_ptr, nb_low, tr_ptr, tr):
    """In-place block LU of ``lu`` (nslot, 2, 2) in the symbolic pattern: afterwards the
    lower slots hold L (unit block diagonal implied), the upper slots U, and ``dinv`` the
    inverses of U's diagonal blocks. False if a pivot block is singular."""
    lu, dinv = noref(lu), noref(dinv)       # row views below without reference counts (models/scratch.py)
    t00 = t01 = t10 = t11 = 0.0
    for p in range(order.shape[0]):
        k = order[p]
        if not _inv2(lu[diag[k]], dinv[k]):
            return False
        d = dinv[k]
        for q in range(nb_ptr[p], nb_ptr[p + 1]):
            s = nb_low[q]
            a00, a01, a10, a11 = lu[s, 0, 0], lu[s, 0, 1], lu[s, 1, 0], lu[s, 1, 1]
            lu[s, 0, 0] = a00 * d[0, 0] + a01 * d[1, 0]
            lu[s, 0, 1] = a00 * d[0, 1] + a01 * d[1, 1]
            lu[s, 1, 0] = a10 * d[0, 0] + a11 * d[1, 0]
            lu[s, 1, 1] = a10 * d[0, 1] + a11 * d[1, 1]
        for q in range(tr_ptr[p], tr_ptr[p + 1]):
            sij, sik, skj = tr[q, 0], tr[q, 1], tr[q, 2]
            t00 = lu[sik, 0, 0] * lu[skj, 0, 0] + lu[sik, 0, 1] * lu[skj, 1, 0]
            t01 = lu[sik, 0, 0] * lu[skj, 0, 1] + lu[sik, 0, 1] * lu[skj, 1, 1]
            t10 = lu[sik, 1, 0] * lu[skj, 0, 0] + lu[sik, 1, 1] * lu[skj, 1, 0]
            t11 = lu[sik, 1, 0] * lu[skj, 0, 1] + lu[sik, 1, 1] * lu[skj, 1, 1]
            lu[sij, 0, 0] -= t00
            lu[sij, 0, 1] -= t01
            lu[sij, 1, 0] -= t10
            lu[sij, 1, 1] -= t11
    return True


@njit(cache=True, error_model="numpy")
def solve(lu, dinv, order, nb_ptr, nb_bus, nb_low, nb_up, b):
    """Solve in place for b (n, 2) with the factors from ``factor``."""
    lu, dinv = noref(lu), noref(dinv)       # row views below without reference counts (models/scratch.py)
    n = order.shape[0]
    for p in range(n):
        k = order[p]
        b0, b1 = b[k, 0], b[k, 1]
        for q in range(nb_ptr[p], nb_ptr[p + 1]):
            i, s = nb_bus[q], nb_low[q]
            b[i, 0] -= lu[s, 0, 0] * b0 + lu[s, 0, 1] * b1
            b[i, 1] -= lu[s, 1, 0] * b0 + lu[s, 1, 1] * b1
    for p in range(n - 1, -1, -1):
        k = order[p]
        r0, r1 = b[k, 0], b[k, 1]
        for q in range(nb_ptr[p], nb_ptr[p + 1]):
            j, s = nb_bus[q], nb_up[q]
            r0 -= lu[s, 0, 0] * b[j, 0] + lu[s, 0, 1] * b[j, 1]
            r1 -= lu[s, 1, 0] * b[j, 0] + lu[s, 1, 1] * b[j, 1]
        d = dinv[k]
        b[k, 0] = d[0, 0] * r0 + d[0, 1] * r1
        b[k, 1] = d[1, 0] * r0 + d[1, 1] * r1


@njit(cache=True, error_model="numpy")
def solve_transposed(lu, dinv, order, nb_ptr, nb_bus, nb_low, nb_up, b):
    """Solve Sᵀ x = b in place for b (n, 2) with the factors S = L U from ``factor``
    (Uᵀ w = b forward in pivot order, then Lᵀ x = w backward): the adjoint's solve."""
    lu, dinv = noref(lu), noref(dinv)       # row views below without reference counts (models/scratch.py)
    n = order.shape[0]
    for p in range(n):
        k = order[p]
        d = dinv[k]
        b0, b1 = b[k, 0], b[k, 1]
        w0 = d[0, 0] * b0 + d[1, 0] * b1
        w1 = d[0, 1] * b0 + d[1, 1] * b1
        b[k, 0], b[k, 1] = w0, w1
        for q in range(nb_ptr[p], nb_ptr[p + 1]):
            j, s = nb_bus[q], nb_up[q]
            b[j, 0] -= lu[s, 0, 0] * w0 + lu[s, 1, 0] * w1
            b[j, 1] -= lu[s, 0, 1] * w0 + lu[s, 1, 1] * w1
    for p in range(n - 1, -1, -1):
        k = order[p]
        r0, r1 = b[k, 0], b[k, 1]
        for q in range(nb_ptr[p], nb_ptr[p + 1]):
            j, s = nb_bus[q], nb_low[q]
            r0 -= lu[s, 0, 0] * b[j, 0] + lu[s, 1, 0] * b[j, 1]
            r1 -= lu[s, 0, 1] * b[j, 0] + lu[s, 1, 1] * b[j, 1]
        b[k, 0], b[k, 1] = r0, r1
