"""Sparse LU of each unit's state block A_xx (the per-unit elimination of
``kernels.build_and_factor``).

A unit's block couples its machine, exciter, governor and stabilizer states: up to ~35
states, of which each depends on a few (about 11 % of the entries are nonzero on
ACTIVSg2000). A dense explicit inverse costs n³ per unit and refactorization; this LU
works on the unit's pattern only:

- **Pattern.** Every entry seen nonzero in the current run (``opat``, original state
  order). A factorization that meets a nonzero outside the filled pattern redoes the
  symbolic step with it added, so a pattern that grows with the modes (a limiter
  releasing, a signal leaving zero) is picked up where it appears. ``System.reset``
  empties the patterns at the start of every run, so the ordering, and with it the round-off, depends
  on that run alone: same inputs, same numbers, whatever ran before in the process.
- **Symbolic.** Minimum-degree ordering of the symmetrized pattern (ties to the lower
  state index) and its elimination graph: for pivot position k, the later positions
  ``nbr[u, k, :cnt[u, k]]`` that hold L's column and U's row (symmetric filled pattern).
- **Small blocks** (at most ``DENSE_MAX`` states) keep the dense explicit inverse.
- **Numeric.** No pivoting: A_xx = M - c ∂f/∂x is dominated by its unit diagonal on
  differential rows. A pivot below ``PIVOT_TOL`` times the block's largest entry (or not
  finite) makes the unit fall back to the dense explicit inverse with partial pivoting
  for that factorization (``umode[u] = 1``), so a badly ordered or nearly singular block
  is still solved exactly.

Storage: pivot by pivot, one run per unit: pivot position k's ``cnt[u, k]`` entries of
L's column and U's row are ``Lc[u, o + a]``, ``Uc[u, o + a]`` at the positions
``nbr[u, o + a]`` (o = Σ_{j<k} cnt[u, j]); U's row is stored divided by its pivot
(U = D (I + Ũ)), and ``Dg[u, i]`` is the inverse pivot of state i. A unit's factors are
contiguous (~70 entries on ACTIVSg2000, a few cache lines: stored a row of the m×m slab
per pivot they took one line each, and a solve waited on memory).
``fidx[u, a]`` = (state of entry a's pivot, state of its row/column) and ``ftot[u]`` the
entry count, both from the symbolic step: a substitution is then one loop over the
entries in state order, with no permutation and no inner loop per pivot (the pivots'
few entries each, 0 to 5, made the loop exits unpredictable: a solve took 117 µs for
ACTIVSg2000's 334 units, 68 µs as one loop).
``Fu[u]`` is the explicit inverse in state order when ``umode[u] = 1``;
``perm[u, k]`` is the state at pivot position k and ``ipos`` its inverse.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.scratch import noref

PIVOT_TOL = 1e-10
DENSE_MAX = 12     # a block this small is inverted densely: its n² product vectorizes and beats
                   # the sparse solve's indexing (ieee11's units: 7.3 ms a run sparse, 6.7 dense)


@njit(cache=True, inline="always", error_model="numpy")
def views(EL):
    """The per-unit elimination's arrays (System.EL) as views without a reference count,
    for the loops that call ``factor``/``solve`` once per unit (``models/scratch.py``)."""
    (Fu, Bm, Cm, Awork, vw, Wk, piv, perm, ipos, pat, opat, nbr, cnt, usym, umode, Lc, Uc, Dg, Fw, fidx,
     ftot) = EL
    return (noref(Fu), noref(Bm), noref(Cm), noref(Awork), noref(vw), noref(Wk), noref(piv), noref(perm),
            noref(ipos), noref(pat), noref(opat), noref(nbr), noref(cnt), noref(usym), noref(umode), noref(Lc),
            noref(Uc), noref(Dg), noref(Fw), noref(fidx), noref(ftot))


@njit(cache=True, error_model="numpy")
def symbolic(u, n, opat, perm, ipos, pat, nbr, cnt, usym, fidx, ftot):
    """Minimum-degree ordering and filled pattern of unit u's block from ``opat[u]``, and
    the substitutions' entry list (fidx, ftot)."""
    adj = np.zeros((n, n), np.bool_)
    for r in range(n):
        for c in range(n):
            if r != c and (opat[u, r, c] != 0 or opat[u, c, r] != 0):
                adj[r, c] = True
    done = np.zeros(n, np.bool_)
    for k in range(n):
        best, bd = -1, n + 1
        for v in range(n):
            if not done[v]:
                d = 0
                for w in range(n):
                    if adj[v, w] and not done[w]:
                        d += 1
                if d < bd:
                    best, bd = v, d
        perm[u, k] = best
        ipos[u, best] = k
        done[best] = True
        # eliminating ``best`` connects its remaining neighbours (the fill)
        for a in range(n):
            if adj[best, a] and not done[a]:
                for b in range(n):
                    if b != a and adj[best, b] and not done[b]:
                        adj[a, b] = True
    for i in range(n):
        for j in range(n):
            pat[u, i, j] = 0
    off = 0
    for k in range(n):
        v = perm[u, k]
        pat[u, k, k] = 1
        c = 0
        for j in range(k + 1, n):
            if adj[v, perm[u, j]]:
                nbr[u, off + c] = j
                fidx[u, off + c, 0] = v
                fidx[u, off + c, 1] = perm[u, j]
                c += 1
                pat[u, k, j] = 1
                pat[u, j, k] = 1
        cnt[u, k] = c
        off += c
    ftot[u] = off
    usym[u] += 1


@njit(cache=True, error_model="numpy")
def _dense_inverse(A, n, Ainv, piv):
    """Explicit inverse of A[:n, :n] into Ainv by Gauss-Jordan elimination with partial
    pivoting; False if singular."""
    for i in range(n):
        for j in range(n):
            Ainv[i, j] = A[i, j]
    for k in range(n):
        p = k
        m = abs(Ainv[k, k])
        for i in range(k + 1, n):
            if abs(Ainv[i, k]) > m:
                m = abs(Ainv[i, k])
                p = i
        if m == 0.0 or not np.isfinite(m):
            return False
        piv[k] = p
        if p != k:
            for j in range(n):
                Ainv[k, j], Ainv[p, j] = Ainv[p, j], Ainv[k, j]
        inv = 1.0 / Ainv[k, k]
        Ainv[k, k] = 1.0
        for j in range(n):
            Ainv[k, j] *= inv
        for i in range(n):
            if i != k:
                f = Ainv[i, k]
                if f != 0.0:
                    Ainv[i, k] = 0.0
                    for j in range(n):
                        Ainv[i, j] -= f * Ainv[k, j]
    # the row swaps of A are column swaps of its inverse, undone in reverse order
    for k in range(n - 1, -1, -1):
        p = piv[k]
        if p != k:
            for i in range(n):
                Ainv[i, k], Ainv[i, p] = Ainv[i, p], Ainv[i, k]
    return True


@njit(cache=True, error_model="numpy")
def factor(u, n, A, Fw, Fu, Lc, Uc, Dg, perm, ipos, pat, opat, nbr, cnt, usym, umode, piv, fidx, ftot):
    """Factorize unit u's block A[:n, :n] (state order; Fw an n×n scratch): the sparse
    factors into Lc, Uc, Dg (or, dense, the inverse into Fu[u]). False if singular."""
    if n <= DENSE_MAX:
        umode[u] = 1
        return _dense_inverse(A, n, Fu[u], piv)
    amax = 0.0
    grow = usym[u] == 0
    for r in range(n):
        for c in range(n):
            a = A[r, c]
            if a != 0.0:
                if abs(a) > amax:
                    amax = abs(a)
                if opat[u, r, c] == 0:
                    opat[u, r, c] = 1
                    if not grow and pat[u, ipos[u, r], ipos[u, c]] == 0:
                        grow = True
    if grow:
        symbolic(u, n, opat, perm, ipos, pat, nbr, cnt, usym, fidx, ftot)
    for r in range(n):
        pr = ipos[u, r]
        for c in range(n):
            Fw[pr, ipos[u, c]] = A[r, c]
    tiny = PIVOT_TOL * amax
    ok = amax > 0.0 and np.isfinite(amax)
    k, off = 0, 0
    while ok and k < n:
        d = Fw[k, k]
        if not abs(d) > tiny or not np.isfinite(d):
            ok = False
            break
        inv = 1.0 / d
        Dg[u, perm[u, k]] = inv
        m = cnt[u, k]
        for b in range(m):
            Uc[u, off + b] = Fw[k, nbr[u, off + b]]
        for a in range(m):
            i = nbr[u, off + a]
            li = Fw[i, k] * inv
            Lc[u, off + a] = li
            if li != 0.0:
                for b in range(m):
                    Fw[i, nbr[u, off + b]] -= li * Uc[u, off + b]
        for b in range(m):
            Uc[u, off + b] *= inv
        k += 1
        off += m
    if ok:
        umode[u] = 0
        return True
    umode[u] = 1
    return _dense_inverse(A, n, Fu[u], piv)


@njit(cache=True, inline="always", error_model="numpy")
def _dense_apply(Fb, n, v, o, w, transposed):
    """v[o:o+n] = Fb v (or Fbᵀ v): a unit factorized densely holds its explicit inverse."""
    for r in range(n):
        acc = 0.0
        for c in range(n):
            acc += (Fb[c, r] if transposed else Fb[r, c]) * v[o + c]
        w[r] = acc
    for r in range(n):
        v[o + r] = w[r]


@njit(cache=True, inline="always", error_model="numpy")
def _substitute(u, n, v, o, X, Y, Dg, fidx, ftot):
    """v[o:o+n] = (I + Y)⁻¹ Dg (I + X)⁻¹ v over the entry list: X's entries below the
    diagonal (forward, pivots ascending), Y's above it (backward, pivots descending)."""
    t = ftot[u]
    for a in range(t):
        v[o + fidx[u, a, 1]] -= X[u, a] * v[o + fidx[u, a, 0]]
    for i in range(n):
        v[o + i] *= Dg[u, i]
    for a in range(t - 1, -1, -1):
        v[o + fidx[u, a, 0]] -= Y[u, a] * v[o + fidx[u, a, 1]]


@njit(cache=True, error_model="numpy")
def solve(u, n, v, o, Fu, Lc, Uc, Dg, fidx, ftot, umode, w):
    """v[o:o+n] = A_u⁻¹ v[o:o+n] (state order), with the factors of ``factor``; w
    scratch (≥ n). P A Pᵀ = L D (I + Ũ): forward with L, the inverse pivots, backward
    with Ũ."""
    if umode[u] != 0:
        _dense_apply(Fu[u], n, v, o, w, False)
    else:
        _substitute(u, n, v, o, Lc, Uc, Dg, fidx, ftot)


@njit(cache=True, error_model="numpy")
def solve_t(u, n, v, o, Fu, Lc, Uc, Dg, fidx, ftot, umode, w):
    """v[o:o+n] = A_u⁻ᵀ v[o:o+n] (state order): (P A Pᵀ)ᵀ = (I + Ũ)ᵀ D Lᵀ, forward with
    Ũᵀ, the inverse pivots, backward with Lᵀ."""
    if umode[u] != 0:
        _dense_apply(Fu[u], n, v, o, w, True)
    else:
        _substitute(u, n, v, o, Uc, Lc, Dg, fidx, ftot)
