"""Discrete adjoint of the trapezoidal scheme: the exact gradient, with respect to the
feedback gains λ, of a functional J = Σ_k j_k(z_k) of the recorded points.

The forward run (``engine/integrator.py``) produces points z_0 … z_K. Between two points
of the same topology segment it solved the trapezoidal step

    R_k(z_k, z_{k-1}, λ) = [ x_k - x_{k-1} - c (f(z_k) + f(z_{k-1}))   (differential states)
                             f(z_k)                                      (algebraic states)
                             g(z_k)                                  ]   (network),  c = h_k/2

with the discrete modes m_{k-1} decided at z_{k-1} (limiter locks: ``UPDATE``) held in both
f terms; across an event (two points at the same instant) it solved the algebraic jump,
the same R with c = 0 (differential states held) in the new topology. A tripped unit's
states are frozen (R = x_k - x_{k-1} for all its rows). With A_k = ∂R_k/∂z_k (the Newton
matrix of the step, built exactly at z_k: the forward's matrices are stale),
B_k = ∂R_k/∂z_{k-1} and C_k = ∂R_k/∂λ, the sensitivities s_k = dz_k/dλ satisfy
A_k s_k + B_k s_{k-1} + C_k = 0 (s_0 = 0: the initial equilibrium does not depend on λ,
the feedback being zero there), so with the adjoints

    A_kᵀ μ_k = ∂j_k/∂z_k - B_{k+1}ᵀ μ_{k+1}        (k = K … 1, μ_{K+1} = 0)

dJ/dλ = -Σ_k μ_kᵀ C_k. λ enters R only through each unit's DPREF signal,
DPREF_u = -Σ_m λ_m (on_m P_m(z) - P0_m)/kb_u, so C_k needs ∂f/∂DPREF_u: evaluate's
DPCOL flag seeds one extra local column of the signal gradients with ∂/∂DPREF, which
the family composition carries into jloc like any other local variable.

Aᵀ keeps the Schur structure: with A = [[A_xx, A_xx B], [C, S + C B]] (the per-unit
elimination of ``kernels.build_and_factor``), Aᵀ [a; b] = [p; q] is solved by
Sᵀ b = q - Bᵀ p (the transposed block LU, ``network/sparse.solve_transposed``) and
a = A_xx⁻ᵀ (p - Cᵀ b).

The step grid moves with λ too, and is differentiated (``_grid``, from the forward run's
record of why each step has its size, ``Trajectory.steps``): a step shortened to end on a
located crossing has h = θ h_trial with θ = a/(a - b), the switching function at z_{k-1}
and at the end of the trial step (re-solved here for its gradient), so its adjoint adds
∂J/∂θ·∇a at z_{k-1} and a transposed solve for the trial step; the steps after it grow
as GROWTH h_{k-1}, a step ending on an event or t_end takes the rest of the segment, and
the metric's quadrature weights move with the sample instants (∂J/∂t_k). The modes (limiter locks,
which limit is hit in which step) and the event instants are held, at the forward run's
own values (recorded by the forward run around every UPDATE, ``Trajectory.modes``; for a
trajectory without them ``replay_modes`` re-decides them in the forward order, not the
sweep's, since locks have hysteresis): on runs where every such decision stays the same under
a small change of λ, this is the derivative of what the simulator computes, to the
Newton tolerance (tests/test_gradients.py). A state put
onto its limit by UPDATE is constant (derivative 0: the held mask); R_k of a located step
is differentiated at its Newton solution (before that clipping).

Cost per step: one residual-with-Jacobian
evaluation at z_{k-1} (the history term), one at z_k unless the modes did not change
(then the previous one is reused),
and the transposed solve: by iterative refinement on an earlier step's factorization
with the exact Aᵀ (``solve_t``: a few products and solves, to 1e-12 of |μ|), a fresh
factorization only where that does not converge (events, large step changes).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.engine import unitlu
from pfscreen.engine.integrator import GROWTH, _copy
from pfscreen.engine.kernels import (DPCOL, MASK_BITS, _ctz, _load_block, build_and_factor, evaluate,
                                     jacobian_masks)
from pfscreen.models.base import JAC, SIG, UPDATE
from pfscreen.models.scratch import keep, noref
from pfscreen.network.sparse import solve_transposed

S_OMEGA, S_ITR, S_ITI = SIG["OMEGA"], SIG["ITR"], SIG["ITI"]
TRAP, JUMP = 1, 2


@njit(cache=True, error_model="numpy")
def newton_solve_t(R, UN, LU, EL, nx):
    """Solve (Newton matrix)ᵀ μ = R in place, with the factors of build_and_factor."""
    (u_bus, u_kb, u_xs, u_ns, u_nbl, u_lb, u_alive, sig, sig0, gsig, jloc, x_alg, _gm, _jm) = UN
    (lu, dinv, order, diag, nb_ptr, nb_bus, nb_low, nb_up, tr_ptr, tr, y_slot, u_slot) = LU
    (Fu, Bm, Cm, Awork, vw, Wk, piv, perm, ipos, pat, opat, nbr, cnt, usym, umode, Lc, Uc, Dg, Fw, fidx,
     ftot) = unitlu.views(EL)
    ng = u_bus.shape[0]
    nb = order.shape[0]
    ry = R[nx:].reshape(nb, 2)
    for u in range(ng):
        ns, x0 = u_ns[u], u_xs[u]
        for q in range(u_nbl[u]):
            b = u_lb[u, q]
            a0, a1 = 0.0, 0.0
            for r in range(ns):
                p = R[x0 + r]
                a0 += Bm[u, r, 2 * q] * p
                a1 += Bm[u, r, 2 * q + 1] * p
            ry[b, 0] -= a0
            ry[b, 1] -= a1
    solve_transposed(lu, dinv, order, nb_ptr, nb_bus, nb_low, nb_up, ry)
    for u in range(ng):
        ns, x0 = u_ns[u], u_xs[u]
        b = u_bus[u]
        for c in range(ns):
            R[x0 + c] -= Cm[u, 0, c] * ry[b, 0] + Cm[u, 1, c] * ry[b, 1]
        unitlu.solve_t(u, ns, R, x0, Fu, Lc, Uc, Dg, fidx, ftot, umode, vw)


@njit(cache=True, error_model="numpy")
def _load_topology(s, T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, UN, NET, MON):
    """Topology segment ``s`` into the kernels' arrays, as run_segments loads it after an
    event (Y values, dead buses, loads, monitored-branch status and two-ports, unit status,
    reference offsets)."""
    _copy(NET[2], T_y[s])
    _copy(NET[3], T_dead[s])
    _copy(NET[4], T_loads[s, 0])
    _copy(NET[5], T_loads[s, 1])
    _copy(NET[6], T_loads[s, 2])
    _copy(NET[7], T_loads[s, 3])
    _copy(MON[7], T_mon[s])
    _copy(MON[3], T_myaa[s])
    _copy(MON[4], T_myab[s])
    _copy(UN[6], T_alive[s])
    sig0 = UN[8]
    for r in range(sig0.shape[0]):
        _copy(sig0[r], T_sig0[s, r])


@njit(cache=True, error_model="numpy")
def _branch_p(z, nx, m, MON):
    (m_unit, m_a, m_b, m_yaa, m_yab, m_lam, m_p0, m_on, m_la, m_lb) = MON
    a, bb = m_a[m], m_b[m]
    va = z[nx + 2 * a] + 1j * z[nx + 2 * a + 1]
    vb = z[nx + 2 * bb] + 1j * z[nx + 2 * bb + 1]
    ia = m_yaa[m] * va + m_yab[m] * vb
    return (va * np.conj(ia)).real


@njit(cache=True, error_model="numpy")
def _held(jl, F, UN, mask):
    """mask[i] = the differential state i is held at a limit (its applied derivative and
    its Jacobian row are exactly zero: a non-windup limit's lock, whose UPDATE puts the
    state onto the limit, so it no longer depends on anything before)."""
    (u_bus, u_kb, u_xs, u_ns, u_nbl, u_lb, u_alive, sig, sig0, gsig, jloc, x_alg, _gm, _jm) = UN
    L = jl.shape[2]
    for u in range(u_bus.shape[0]):
        x0, ns = u_xs[u], u_ns[u]
        for r in range(ns):
            i = x0 + r
            h = u_alive[u] != 0.0 and not x_alg[i] and F[i] == 0.0
            if h:
                for j in range(L):
                    if jl[u, r, j] != 0.0:
                        h = False
                        break
            mask[i] = h


@njit(cache=True, error_model="numpy")
def _pinned(z, F, UN, FAM, UNs, NET, MON, mode_idx, prior, zbuf, Fs, zc, keep, cand, mask):
    """Adds to mask the differential states UPDATE pins to a limit at z although their
    Jacobian row is not zero: a non-windup lag held at a limit tracks it, f = (lim - x)/T,
    and UPDATE puts x = lim (so F = 0 there exactly). A candidate (live, differential,
    F = 0, not in mask) is pinned if UPDATE puts it back exactly after a nudge of
    ±1e-7·max(1, |x|) (both ways), from the modes before that UPDATE (``prior``). UNs:
    scratch unit buffers; the modes in place are restored."""
    (u_bus, u_kb, u_xs, u_ns, u_nbl, u_lb, u_alive, _s, _s0, _g, _j, x_alg, _gm, _jm) = UN
    n = 0
    for u in range(u_bus.shape[0]):
        x0 = u_xs[u]
        for r in range(u_ns[u]):
            i = x0 + r
            c_ = u_alive[u] != 0.0 and not x_alg[i] and F[i] == 0.0 and not mask[i]
            cand[i] = c_
            if c_:
                n += 1
    if n == 0:
        return 0
    fb = FAM[2]
    for q in range(mode_idx.shape[0]):
        keep[q] = fb[mode_idx[q]]
    f_upd = np.int64(UPDATE)
    nx = cand.shape[0]
    for sign in (1.0, -1.0):
        for i in range(z.shape[0]):
            zbuf[i] = z[i]
        for i in range(nx):
            if cand[i]:
                zbuf[i] = z[i] + sign * 1e-7 * max(1.0, abs(z[i]))
        for q in range(mode_idx.shape[0]):
            fb[mode_idx[q]] = prior[q]
        evaluate(zbuf, Fs, f_upd, FAM, UNs, NET, MON, zc)
        for i in range(nx):
            if cand[i] and zbuf[i] != z[i]:
                cand[i] = False
        for q in range(mode_idx.shape[0]):
            fb[mode_idx[q]] = keep[q]
    for i in range(nx):
        if cand[i]:
            mask[i] = True
    return 2


@njit(cache=True, error_model="numpy")
def _lambda_term(mu, c, jump, zk, zp, jc, jp, gc, UN, MON, nx, dp_k, dp_p, grad):
    """grad -= μᵀ ∂R/∂λ for the step from zp to zk (c = h/2; jump: c = 0, zp unused) with
    jc, gc the local Jacobian and signal gradients at zk, jp the local Jacobian at zp
    (their last column: ∂/∂DPREF)."""
    (u_bus, u_kb, u_xs, u_ns, u_nbl, u_lb, u_alive, _s, _s0, _g, _j, x_alg, _gm, _jm) = UN
    m_unit, m_p0, m_on = MON[0], MON[6], MON[7]
    nm = m_unit.shape[0]
    Le = jc.shape[2] - 1
    for mm in range(nm):
        u = m_unit[mm]
        kb = u_kb[u]
        dp_k[mm] = -(m_on[mm] * _branch_p(zk, nx, mm, MON) - m_p0[mm]) / kb
        if not jump:
            dp_p[mm] = -(m_on[mm] * _branch_p(zp, nx, mm, MON) - m_p0[mm]) / kb
    # μᵀ ∂R/∂DPREF_u, once per unit (a unit has several monitors): the part with f(z_k) (a)
    # and the part with f(z_{k-1}) (b); each monitor then weighs them by its ∂DPREF/∂λ
    ng = u_bus.shape[0]
    a_u, b_u = np.zeros(ng), np.zeros(ng)
    for u in range(ng):
        if u_alive[u] == 0.0:
            continue
        x0, ns = u_xs[u], u_ns[u]
        a, b = 0.0, 0.0
        for r in range(ns):
            i = x0 + r
            if x_alg[i]:
                a += mu[i] * jc[u, r, Le]
            elif not jump:
                a -= c * mu[i] * jc[u, r, Le]
                b -= c * mu[i] * jp[u, r, Le]
        bb = u_bus[u]
        a += (mu[nx + 2 * bb] * gc[S_ITR, u, Le] + mu[nx + 2 * bb + 1] * gc[S_ITI, u, Le]) * u_kb[u]
        a_u[u], b_u[u] = a, b
    for mm in range(nm):
        u = m_unit[mm]
        if u_alive[u] != 0.0:
            grad[mm] -= a_u[u] * dp_k[mm] + b_u[u] * dp_p[mm]


@njit(cache=True, error_model="numpy")
def _h_term(mu, Fk, Fp, UN):
    """-μᵀ ∂R/∂h of a trapezoidal step, ∂R/∂h = -(f(z_k) + f(z_{k-1}))/2 on the
    differential rows of live units (a tripped unit's rows are x_k - x_{k-1})."""
    (u_bus, u_kb, u_xs, u_ns, u_nbl, u_lb, u_alive, _s, _s0, _g, _j, x_alg, _gm, _jm) = UN
    acc = 0.0
    for u in range(u_bus.shape[0]):
        if u_alive[u] == 0.0:
            continue
        x0 = u_xs[u]
        for r in range(u_ns[u]):
            i = x0 + r
            if not x_alg[i]:
                acc += mu[i] * (Fk[i] + Fp[i])
    return 0.5 * acc


@njit(cache=True, error_model="numpy")
def matvec_t(mu, c, z, UN, NET, y):
    """y = Aᵀ μ for the Newton matrix A that ``build_and_factor(c, z, UN, ...)`` would
    build (the local Jacobians in UN from evaluate(JAC) at z): unit rows (1 - c·∂f/∂x and
    -c·∂f/∂V for differential states, ∂f/∂z for algebraic ones, identity for a tripped
    unit), network rows (-Y, the loads' -∂I/∂V, the units' kb·∂I/∂z; identity at a dead bus)."""
    (u_bus, u_kb, u_xs, u_ns, u_nbl, u_lb, u_alive, sig, sig0, gsig, jloc, x_alg, gm, jm) = UN
    (y_ptr, y_idx, y_val, dead, ld_ip, ld_iq, ld_sp, ld_sq, vlow, zc_pbus, zc_ibus) = NET
    nb = dead.shape[0]
    nx = z.shape[0] - 2 * nb
    for i in range(y.shape[0]):
        y[i] = 0.0
    blk_ = np.zeros((2, 2))
    blk = noref(blk_)
    # reference-free views for the per-row helper (models/scratch.py)
    yv, jlv, jmv, gsv, gmv, lbv = noref(y), noref(jloc), noref(jm), noref(gsig), noref(gm), noref(u_lb)
    for u in range(u_bus.shape[0]):
        ns, x0 = u_ns[u], u_xs[u]
        alive = u_alive[u] != 0.0
        for r in range(ns):
            i = x0 + r
            m = mu[i]
            if m == 0.0:
                continue
            if not alive:
                y[i] += m
                continue
            alg = x_alg[i]
            w = m if alg else -c * m
            if not alg:
                y[i] += m
            _scatter_local(yv, w, jlv, jmv, u, r, -1, ns, u_nbl[u], x0, nx, lbv)
        if not alive or dead[u_bus[u]] != 0.0:
            continue
        b0 = u_bus[u]
        kb = u_kb[u]
        for i in range(2):
            m = mu[nx + 2 * b0 + i] * kb
            if m != 0.0:
                _scatter_local(yv, m, gsv, gmv, S_ITR + i, u, u, ns, u_nbl[u], x0, nx, lbv)
    for b in range(nb):
        m0, m1 = mu[nx + 2 * b], mu[nx + 2 * b + 1]
        if dead[b] != 0.0:
            y[nx + 2 * b] += m0
            y[nx + 2 * b + 1] += m1
            continue
        if m0 == 0.0 and m1 == 0.0:
            continue
        for e in range(y_ptr[b], y_ptr[b + 1]):
            j = y_idx[e]
            yr, yi = y_val[e].real, y_val[e].imag
            y[nx + 2 * j] += -m0 * yr - m1 * yi
            y[nx + 2 * j + 1] += m0 * yi - m1 * yr
        blk[:, :] = 0.0
        _load_block(z[nx + 2 * b], z[nx + 2 * b + 1], ld_sp[b], ld_sq[b], ld_ip[b], ld_iq[b], vlow, blk)
        y[nx + 2 * b] -= m0 * blk[0, 0] + m1 * blk[1, 0]
        y[nx + 2 * b + 1] -= m0 * blk[0, 1] + m1 * blk[1, 1]
    keep(blk_)


@njit(cache=True, inline="always", error_model="numpy")
def _scatter_local(y, w, A, Am, i, j, u, ns, nbl, x0, nx, u_lb):
    """y += w · (local row A[i, j]) in z's numbering, over the row's nonzero columns (its
    mask Am[i, j], ``kernels.evaluate``): the unit's states, then (vr, vi) of its local
    buses; the adjoint's DPREF column (past them) is not a variable. The unit is
    u < 0 (a jloc row A[u, r]: i), else u (a gsig row A[signal, u])."""
    un = i if u < 0 else u
    nl = ns + 2 * nbl
    for wd in range(Am.shape[2]):
        m = Am[i, j, wd]
        while m != 0:
            c = wd * MASK_BITS + _ctz(m)
            m &= m - 1
            if c < ns:
                y[x0 + c] += w * A[i, j, c]
            elif c < nl:
                q = (c - ns) // 2
                y[nx + 2 * u_lb[un, q] + (c - ns) % 2] += w * A[i, j, c]


REF_TOL = 1e-12     # refinement: stop when the error left is below this times |μ| (max norms);
                    # wecc240's gradient then agrees with a 1e-14 refinement to 6e-8 relative
REF_MAX = 8         # refinement iterations before a fresh factorization
REF_SLOW = 5        # a solve that needed this many: the next one factorizes (a factorization
                    # costs about as much as 3 refinement iterations on wecc240; 3 and 4 here
                    # were slower: fresher matrices did not save enough iterations)


@njit(cache=True, error_model="numpy")
def solve_t(mu, c, z, UN, NET, LU, EL, lu_c, stats, fresh, r, y):
    """Solve A(z, c)ᵀ μ = rhs in place (mu holds rhs). With ``fresh`` False and a
    factorization in LU/EL made for a step size within [0.7, 1.4]·c (lu_c[0]), by
    iterative refinement on it with the exact Aᵀ (``matvec_t``) until the error left (the
    update, or the update times the contraction rate's rho/(1-rho)) is below REF_TOL·|μ|
    (the adjoint then is that of A itself, to that tolerance); otherwise, or if that
    does not converge in REF_MAX iterations, or the previous solve converged slowly
    (lu_c[1] set), A is factorized here. stats[2] counts factorizations, stats[3]
    refinement iterations. False if A is singular."""
    N = mu.shape[0]
    nx = N - 2 * NET[3].shape[0]
    for i in range(N):
        r[i] = mu[i]
    if not fresh and lu_c[1] == 0.0 and c > 0.0 and 0.7 * lu_c[0] < c < 1.4 * lu_c[0]:
        newton_solve_t(mu, UN, LU, EL, nx)
        prev = np.inf
        for it in range(REF_MAX):
            matvec_t(mu, c, z, UN, NET, y)
            for i in range(N):
                y[i] = r[i] - y[i]
            newton_solve_t(y, UN, LU, EL, nx)
            stats[3] += 1
            dmax, mmax = 0.0, 0.0
            for i in range(N):
                mu[i] += y[i]
                dmax = max(dmax, abs(y[i]))
                mmax = max(mmax, abs(mu[i]))
            if not dmax < np.inf:
                break
            # converged when the update, or the error left after it as the contraction rate
            # estimates it (rho/(1-rho)·update, as in the forward's Newton), is below tolerance
            rho = dmax / prev if prev < np.inf else 1.0
            prev = dmax
            if dmax <= REF_TOL * mmax or (rho < 0.5 and rho / (1.0 - rho) * dmax <= REF_TOL * mmax):
                if it + 1 >= REF_SLOW:
                    lu_c[1] = 1.0
                return True
        for i in range(N):
            mu[i] = r[i]
    if not build_and_factor(c, z, UN, NET, LU, EL):
        return False
    stats[2] += 1
    lu_c[0], lu_c[1] = c, 0.0
    newton_solve_t(mu, UN, LU, EL, nx)
    return True


@njit(cache=True, error_model="numpy")
def replay_modes(Z, seg, T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, FAM, UN, NET, MON,
                 mode_idx, M, Mj, Prior):
    """The discrete modes the forward run had, by its own sequence of UPDATE evaluations
    on the recorded points (mode decisions have hysteresis: a limiter held keeps being
    held while its input points outward, so they depend on the mode before, and an
    evaluation in the backward order would decide them from the future). M[k]: after the
    last UPDATE at z_k (the modes of step k+1); Mj[k] at a post-event point: decided at
    z_{k-1} in the new topology (the modes of the algebraic jump); Prior[k]: the modes
    before the last UPDATE at z_k. Starts from the modes in place (System.reset())."""
    K = Z.shape[0] - 1
    N = Z.shape[1]
    fb = FAM[2]
    nmode = mode_idx.shape[0]
    zbuf = np.empty(N)
    F = np.empty(N)
    zc = np.empty(max(1, FAM[6][-1] + NET[9].shape[0] + NET[10].shape[0]))
    f_upd = np.int64(UPDATE)
    _load_topology(seg[0], T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, UN, NET, MON)
    for k in range(K + 1):
        if k > 0 and seg[k] != seg[k - 1]:
            _load_topology(seg[k], T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, UN, NET, MON)
            zbuf[:] = Z[k - 1]
            evaluate(zbuf, F, f_upd, FAM, UN, NET, MON, zc)        # the jump's first UPDATE
            for q in range(nmode):
                Mj[k, q] = fb[mode_idx[q]]
        # the point's UPDATEs: once after a step; twice at t = 0 and after an event (the
        # end of the jump, then the start of the next advance)
        reps = 2 if (k == 0 or seg[k] != seg[k - 1]) else 1
        for _ in range(reps):
            for q in range(nmode):
                Prior[k, q] = fb[mode_idx[q]]
            zbuf[:] = Z[k]
            evaluate(zbuf, F, f_upd, FAM, UN, NET, MON, zc)
        for q in range(nmode):
            M[k, q] = fb[mode_idx[q]]


@njit(cache=True, error_model="numpy")
def _set_modes(fb, mode_idx, row):
    for q in range(mode_idx.shape[0]):
        fb[mode_idx[q]] = row[q]


@njit(cache=True, error_model="numpy")
def backward(Z, tt, seg, k_stop, T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, FAM, UNa, UNb, UNc,
             NET, MON, LU, EL, mode_idx, dJw, dJv, dJt, hdep, hfac, loc, L_th, L_ht, L_a, L_b, L_ga, L_gla, L_zt,
             L_gb, L_glb, L_zn, M, Mj, Prior, grad, stats):
    """The adjoint sweep from the last point down to point k_stop + 1 (contributions of the
    steps before k_stop are left out: the caller puts k_stop where the feedback is still
    exactly zero). Z: (K+1, N) points, tt their instants (s), seg their topology index;
    dJw (K+1, ng) ∂J/∂OMEGA, dJv (K+1, nb) ∂J/∂|V|, dJt (K+1) ∂J/∂t_k (1/s).
    The step grid (``_grid``): hdep[k] how step k's candidate size depends on the past
    (0 not, 1 = GROWTH·h_{k-1}, 2 = t_stop - t_{k-1}), hfac[k] its halvings, loc[k] the row of
    the located crossing that shortened it (-1: none) in the L_* arrays: θ, the trial step
    (s), the switching function at both ends a, b, their gradients (∂a/∂z_{k-1}, ∂a/∂λ,
    ∂b/∂z_trial, ∂b/∂λ), the trial point z_trial and the located step's Newton solution
    z_newton (before UPDATE put states reaching a limit onto it). M, Mj, Prior: the
    forward's modes (``replay_modes``). grad (n_gains) receives dJ/dλ.
    stats: [steps, Jacobian evaluations, factorizations, refinement iterations]. False if a
    matrix is singular."""
    K = Z.shape[0] - 1
    N = Z.shape[1]
    nb = NET[3].shape[0]
    nx = N - 2 * nb
    (u_bus, u_kb, u_xs, u_ns, u_nbl, u_lb, u_alive, _s, _s0, _g, _j, x_alg, _gm, _jm) = UNa
    m_unit = MON[0]
    ng = u_bus.shape[0]
    nm = m_unit.shape[0]
    fb = FAM[2]
    nmode = mode_idx.shape[0]
    mu = np.zeros(N)
    mu_next = np.zeros(N)          # μ_{k+1} (+ ν of its trial step): the identity part of B_{k+1}ᵀ
    muc = np.zeros(N)
    muc_next = np.zeros(N)         # c_{k+1} μ_{k+1} (+ c_trial ν): the Jacobian part of B_{k+1}ᵀ
    inj = np.zeros(N)              # ∂J/∂z_{k} through a located crossing's a = zc(z_k)
    nu = np.zeros(N)
    F = np.empty(N)
    F_p = np.empty(N)
    F_k = np.empty(N)              # f(z_k) with the modes of step k (saved from the step after)
    r_buf = np.empty(N)
    y_buf = np.empty(N)
    lu_c = np.zeros(2)             # h/2 of the factorization in LU/EL (0: none); 1: refactorize next
    zc = np.empty(max(1, FAM[6][-1] + NET[9].shape[0] + NET[10].shape[0]))
    zbuf = np.empty(N)
    modes_cur = np.empty(nmode)
    modes_next = np.empty(nmode)
    dp_k = np.zeros(nm)
    dp_p = np.zeros(nm)
    Pn, Pc, Xb = UNa, UNb, UNc
    held_k = np.zeros(nx, np.bool_)      # states the UPDATE at z_k put onto a limit (D_k = 0 there)
    held_j = np.zeros(nx, np.bool_)      # the same at the start of the jump after z_k
    cand = np.zeros(nx, np.bool_)
    keep_modes = np.empty(nmode)
    next_kind = 0
    cur_seg = -1
    # the adjoints of the step grid, carried from step k+1: of t_{k+1} and of its candidate size
    t_carry, hc_carry, hdep_carry = 0.0, 0.0, 0
    f_jd = np.int64(JAC | DPCOL)         # typed flags: one evaluate entry
    lbv = noref(u_lb)
    for k in range(K, k_stop, -1):
        muv = noref(mu)                # (mu and mu_next swap every step)
        s = seg[k]
        if s != cur_seg:
            _load_topology(s, T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, UNa, NET, MON)
            cur_seg = s
        jump = seg[k - 1] != s
        c = 0.0 if jump else 0.5 * (tt[k] - tt[k - 1])
        # ---- rhs = -B_{k+1}ᵀ μ_{k+1} -------------------------------------------------
        mu[:] = 0.0
        if next_kind != 0:
            alive_n = T_alive[seg[k + 1]]
            jl, jlm = noref(Pn[10]), noref(Pn[13])
            for u in range(ng):
                x0, ns = u_xs[u], u_ns[u]
                dead_u = alive_n[u] == 0.0
                for r in range(ns):
                    i = x0 + r
                    if dead_u or (not x_alg[i] and not (next_kind == JUMP and held_j[i])):
                        mu[i] += mu_next[i]
                if next_kind == TRAP and not dead_u:
                    for r in range(ns):
                        i = x0 + r
                        if x_alg[i]:
                            continue
                        m = muc_next[i]
                        if m != 0.0:
                            _scatter_local(muv, m, jl, jlm, u, r, -1, ns, u_nbl[u], x0, nx, lbv)
        # ---- the modes of step k (decided at z_{k-1}) and the Jacobian there -----------
        # the step's modes as the forward run had them (decided at z_{k-1}; for a jump in the
        # new topology), then f and the Jacobian at z_{k-1} with them
        _set_modes(fb, mode_idx, Mj[k] if jump else M[k - 1])
        zbuf[:] = Z[k - 1]
        evaluate(zbuf, F_p, f_jd, FAM, Pc, NET, MON, zc)
        stats[1] += 1
        for q in range(nmode):
            modes_cur[q] = fb[mode_idx[q]]
        same = next_kind == TRAP
        if same:
            for q in range(nmode):
                if modes_cur[q] != modes_next[q]:
                    same = False
                    break
        if same:
            Cu = Pn                    # z_k with the same modes and topology: reuse
        else:
            Cu = Xb
            zbuf[:] = Z[k]
            evaluate(zbuf, F_k, f_jd, FAM, Cu, NET, MON, zc)
            stats[1] += 1
        # ---- + ∂j_k/∂z_k --------------------------------------------------------------
        for i in range(N):
            mu[i] += inj[i]
            inj[i] = 0.0
        gs, gsm = noref(Cu[9]), noref(Cu[12])
        for u in range(ng):
            w = dJw[k, u]
            if w != 0.0:
                _scatter_local(muv, w, gs, gsm, S_OMEGA, u, u, u_ns[u], u_nbl[u], u_xs[u], nx, lbv)
        for b in range(nb):
            w = dJv[k, b]
            if w == 0.0:
                continue
            vr, vi = Z[k, nx + 2 * b], Z[k, nx + 2 * b + 1]
            v = np.sqrt(vr * vr + vi * vi)
            if v > 0.0:
                mu[nx + 2 * b] += w * vr / v
                mu[nx + 2 * b + 1] += w * vi / v
        # the recorded z_k is the converged point with its held states put onto their limits
        if k < K:
            for i in range(nx):
                if held_k[i]:
                    mu[i] = 0.0
        # ---- A_kᵀ μ_k = rhs -------------------------------------------------------------
        if not solve_t(mu, c, Z[k], Cu, NET, LU, EL, lu_c, stats, jump, r_buf, y_buf):
            return False
        # ---- dJ/dλ -= μ_kᵀ C_k ----------------------------------------------------------
        _lambda_term(mu, c, jump, Z[k], Z[k - 1], Cu[10], Pc[10], Cu[9], UNa, MON, nx, dp_k, dp_p, grad)
        for i in range(N):
            muc[i] = c * mu[i]
        # ---- the step grid: dJ/dh_k, and through a located crossing dJ/dθ -----------------
        if jump or hdep[k] < 0:
            t_carry, hc_carry, hdep_carry = 0.0, 0.0, 0      # an event instant is fixed
        else:
            tb = dJt[k] + t_carry - (hc_carry if hdep_carry == 2 else 0.0)
            li = loc[k]
            if li >= 0:
                # R_k saw f at the Newton solution: a limit reached there was clipped only after
                zbuf[:] = L_zn[li]
                evaluate(zbuf, F_k, f_jd, FAM, Xb, NET, MON, zc)
                stats[1] += 1
            hb = tb + _h_term(mu, F_k, F_p, UNa) + (GROWTH * hc_carry if hdep_carry == 1 else 0.0)
            htb = hb
            if li >= 0:
                # h_k = θ h_trial, θ = a / (a - b): a at z_{k-1}, b at the trial step's end
                # (th = h_k/h_trial is θ times the halvings after the location, if any)
                th, ht, a, bz = L_th[li], L_ht[li], L_a[li], L_b[li]
                htb = th * hb
                thb = ht * hb * th * (a - bz) / a
                ab = -thb * bz / (a - bz) ** 2
                bb = thb * a / (a - bz) ** 2
                for i in range(N):
                    inj[i] = ab * L_ga[li, i]
                    nu[i] = bb * L_gb[li, i]
                for mm in range(nm):
                    grad[mm] += ab * L_gla[li, mm] + bb * L_glb[li, mm]
                # the trial step R(z_trial, z_{k-1}, h_trial, λ) = 0: its own adjoint ν
                zbuf[:] = L_zt[li]
                evaluate(zbuf, F, f_jd, FAM, Xb, NET, MON, zc)
                stats[1] += 1
                if not solve_t(nu, 0.5 * ht, L_zt[li], Xb, NET, LU, EL, lu_c, stats, jump, r_buf, y_buf):
                    return False
                _lambda_term(nu, 0.5 * ht, False, L_zt[li], Z[k - 1], Xb[10], Pc[10], Xb[9], UNa, MON, nx,
                             dp_k, dp_p, grad)
                htb += _h_term(nu, F, F_p, UNa)
                for i in range(N):
                    mu[i] += nu[i]
                    muc[i] += 0.5 * ht * nu[i]
            t_carry, hc_carry, hdep_carry = tb, hfac[k] * htb, hdep[k]
        stats[0] += 1
        # ---- the limits put onto at z_{k-1} (D_{k-1}), and at the start of the jump -------
        _held(Pc[10], F_p, UNa, held_k)
        stats[1] += _pinned(Z[k - 1], F_p, UNa, FAM, Xb, NET, MON, mode_idx, M[k - 1] if jump else Prior[k - 1],
                            zbuf, F, zc, keep_modes, cand, held_k)
        if jump:
            held_j[:] = held_k
            _load_topology(seg[k - 1], T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, UNa, NET,
                           MON)
            cur_seg = seg[k - 1]
            _set_modes(fb, mode_idx, M[k - 1])
            zbuf[:] = Z[k - 1]
            evaluate(zbuf, F_p, f_jd, FAM, Xb, NET, MON, zc)
            stats[1] += 1
            _held(Xb[10], F_p, UNa, held_k)
            stats[1] += _pinned(Z[k - 1], F_p, UNa, FAM, Xb, NET, MON, mode_idx, Prior[k - 1], zbuf, F, zc,
                                keep_modes, cand, held_k)
        # ---- next (earlier) step ---------------------------------------------------------
        mu, mu_next = mu_next, mu
        muc, muc_next = muc_next, muc
        F_k[:] = F_p                   # f(z_{k-1}) with its own modes: step k-1's f(z_k) if they hold
        next_kind = JUMP if jump else TRAP
        modes_next[:] = modes_cur
        Pn, Pc = Pc, Pn                # Cu (Pn or Xb) is not needed any more
    return True


def _unit_buffers(system):
    """A copy of system.UN with its own signal, signal-gradient and local-Jacobian arrays,
    one local column wider (the DPREF column)."""
    UN = system.UN
    sig, gsig, jloc = UN[7], UN[9], UN[10]
    g = np.zeros(gsig.shape[:2] + (gsig.shape[2] + 1,))
    j = np.zeros(jloc.shape[:2] + (jloc.shape[2] + 1,))
    gm, jm = jacobian_masks(g, j)
    return UN[:7] + (np.zeros_like(sig), UN[8], g, j, UN[11], gm, jm)


def _zc_unit_vars(system, q):
    """The z indices and monitor indices a switching function depends on: a family
    device's unit (its states, the voltages of its buses and of its monitored branches'
    ends, its gains through DPREF) or a load's bus voltage."""
    nx = system.nx
    UN, MON = system.UN, system.MON
    off = system.FAM[6]
    if q >= off[-1]:                        # a load's low-voltage threshold: its bus voltage
        j = q - off[-1]
        npb = len(system.zc_pbus)
        b = int(system.zc_pbus[j] if j < npb else system.zc_ibus[j - npb])
        return np.array([nx + 2 * b, nx + 2 * b + 1]), np.zeros(0, np.int64)
    k = int(np.searchsorted(off, q, side="right") - 1)
    inst = system.instances[k]
    nd = len(inst.units)
    u = int(inst.units[(q - off[k]) % nd])
    x0, ns = int(UN[2][u]), int(UN[3][u])
    mons = np.flatnonzero(MON[0] == u)
    buses = set(int(b) for b in UN[5][u, :UN[4][u]]) | {int(MON[1][m]) for m in mons} | {int(MON[2][m]) for m in mons}
    idx = list(range(x0, x0 + ns)) + [nx + 2 * b + c for b in sorted(buses) for c in (0, 1)]
    return np.array(idx, np.int64), mons.astype(np.int64)


@njit(cache=True, error_model="numpy")
def _zc_fd(z, q, idx, mons, delta, FAM, UN, NET, MON, F, zc, g, gl):
    """Central differences of zc[q] over z[idx] (into g) and the gains λ[mons] (into gl)."""
    f0 = np.int64(0)
    zp = z.copy()
    lam = MON[5]
    for i in idx:
        zp[i] = z[i] + delta
        evaluate(zp, F, f0, FAM, UN, NET, MON, zc)
        up = zc[q]
        zp[i] = z[i] - delta
        evaluate(zp, F, f0, FAM, UN, NET, MON, zc)
        g[i] = (up - zc[q]) / (2.0 * delta)
        zp[i] = z[i]
    for m in mons:
        v = lam[m]
        lam[m] = v + delta
        zp[:] = z
        evaluate(zp, F, f0, FAM, UN, NET, MON, zc)
        up = zc[q]
        lam[m] = v - delta
        zp[:] = z
        evaluate(zp, F, f0, FAM, UN, NET, MON, zc)
        gl[m] = (up - zc[q]) / (2.0 * delta)
        lam[m] = v


def _zc_gradient(system, z, q, scratch, delta=1e-6):
    """∂zc_q/∂z (N) and ∂zc_q/∂λ (gains) at z with the modes in place, by central
    differences over the variables it depends on (``_zc_unit_vars``; switching functions
    are linear or smooth in them: truncation O(δ²) ~ 1e-12, round-off ~ 1e-10 relative)."""
    F, zc = scratch
    idx, mons = _zc_unit_vars(system, q)
    g = np.zeros(system.N)
    gl = np.zeros(len(system.m_lam))
    _zc_fd(np.ascontiguousarray(z, dtype=float), np.int64(q), idx, mons, float(delta), system.FAM, system.UN,
           system.NET, system.MON, F, zc, g, gl)
    return g, gl


GRID_TOL = 1e-9     # relative: two step sizes this close are the same size


def _pow2(r: float) -> float | None:
    """r if it is a power of two (2^-j, j ≥ 0: halvings) to GRID_TOL, else None."""
    if not r > 0.0:
        return None
    p = 2.0 ** round(np.log2(r))
    return p if p <= 1.0 and abs(r - p) <= GRID_TOL * p else None


def _grid(system, traj, Z, opts, M, midx):
    """How each accepted step's size came about, from the forward run's record of it
    (``Trajectory.steps``, ``integrator.advance``): the candidate size (the nominal step,
    GROWTH times the previous one after a shortened step, or the rest of the segment: a step
    ending on an event or t_end), then halvings after a failed Newton, and a located
    crossing: h_k = θ h_trial, θ = a/(a - b) by linear interpolation of switching function
    q between z_{k-1} (a) and the trial step's end (b), possibly halved again after. The
    trial step is re-solved here for the gradient of b (its end agrees with the forward's
    within the Newton tolerance). Returns the arrays ``backward`` takes and the number of
    steps whose size could not be explained (their size is then held fixed: a record that
    contradicts the rules, or a trial step that does not converge when re-solved)."""
    from pfscreen.engine.integrator import newton, predict
    t, sg = np.asarray(traj.t), np.asarray(traj.segment)
    H = traj.steps
    K = len(t) - 1
    N, nx = system.N, system.nx
    h_nom = opts.h
    hdep = np.zeros(K + 1, np.int64)
    hfac = np.ones(K + 1)
    loc = np.full(K + 1, -1, np.int64)
    rows = []
    unexplained = 0
    seg_end = {int(s_): float(t[np.flatnonzero(sg == s_)[-1]]) for s_ in np.unique(sg)}
    _, T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, _, _ = traj.topology
    cur = -1
    F, R = np.empty(N), np.empty(N)
    zc0 = np.empty(max(1, system.zc_n))
    nstat = np.zeros(5, np.int64)
    inv_tol = system.newton_inv_tol(opts)
    UN, NET, MON, FAM = system.UN, system.NET, system.MON, system.FAM
    scratch = (np.empty(N), np.empty(max(1, system.zc_n)))
    h_prev = None
    for k in range(1, K + 1):
        if sg[k] != sg[k - 1]:
            hdep[k] = -1
            h_prev = None
            continue
        t_stop = seg_end[int(sg[k])]
        hk = t[k] - t[k - 1]
        if h_prev is None:
            hc, dep = h_nom, 0
        else:
            hc, dep = (GROWTH * h_prev, 1) if GROWTH * h_prev < h_nom else (h_nom, 0)
        if t[k - 1] + hc > t_stop - 1e-9 * h_nom:
            hc, dep = t_stop - t[k - 1], 2
        h_prev = hk
        hdep[k] = dep
        h_cand, ht, q = H[k, 0], H[k, 1], int(H[k, 2])
        if abs(h_cand - hc) > GRID_TOL * hc:
            unexplained += 1             # the rules above and the forward's disagree
            hdep[k] = 3
            continue
        if q < 0:
            fac = _pow2(hk / hc)
            if fac is None:
                unexplained += 1
                hdep[k] = 3
            else:
                hfac[k] = fac
            continue
        fac = _pow2(ht / hc)
        a, b = H[k, 3], H[k, 4]
        zk = Z[k - 1].copy()
        ok = fac is not None and _pow2(hk / (a / (a - b) * ht)) is not None
        if ok:
            # the trial step, re-solved from the forward's predictor with the step's modes
            # (the forward's matrix may have been older: the same solution within the Newton
            # tolerance)
            if int(sg[k]) != cur:
                _load_topology(int(sg[k]), T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, UN, NET,
                               MON)
                cur = int(sg[k])
            zn = Z[k - 1].copy()
            _set_modes(FAM[2], midx, M[k - 1])
            evaluate(zn, F, np.int64(0), FAM, UN, NET, MON, zc0)
            fn = F[:nx].copy()
            n_prev = 2 if k >= 3 and sg[k - 3] == sg[k] else (1 if k >= 2 and sg[k - 2] == sg[k] else 0)
            predict(zk, zn, Z[k - 2] if n_prev else zn, Z[k - 3] if n_prev == 2 else zn, n_prev,
                    t[k - 1] - t[k - 2] if n_prev else 0.0, t[k - 2] - t[k - 3] if n_prev == 2 else 0.0, ht)
            ok, _ = newton(zk, zn, fn, 0.5 * ht, F, R, scratch[1], FAM, UN, NET, MON, system.LU, system.EL,
                           inv_tol, opts.max_iter, np.False_, np.zeros(1), nstat, system.ENG)
            if not ok:
                # the chord iteration on the predictor's matrix can stall where a kink lies
                # between the predictor and the solution (the forward's matrix was another):
                # full Newton, one refactorized iteration per call, from z_{k-1}
                zk[:] = zn
                for _ in range(4 * opts.max_iter):
                    ok, _ = newton(zk, zn, fn, 0.5 * ht, F, R, scratch[1], FAM, UN, NET, MON, system.LU,
                                   system.EL, inv_tol, 1, np.False_, np.zeros(1), nstat, system.ENG)
                    if ok or not np.all(np.isfinite(zk)):
                        break
        if not ok:
            unexplained += 1
            hdep[k] = 3
            continue
        hfac[k] = fac
        ga, gla = _zc_gradient(system, Z[k - 1].copy(), q, scratch)
        gb, glb = _zc_gradient(system, zk.copy(), q, scratch)
        # the located step itself, as Newton left it: the recorded point, unless UPDATE then
        # clipped a state that reached a limit (re-solved from it)
        zl = Z[k].copy()
        if H[k, 5] != 0.0:
            okl, _ = newton(zl, zn, fn, 0.5 * hk, F, R, scratch[1], FAM, UN, NET, MON, system.LU, system.EL,
                            inv_tol, opts.max_iter, np.False_, np.zeros(1), nstat, system.ENG)
            if not okl:
                zl = Z[k].copy()
        loc[k] = len(rows)
        rows.append((hk / ht, ht, a, b, ga, gla, zk.copy(), gb, glb, zl))
    nl, nm = len(rows), len(system.m_lam)

    def col(j, width):
        """Column j of the rows as an array (one dummy row when there are none: numba
        needs the arrays to exist)."""
        if width is None:
            return np.array([r[j] for r in rows] if nl else [0.0])
        return np.array([r[j] for r in rows]).reshape(nl, width) if nl else np.zeros((1, width))
    L = dict(L_th=col(0, None), L_ht=col(1, None), L_a=col(2, None), L_b=col(3, None), L_ga=col(4, N),
             L_gla=col(5, nm), L_zt=col(6, N), L_gb=col(7, N), L_glb=col(8, nm), L_zn=col(9, N))
    return hdep, hfac, loc, L, nl, unexplained


def gains_gradient(system, traj, dJw: np.ndarray, dJv: np.ndarray, k_stop: int = 0, dJt: np.ndarray | None = None,
                   opts=None) -> tuple[np.ndarray, dict]:
    """dJ/dλ for J with ∂J/∂OMEGA = dJw (points × units), ∂J/∂|V| = dJv (points × buses)
    and ∂J/∂t = dJt (points, 1/s; None: 0) along ``traj`` (engine.simulation.integrate
    with states=True and the integrator options ``opts``: every state, the topology
    segment of each point and the segments' arrays). The system's topology and modes are
    reset afterwards. Returns (gradient, statistics)."""
    from pfscreen.engine.integrator import Options
    if traj.x is None or traj.segment is None:
        raise ValueError("the trajectory must be recorded with states=True")
    opts = opts or Options()
    if opts.h_max > opts.h:
        # a step doubled on the local error is a decision the sweep does not replay
        raise ValueError("the adjoint needs the fixed step: Options.h_max must not exceed h")
    if not opts.locate_limits:
        # a limit reached inside a step and applied at its end is not differentiated through
        raise ValueError("the adjoint needs the non-windup limits located: Options.locate_limits")
    nx = system.nx
    n = len(traj.t)
    Z = np.empty((n, system.N))
    Z[:, :nx] = traj.x
    Z[:, nx::2] = traj.V.real
    Z[:, nx + 1::2] = traj.V.imag
    grad = np.zeros(len(system.m_lam))
    stats = np.zeros(4, np.int64)
    _, T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, _, _ = traj.topology
    midx = system.mode_index()
    nmode = len(midx)
    seg = np.ascontiguousarray(traj.segment, dtype=np.int64)
    if traj.modes is not None and traj.modes[0].shape == (n, nmode):
        M, Prior, Mj = (np.ascontiguousarray(a) for a in traj.modes)     # recorded by the forward run
    else:
        M, Mj, Prior = np.zeros((n, nmode)), np.zeros((n, nmode)), np.zeros((n, nmode))
        system.reset()
        replay_modes(Z, seg, T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, system.FAM, system.UN,
                     system.NET, system.MON, midx, M, Mj, Prior)
    hdep, hfac, loc, L, n_loc, unexplained = _grid(system, traj, Z, opts, M, midx)
    system.reset()
    dJt = np.zeros(n) if dJt is None else np.ascontiguousarray(dJt, dtype=float)
    ok = backward(Z, np.ascontiguousarray(traj.t), np.ascontiguousarray(traj.segment, dtype=np.int64), int(k_stop),
                  T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, system.FAM, _unit_buffers(system),
                  _unit_buffers(system), _unit_buffers(system), system.NET, system.MON, system.LU, system.EL,
                  midx, np.ascontiguousarray(dJw, dtype=float),
                  np.ascontiguousarray(dJv, dtype=float), dJt, hdep, hfac, loc, L["L_th"], L["L_ht"], L["L_a"],
                  L["L_b"], L["L_ga"], L["L_gla"], L["L_zt"], L["L_gb"], L["L_glb"], L["L_zn"], M, Mj, Prior, grad,
                  stats)
    system.reset()
    if not ok:
        raise FloatingPointError("a Newton matrix of the adjoint sweep is singular")
    return grad, {"adjoint_steps": int(stats[0]), "adjoint_evaluations": int(stats[1]),
                  "adjoint_factorizations": int(stats[2]), "adjoint_refinements": int(stats[3]),
                  "trajectory_bytes": int(Z.nbytes),
                  "located_steps": n_loc, "unexplained_steps": unexplained}
