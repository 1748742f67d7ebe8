"""Compiled core of the engine: the DAE residual through the family kernels, the
Newton matrix with device states eliminated unit by unit, and its solution.

Unknowns z = [x; y]: x the device states, unit by unit (each unit's states contiguous),
y the bus voltages (vr, vi) interleaved, two per bus. The residual F(z) holds, for each
state, dx/dt (or an algebraic residual where the family says so) and, for each bus, the
current mismatch I_injected − (Y V) (real, imaginary), or V itself at a de-energized bus.

Per unit the families' partial derivatives are composed into ``jloc[u]`` = ∂f/∂(local
variables): the unit's states, then (vr, vi) of its local buses (the terminal bus first,
then the ends of its monitored branches). The Newton matrix of the trapezoidal step,

    [ A_xx  A_xy ] [Δx]   [R_x]        A_xx = M - c ∂f/∂x,  A_xy = -c ∂f/∂y   (c = h/2)
    [ A_yx  A_yy ] [Δy] = [R_y]        (M = 1 on differential rows, algebraic rows: ∂f)

is block-diagonal in A_xx (one block per unit), so each unit is eliminated exactly (a
sparse LU of its block, ``engine/unitlu.py``):
the network sees S_u = ∂I_u/∂y - ∂I_u/∂x A_xx⁻¹ A_xy at its terminal bus, and the network
matrix is factorized by the block LU of ``network/sparse.py``.

Data come in tuples built by ``engine/system.py``: FAM (the family instances), UN (units
and signals), NET (network), MON (the paper's monitored branches), LU (the factorization).
"""

from __future__ import annotations

import warnings

import numpy as np
from numba import carray, njit, types
from numba.core.errors import NumbaExperimentalFeatureWarning
from numba.extending import intrinsic
from numba.typed import List

from pfscreen.engine import unitlu
from pfscreen.models.base import F, JAC, KERNEL_SIG, SIG, UPDATE, Y
from pfscreen.models.scratch import f8ptr as _f8ptr, i8ptr as _i8ptr, keep, noref
from pfscreen.network.sparse import factor, solve

S_VTR, S_VTI, S_VT, S_ITR, S_ITI = SIG["VTR"], SIG["VTI"], SIG["VT"], SIG["ITR"], SIG["ITI"]
S_PE, S_QE, S_DPREF = SIG["PE"], SIG["QE"], SIG["DPREF"]
PEQE = -1          # pseudo family call: PE, QE from the terminal voltage and current
DPCOL = 16         # evaluate flag (with JAC): the last column of gsig/jloc is ∂/∂DPREF (engine/adjoint.py)


# the family kernels and the engine's own kernels (engine_table) are first-class functions:
# numba warns that the feature is experimental whenever it types a tuple or call holding one
# (every run_segments call)
warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning)

_FT = types.FunctionType(KERNEL_SIG)
_LT = types.ListType(_FT)


def _one_item_list(f):
    """A typed list holding the first-class function f: filled by compiled code, the
    pointer carries the native entry point (made in Python, it would call through the C
    wrapper)."""
    out = List()
    out.append(f)
    return out


# a typed list holding the family kernel f (see system._kernel_list)
kernel_list_new = njit(_LT(_FT), cache=True)(_one_item_list)


@njit(types.void(_LT, _FT), cache=True)
def kernel_list_append(lst, f):
    lst.append(f)


# columns of FAM's meta table, one row per family instance
(M_N, M_NS, M_NU, M_NY, M_NZ, M_NM, M_NP, O_P, O_X, O_U, O_FO, O_YO, O_ZC, O_MODE,
 O_JX, O_JU, O_YX, O_YU, O_XIDX, O_UNIT, O_IN, O_OUT) = range(22)
N_META = 22


@intrinsic
def _ctz(typingctx, m):
    """Index of the lowest set bit of m (m != 0)."""
    sig = types.int64(types.int64)

    def codegen(context, builder, signature, args):
        from llvmlite import ir
        fn = builder.module.declare_intrinsic("llvm.cttz", [ir.IntType(64), ir.IntType(1)])
        return builder.call(fn, [args[0], ir.Constant(ir.IntType(1), 1)])
    return sig, codegen


# Sparse composition of the local Jacobians. A unit's signal gradients (gsig[s, u, :]) and
# Jacobian rows (jloc[u, r, :]) are dense rows of local width L but mostly zero (a bus
# voltage's gradient has 2 entries of 35 on ACTIVSg2000), so evaluate keeps a bit mask of
# each row's nonzero columns (UN[12], UN[13]; 63 columns per int64 word, so no sign bit):
# a row is cleared by its old mask, rebuilt from its terms, and the chain rule runs over
# the set bits only. Entries outside a row's mask are zero: only evaluate writes there.
MASK_BITS = 63


def jacobian_masks(gsig, jloc):
    """The (zero) nonzero masks of all-zero signal-gradient and local-Jacobian arrays."""
    nw = (gsig.shape[2] + MASK_BITS - 1) // MASK_BITS
    return np.zeros(gsig.shape[:2] + (nw,), np.int64), np.zeros(jloc.shape[:2] + (nw,), np.int64)


@njit(cache=True, inline="always", error_model="numpy")
def _set(mrow, j):
    """Mark column j of a row as (possibly) nonzero."""
    mrow[j // MASK_BITS] |= np.int64(1) << (j % MASK_BITS)


@njit(cache=True, inline="always", error_model="numpy")
def _clear(row, mrow):
    """Zero a row where its mask says, and the mask."""
    for w in range(mrow.shape[0]):
        m = mrow[w]
        while m != 0:
            row[w * MASK_BITS + _ctz(m)] = 0.0
            m &= m - 1
        mrow[w] = 0


@njit(cache=True, inline="always", error_model="numpy")
def _chain(row, mrow, a, src, msrc):
    """row += a · src over src's nonzero columns (the chain rule through one input)."""
    for w in range(mrow.shape[0]):
        m = msrc[w]
        mrow[w] |= m
        while m != 0:
            j = w * MASK_BITS + _ctz(m)
            m &= m - 1
            row[j] += a * src[j]


@njit(cache=True, inline="always", error_model="numpy")
def _row(a, i, j):
    """a[i, j, :] of a C-contiguous 3-d array as a view without a reference count (the
    helpers above take rows: a counted view would cost two atomic operations a call)."""
    n = a.shape[2]
    return carray(_f8ptr(a.ctypes.data + 8 * n * (i * a.shape[1] + j)), (n,))


@njit(cache=True, inline="always", error_model="numpy")
def _mrow(a, i, j):
    """``_row`` of an int64 mask array."""
    n = a.shape[2]
    return carray(_i8ptr(a.ctypes.data + 8 * n * (i * a.shape[1] + j)), (n,))


# Views into the flat family buffers are made with carray on their address: views without
# a reference count, which cost a few ns instead of ~25 (the buffers outlive every call:
# the System holds them).
@njit(cache=True, inline="always", error_model="numpy")
def _v2(base, o, a, b):
    return carray(_f8ptr(base + 8 * o), (a, b))


@njit(cache=True, inline="always", error_model="numpy")
def _v3(base, o, a, b, c):
    return carray(_f8ptr(base + 8 * o), (a, b, c))


@njit(cache=True, inline="always", error_model="numpy")
def _vi(base, o, a):
    return carray(_i8ptr(base + 8 * o), (a,))


@njit(cache=True, error_model="numpy")
def evaluate(z, Fz, flags, FAM, UN, NET, MON, zc):
    """F(z) into Fz (and the switching functions into zc). flags: JAC also composes the
    per-unit local Jacobians; UPDATE re-decides discrete modes (step start)."""
    (kern, meta, fb, jb, ib, calls, zc_off) = FAM
    (u_bus, u_kb, u_xs, u_ns, u_nbl, u_lb, u_alive, sig, sig0, gsig, jloc, x_alg, gm, jm) = UN
    (y_ptr, y_idx, y_val, dead, ld_ip, ld_iq, ld_sp, ld_sq, vlow, zc_pbus, zc_ibus) = NET
    (m_unit, m_a, m_b, m_yaa, m_yab, m_lam, m_p0, m_on, m_la, m_lb) = MON
    jac = (flags & JAC) != 0
    nb = dead.shape[0]
    nx = z.shape[0] - 2 * nb
    ng = u_bus.shape[0]
    nw = gm.shape[2]
    # ---- base signals -----------------------------------------------------------
    for r in range(sig.shape[0]):
        for u in range(ng):
            sig[r, u] = sig0[r, u]
    if jac:
        # the rows set here: cleared (other signals' rows are cleared when their device writes them)
        for r in (S_VTR, S_VTI, S_VT, S_DPREF):
            for u in range(ng):
                _clear(_row(gsig, r, u), _mrow(gm, r, u))
    for u in range(ng):
        b = u_bus[u]
        vr, vi = z[nx + 2 * b], z[nx + 2 * b + 1]
        vt = np.sqrt(vr * vr + vi * vi)
        sig[S_VTR, u], sig[S_VTI, u], sig[S_VT, u] = vr, vi, vt
        if jac:
            o = u_ns[u]
            gsig[S_VTR, u, o] = 1.0
            gsig[S_VTI, u, o + 1] = 1.0
            _set(_mrow(gm, S_VTR, u), o)
            _set(_mrow(gm, S_VTI, u), o + 1)
            if vt > 0.0:
                gsig[S_VT, u, o] = vr / vt
                gsig[S_VT, u, o + 1] = vi / vt
                _set(_mrow(gm, S_VT, u), o)
                _set(_mrow(gm, S_VT, u), o + 1)
    for m in range(m_unit.shape[0]):
        u = m_unit[m]
        a, bb = m_a[m], m_b[m]
        va = z[nx + 2 * a] + 1j * z[nx + 2 * a + 1]
        vb = z[nx + 2 * bb] + 1j * z[nx + 2 * bb + 1]
        ia = m_yaa[m] * va + m_yab[m] * vb
        pa = (va * np.conj(ia)).real
        k = -m_lam[m] / u_kb[u]
        sig[S_DPREF, u] += k * (m_on[m] * pa - m_p0[m])
        if jac and m_on[m] != 0.0:
            ko = k * m_on[m]
            cia = np.conj(ia)
            la, lb = u_ns[u] + m_la[m], u_ns[u] + m_lb[m]
            gsig[S_DPREF, u, la] += ko * (cia + va * np.conj(m_yaa[m])).real
            gsig[S_DPREF, u, la + 1] += ko * (1j * cia - 1j * va * np.conj(m_yaa[m])).real
            gsig[S_DPREF, u, lb] += ko * (va * np.conj(m_yab[m])).real
            gsig[S_DPREF, u, lb + 1] += ko * (-1j * va * np.conj(m_yab[m])).real
            for j in (la, la + 1, lb, lb + 1):
                _set(_mrow(gm, S_DPREF, u), j)
    L = gsig.shape[2]
    if jac and (flags & DPCOL):
        # the adjoint's extra local column: ∂/∂DPREF of every signal and of jloc
        for u in range(ng):
            gsig[S_DPREF, u, L - 1] = 1.0
            _set(_mrow(gm, S_DPREF, u), L - 1)
    fbase, jbase, ibase = fb.ctypes.data, jb.ctypes.data, ib.ctypes.data
    # ---- family calls in order (a family's first call of an evaluation takes UPDATE) ----
    first = 0
    for c in range(calls.shape[0]):
        fi, phase = calls[c, 0], calls[c, 1]
        if fi == PEQE:
            for u in range(ng):
                vr, vi = sig[S_VTR, u], sig[S_VTI, u]
                ir, ii = sig[S_ITR, u], sig[S_ITI, u]
                sig[S_PE, u] = vr * ir + vi * ii
                sig[S_QE, u] = vi * ir - vr * ii
                if jac:
                    _clear(_row(gsig, S_PE, u), _mrow(gm, S_PE, u))
                    _clear(_row(gsig, S_QE, u), _mrow(gm, S_QE, u))
                    for w in range(nw):
                        m = gm[S_VTR, u, w] | gm[S_ITR, u, w] | gm[S_VTI, u, w] | gm[S_ITI, u, w]
                        gm[S_PE, u, w] = m
                        gm[S_QE, u, w] = m
                        while m != 0:
                            j = w * MASK_BITS + _ctz(m)
                            m &= m - 1
                            gsig[S_PE, u, j] = (ir * gsig[S_VTR, u, j] + vr * gsig[S_ITR, u, j]
                                                + ii * gsig[S_VTI, u, j] + vi * gsig[S_ITI, u, j])
                            gsig[S_QE, u, j] = (ir * gsig[S_VTI, u, j] + vi * gsig[S_ITR, u, j]
                                                - ii * gsig[S_VTR, u, j] - vr * gsig[S_ITI, u, j])
            continue
        mt = meta[fi]
        nd, ns, ni, no, nz, nm, npar = mt[M_N], mt[M_NS], mt[M_NU], mt[M_NY], mt[M_NZ], mt[M_NM], mt[M_NP]
        x = _v2(fbase, mt[O_X], ns, nd)
        uu = _v2(fbase, mt[O_U], ni, nd)
        xidx = carray(_i8ptr(ibase + 8 * mt[O_XIDX]), (ns, nd))
        unit = _vi(ibase, mt[O_UNIT], nd)
        inp = _vi(ibase, mt[O_IN], ni)
        out = _vi(ibase, mt[O_OUT], no)
        jx = _v3(jbase, mt[O_JX], nd, ns, ns)
        ju = _v3(jbase, mt[O_JU], nd, ns, ni)
        yx = _v3(jbase, mt[O_YX], nd, no, ns)
        yu = _v3(jbase, mt[O_YU], nd, no, ni)
        for d in range(nd):
            for s in range(ns):
                x[s, d] = z[xidx[s, d]]
            for i in range(ni):
                uu[i, d] = sig[inp[i], unit[d]]
        fl = phase
        if jac:
            fl |= JAC
            if phase & Y:
                yx[:, :, :] = 0.0
                yu[:, :, :] = 0.0
            if phase & F:
                jx[:, :, :] = 0.0
                ju[:, :, :] = 0.0
        bit = 1 << fi
        if (flags & UPDATE) and not (first & bit):
            fl |= UPDATE
        first |= bit
        fo = _v2(fbase, mt[O_FO], ns, nd)
        yo = _v2(fbase, mt[O_YO], no, nd)
        zz = _v2(fbase, mt[O_ZC], nz, nd)
        kern[fi](fl, _v2(fbase, mt[O_P], npar, nd), x, uu, fo, yo, zz, _v2(fbase, mt[O_MODE], nm, nd), jx, ju, yx, yu)
        if fl & UPDATE:
            for d in range(nd):
                for s in range(ns):
                    z[xidx[s, d]] = x[s, d]
        if phase & Y:
            for d in range(nd):
                u = unit[d]
                for o in range(no):
                    sig[out[o], u] = yo[o, d]
            if jac:
                for d in range(nd):
                    u = unit[d]
                    x0 = u_xs[u]
                    for o in range(no):
                        g, gmr = _row(gsig, out[o], u), _mrow(gm, out[o], u)
                        _clear(g, gmr)
                        for s in range(ns):
                            v = yx[d, o, s]
                            if v != 0.0:
                                j = xidx[s, d] - x0
                                g[j] += v
                                _set(gmr, j)
                        for i in range(ni):
                            a = yu[d, o, i]
                            if a != 0.0:
                                _chain(g, gmr, a, _row(gsig, inp[i], u), _mrow(gm, inp[i], u))
        if phase & F:
            for d in range(nd):
                for s in range(ns):
                    Fz[xidx[s, d]] = fo[s, d]
            o0 = zc_off[fi]
            for q in range(nz):
                for d in range(nd):
                    zc[o0 + q * nd + d] = zz[q, d]
            if jac:
                for d in range(nd):
                    u = unit[d]
                    x0 = u_xs[u]
                    for s in range(ns):
                        row, jmr = _row(jloc, u, xidx[s, d] - x0), _mrow(jm, u, xidx[s, d] - x0)
                        _clear(row, jmr)
                        for s2 in range(ns):
                            v = jx[d, s, s2]
                            if v != 0.0:
                                j = xidx[s2, d] - x0
                                row[j] += v
                                _set(jmr, j)
                        for i in range(ni):
                            a = ju[d, s, i]
                            if a != 0.0:
                                _chain(row, jmr, a, _row(gsig, inp[i], u), _mrow(gm, inp[i], u))
    # ---- tripped units: states frozen, no current ----------------------------------
    for u in range(ng):
        if u_alive[u] == 0.0:
            for s in range(u_ns[u]):
                Fz[u_xs[u] + s] = 0.0
    # ---- network ------------------------------------------------------------------
    for b in range(nb):
        ar, ai = 0.0, 0.0
        for e in range(y_ptr[b], y_ptr[b + 1]):
            j = y_idx[e]
            yv = y_val[e]
            vr, vi = z[nx + 2 * j], z[nx + 2 * j + 1]
            ar += yv.real * vr - yv.imag * vi
            ai += yv.imag * vr + yv.real * vi
        vr, vi = z[nx + 2 * b], z[nx + 2 * b + 1]
        v2 = vr * vr + vi * vi
        v = np.sqrt(v2)
        # loads draw I = conj(S) V / |V|² (constant power) and (ip - j iq) V / |V| (constant
        # current), each an admittance below its low-voltage threshold
        sp, sq = ld_sp[b], ld_sq[b]
        if sp != 0.0 or sq != 0.0:
            den = v2 if v >= vlow[0] else vlow[0] * vlow[0]
            ar += (sp * vr + sq * vi) / den
            ai += (sp * vi - sq * vr) / den
        ip, iq = ld_ip[b], ld_iq[b]
        if ip != 0.0 or iq != 0.0:
            den = v if v >= vlow[1] else vlow[1]
            ar += (ip * vr + iq * vi) / den
            ai += (ip * vi - iq * vr) / den
        Fz[nx + 2 * b] = -ar
        Fz[nx + 2 * b + 1] = -ai
    for u in range(ng):
        if u_alive[u] != 0.0:
            b = u_bus[u]
            Fz[nx + 2 * b] += u_kb[u] * sig[S_ITR, u]
            Fz[nx + 2 * b + 1] += u_kb[u] * sig[S_ITI, u]
    for b in range(nb):
        if dead[b] != 0.0:
            Fz[nx + 2 * b] = z[nx + 2 * b]
            Fz[nx + 2 * b + 1] = z[nx + 2 * b + 1]
    o0 = zc_off[-1]
    for q in range(zc_pbus.shape[0]):
        b = zc_pbus[q]
        zc[o0 + q] = np.sqrt(z[nx + 2 * b] ** 2 + z[nx + 2 * b + 1] ** 2) - vlow[0]
    o0 += zc_pbus.shape[0]
    for q in range(zc_ibus.shape[0]):
        b = zc_ibus[q]
        zc[o0 + q] = np.sqrt(z[nx + 2 * b] ** 2 + z[nx + 2 * b + 1] ** 2) - vlow[1]


@njit(cache=True, error_model="numpy")
def _load_block(vr, vi, sp, sq, ip, iq, vlow, blk):
    """∂(current drawn by the bus's loads)/∂(vr, vi) as a 2×2 block, added to blk."""
    v2 = vr * vr + vi * vi
    v = np.sqrt(v2)
    if sp != 0.0 or sq != 0.0:
        if v >= vlow[0]:
            # I = c V/|V|², c = sp - j sq
            # w = V/|V|²: (wr_r, wi_r) = ∂(Re w, Im w)/∂vr, (wr_i, wi_i) = ∂(Re w, Im w)/∂vi
            k, k4 = 1.0 / v2, 2.0 / (v2 * v2)
            wr_r, wi_r = k - k4 * vr * vr, -k4 * vi * vr
            wr_i, wi_i = -k4 * vr * vi, k - k4 * vi * vi
        else:
            k = 1.0 / (vlow[0] * vlow[0])
            wr_r, wi_r, wr_i, wi_i = k, 0.0, 0.0, k
        # I = (sp - j sq)(wr + j wi): Re = sp wr + sq wi, Im = sp wi - sq wr
        blk[0, 0] += sp * wr_r + sq * wi_r
        blk[0, 1] += sp * wr_i + sq * wi_i
        blk[1, 0] += sp * wi_r - sq * wr_r
        blk[1, 1] += sp * wi_i - sq * wr_i
    if ip != 0.0 or iq != 0.0:
        if v >= vlow[1]:
            k = 1.0 / v
            k3 = 1.0 / (v2 * v)
            wr_r, wi_r = k - vr * vr * k3, -vi * vr * k3
            wr_i, wi_i = -vr * vi * k3, k - vi * vi * k3
        else:
            k = 1.0 / vlow[1]
            wr_r, wi_r, wr_i, wi_i = k, 0.0, 0.0, k
        blk[0, 0] += ip * wr_r + iq * wi_r
        blk[0, 1] += ip * wr_i + iq * wi_i
        blk[1, 0] += ip * wi_r - iq * wr_r
        blk[1, 1] += ip * wi_i - iq * wr_i


@njit(cache=True, error_model="numpy")
def build_and_factor(cc, z, UN, NET, LU, EL):
    """Newton matrix at the point whose local Jacobians ``evaluate(JAC)`` just left in
    ``jloc``/``gsig``, with c = cc (h/2 for a trapezoidal step, 0 for an algebraic jump):
    every unit eliminated (EL keeps the sparse LU of A_xx (``engine/unitlu.py``),
    B = A_xx⁻¹ A_xy, C = ∂I/∂x), the network matrix assembled and factorized. False if
    a block is singular."""
    (u_bus, u_kb, u_xs, u_ns, u_nbl, u_lb, u_alive, sig, sig0, gsig, jloc, x_alg, _gm, _jm) = UN
    (y_ptr, y_idx, y_val, dead, ld_ip, ld_iq, ld_sp, ld_sq, vlow, zc_pbus, zc_ibus) = NET
    (lu, dinv, order, diag, nb_ptr, nb_bus, nb_low, nb_up, tr_ptr, tr, y_slot, u_slot) = LU
    (Fu, Bm, Cm, Awork, vw, Wk, piv, perm, ipos, pat, opat, nbr, cnt, usym, umode, Lc, Uc, Dg, Fw, fidx,
     ftot) = unitlu.views(EL)
    nb = dead.shape[0]
    nx = z.shape[0] - 2 * nb
    lu[:, :, :] = 0.0
    blk_ = np.zeros((2, 2))
    blk = noref(blk_)
    for b in range(nb):
        if dead[b] != 0.0:
            lu[diag[b], 0, 0] = 1.0
            lu[diag[b], 1, 1] = 1.0
            continue
        for e in range(y_ptr[b], y_ptr[b + 1]):
            yv = y_val[e]
            s = y_slot[e]
            lu[s, 0, 0] -= yv.real
            lu[s, 0, 1] += yv.imag
            lu[s, 1, 0] -= yv.imag
            lu[s, 1, 1] -= yv.real
        blk[:, :] = 0.0
        _load_block(z[nx + 2 * b], z[nx + 2 * b + 1], ld_sp[b], ld_sq[b], ld_ip[b], ld_iq[b], vlow, blk)
        s = diag[b]
        for i in range(2):
            for j in range(2):
                lu[s, i, j] -= blk[i, j]
    keep(blk_)
    ng = u_bus.shape[0]
    for u in range(ng):
        ns = u_ns[u]
        nl = 2 * u_nbl[u]
        x0 = u_xs[u]
        alive = u_alive[u] != 0.0
        for r in range(ns):
            alg = x_alg[x0 + r]
            for c in range(ns):
                if not alive:
                    Awork[r, c] = 1.0 if r == c else 0.0
                elif alg:
                    Awork[r, c] = jloc[u, r, c]
                else:
                    Awork[r, c] = (1.0 if r == c else 0.0) - cc * jloc[u, r, c]
        if not unitlu.factor(u, ns, Awork, Fw, Fu, Lc, Uc, Dg, perm, ipos, pat, opat, nbr, cnt, usym, umode, piv,
                             fidx, ftot):
            return False
        # B = A_xx⁻¹ A_xy, column by column
        col = Wk[0]
        for k in range(nl):
            nz = False
            for c in range(ns):
                a = jloc[u, c, ns + k] if alive else 0.0
                col[c] = a if x_alg[x0 + c] else -cc * a
                nz = nz or a != 0.0
            if nz:
                unitlu.solve(u, ns, col, 0, Fu, Lc, Uc, Dg, fidx, ftot, umode, vw)
            for r in range(ns):
                Bm[u, r, k] = col[r]
        kb = u_kb[u] if alive else 0.0
        for i in range(2):
            for c in range(ns):
                Cm[u, i, c] = kb * gsig[S_ITR + i, u, c]
        if not alive:
            continue
        if dead[u_bus[u]] != 0.0:
            continue
        for q in range(u_nbl[u]):
            s = u_slot[u, q]
            for i in range(2):
                for j in range(2):
                    k = 2 * q + j
                    acc = kb * gsig[S_ITR + i, u, ns + k]
                    for c in range(ns):
                        acc -= Cm[u, i, c] * Bm[u, c, k]
                    lu[s, i, j] += acc
    return factor(lu, dinv, order, diag, nb_ptr, nb_low, tr_ptr, tr)


@njit(cache=True, error_model="numpy")
def newton_solve(R, UN, LU, EL, nx):
    """Solve (Newton matrix) Δ = R in place for R = [R_x; R_y]."""
    (u_bus, u_kb, u_xs, u_ns, u_nbl, u_lb, u_alive, sig, sig0, gsig, jloc, x_alg, _gm, _jm) = UN
    (lu, dinv, order, diag, nb_ptr, nb_bus, nb_low, nb_up, tr_ptr, tr, y_slot, u_slot) = LU
    (Fu, Bm, Cm, Awork, vw, Wk, piv, perm, ipos, pat, opat, nbr, cnt, usym, umode, Lc, Uc, Dg, Fw, fidx,
     ftot) = unitlu.views(EL)
    ng = u_bus.shape[0]
    nb = order.shape[0]
    for u in range(ng):
        ns, x0 = u_ns[u], u_xs[u]
        unitlu.solve(u, ns, R, x0, Fu, Lc, Uc, Dg, fidx, ftot, umode, vw)
        b = u_bus[u]
        for i in range(2):
            acc = 0.0
            for c in range(ns):
                acc += Cm[u, i, c] * R[x0 + c]
            R[nx + 2 * b + i] -= acc
    ry = carray(_f8ptr(R.ctypes.data + 8 * nx), (nb, 2))
    solve(lu, dinv, order, nb_ptr, nb_bus, nb_low, nb_up, ry)
    for u in range(ng):
        ns, x0 = u_ns[u], u_xs[u]
        for q in range(u_nbl[u]):
            b = u_lb[u, q]
            d0, d1 = ry[b, 0], ry[b, 1]
            for r in range(ns):
                R[x0 + r] -= Bm[u, r, 2 * q] * d0 + Bm[u, r, 2 * q + 1] * d1


def engine_signatures(z, FAM, UN, NET, MON, LU, EL) -> tuple:
    """((dispatcher, signature), ...) of evaluate, build_and_factor and newton_solve for
    these argument types (see ``engine_table``)."""
    from numba import typeof
    tz, tF, tU, tN, tM, tL, tE = (typeof(a) for a in (z, FAM, UN, NET, MON, LU, EL))
    return ((evaluate, types.none(tz, tz, types.int64, tF, tU, tN, tM, tz)),
            (build_and_factor, types.boolean(types.float64, tz, tU, tN, tL, tE)),
            (newton_solve, types.none(tz, tU, tL, tE, types.int64)))


def engine_table_type(*args):
    """The numba type of ``engine_table(*args)``, known without compiling the kernels."""
    return types.Tuple(tuple(types.ListType(types.FunctionType(sig)) for _, sig in engine_signatures(*args)))


def engine_table(z, FAM, UN, NET, MON, LU, EL) -> tuple:
    """(evaluate, build_and_factor, newton_solve) as first-class functions (numba
    ``FunctionType``), each in a one-item typed list, for the integrator
    (``integrator.newton``, ``run_segments``). Called through a pointer, each is compiled
    once and apart: called directly, its code would be linked into every compiled caller
    and generated again there (on ieee11 that was ~7 s of a cold first use), and the
    integrator could not be compiled beside them (engine/precompile.py). The lists are
    filled by compiled code from the dispatchers, as the family kernels' list is
    (system._kernel_list): the pointer then carries the native entry point (a pointer made
    in Python calls through the C wrapper: 14 % slower runs on ACTIVSg2000). Every case has
    the same argument types."""
    sigs = engine_signatures(z, FAM, UN, NET, MON, LU, EL)
    key = tuple(sig for _, sig in sigs)
    if key not in _TABLES:
        out = []
        for disp, sig in sigs:
            # by the argument types, as a call from Python compiles it: numba's disk cache
            # keys a compile for a full signature apart, and would compile it twice
            disp.compile(sig.args)
            ft = types.FunctionType(sig)
            out.append(njit(types.ListType(ft)(ft), cache=True)(_one_item_list)(disp))
        _TABLES[key] = tuple(out)
    return _TABLES[key]


_TABLES: dict = {}
