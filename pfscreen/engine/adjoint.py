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

What is held fixed (the gradient of the discrete map on the forward run's own grid):
the step sizes and instants, including those of located switching instants, and the
modes. On runs where no limit switches this is exactly the derivative of what the
simulator computes; where a limit switches, the derivative of the switching instant
(the saltation term) is left out — see docs/gradients.md. A state clipped onto its
limit by UPDATE is treated as unclipped (derivative 1).

Cost per step: one residual-with-Jacobian evaluation at z_{k-1} (modes and the history
term), one at z_k unless the modes did not change (then the previous one is reused),
a Newton-matrix factorization and one transposed solve.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.engine.integrator import _copy
from pfscreen.engine.kernels import DPCOL, O_MODE, M_N, M_NM, build_and_factor, evaluate
from pfscreen.models.base import JAC, SIG, UPDATE
from pfscreen.network.sparse import solve_transposed

S_OMEGA, S_ITR, S_ITI = SIG["OMEGA"], SIG["ITR"], SIG["ITI"]
TRAP, JUMP = 1, 2


@njit(cache=True, error_model="numpy")
def newton_solve_t(R, UN, LU, EL, nx):
    """Solve (Newton matrix)ᵀ μ = R in place, with the factors of build_and_factor."""
    (u_bus, u_kb, u_xs, u_ns, u_nbl, u_lb, u_alive, sig, sig0, gsig, jloc, x_alg) = UN
    (lu, dinv, order, diag, nb_ptr, nb_bus, nb_low, nb_up, tr_ptr, tr, y_slot, u_slot) = LU
    (Minv, Bm, Cm, Awork, Ainv_w, Wk, piv) = EL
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
    w = Wk[0]
    for u in range(ng):
        ns, x0 = u_ns[u], u_xs[u]
        b = u_bus[u]
        for c in range(ns):
            w[c] = R[x0 + c] - Cm[u, 0, c] * ry[b, 0] - Cm[u, 1, c] * ry[b, 1]
        for r in range(ns):
            acc = 0.0
            for c in range(ns):
                acc += Minv[u, c, r] * w[c]
            R[x0 + r] = acc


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
    (u_bus, u_kb, u_xs, u_ns, u_nbl, u_lb, u_alive, sig, sig0, gsig, jloc, x_alg) = UN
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
def backward(Z, tt, seg, k_stop, T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, FAM, UNa, UNb, UNc, NET, MON,
             LU, EL, mode_idx, dJw, dJv, grad, stats):
    """The adjoint sweep from the last point down to point k_stop + 1 (contributions of the
    steps before k_stop are left out: the caller puts k_stop where the feedback is still
    exactly zero). Z: (K+1, N) points, tt their instants, seg their topology index;
    dJw (K+1, ng) ∂J/∂OMEGA, dJv (K+1, nb) ∂J/∂|V|. grad (n_gains) receives dJ/dλ.
    stats: [steps, Jacobian evaluations, factorizations]. False if a matrix is singular."""
    K = Z.shape[0] - 1
    N = Z.shape[1]
    nb = NET[3].shape[0]
    nx = N - 2 * nb
    (u_bus, u_kb, u_xs, u_ns, u_nbl, u_lb, u_alive, _s, _s0, _g, _j, x_alg) = UNa
    m_unit, m_p0, m_on = MON[0], MON[6], MON[7]
    ng = u_bus.shape[0]
    nm = m_unit.shape[0]
    L = UNa[9].shape[2]
    Le = L - 1
    fb = FAM[2]
    nmode = mode_idx.shape[0]
    mu = np.zeros(N)
    mu_next = np.zeros(N)
    F = np.empty(N)
    F_p = np.empty(N)
    zc = np.empty(max(1, FAM[6][-1] + NET[9].shape[0] + NET[10].shape[0]))
    zbuf = np.empty(N)
    modes_cur = np.empty(nmode)
    modes_next = np.empty(nmode)
    dp_k = np.zeros(nm)
    dp_p = np.zeros(nm)
    Pn, Pc, Xb = UNa, UNb, UNc
    held_k = np.zeros(nx, np.bool_)      # states the UPDATE at z_k put onto a limit (D_k = 0 there)
    held_j = np.zeros(nx, np.bool_)      # the same at the start of the jump after z_k
    next_kind = 0
    c_next = 0.0
    cur_seg = -1
    f_ujd, f_jd = np.int64(UPDATE | JAC | DPCOL), np.int64(JAC | DPCOL)   # typed flags: one evaluate entry
    for k in range(K, k_stop, -1):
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
            jl = Pn[10]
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
                        m = mu_next[i] * c_next
                        if m == 0.0:
                            continue
                        for j in range(ns):
                            mu[x0 + j] += m * jl[u, r, j]
                        for q in range(u_nbl[u]):
                            b = u_lb[u, q]
                            mu[nx + 2 * b] += m * jl[u, r, ns + 2 * q]
                            mu[nx + 2 * b + 1] += m * jl[u, r, ns + 2 * q + 1]
        # ---- the modes of step k (decided at z_{k-1}) and the Jacobian there -----------
        zbuf[:] = Z[k - 1]
        evaluate(zbuf, F_p, f_ujd, FAM, Pc, NET, MON, zc)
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
            evaluate(zbuf, F, f_jd, FAM, Cu, NET, MON, zc)
            stats[1] += 1
        # ---- + ∂j_k/∂z_k --------------------------------------------------------------
        gs = Cu[9]
        for u in range(ng):
            w = dJw[k, u]
            if w == 0.0:
                continue
            x0, ns = u_xs[u], u_ns[u]
            g = gs[S_OMEGA, u]
            for j in range(ns):
                mu[x0 + j] += w * g[j]
            for q in range(u_nbl[u]):
                b = u_lb[u, q]
                mu[nx + 2 * b] += w * g[ns + 2 * q]
                mu[nx + 2 * b + 1] += w * g[ns + 2 * q + 1]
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
        if not build_and_factor(c, Z[k], Cu, NET, LU, EL):
            return False
        stats[2] += 1
        newton_solve_t(mu, Cu, LU, EL, nx)
        # ---- dJ/dλ -= μ_kᵀ C_k ----------------------------------------------------------
        for mm in range(nm):
            u = m_unit[mm]
            kb = u_kb[u]
            dp_k[mm] = -(m_on[mm] * _branch_p(Z[k], nx, mm, MON) - m_p0[mm]) / kb
            if not jump:
                dp_p[mm] = -(m_on[mm] * _branch_p(Z[k - 1], nx, mm, MON) - m_p0[mm]) / kb
        jc, jp, gc = Cu[10], Pc[10], Cu[9]
        for mm in range(nm):
            u = m_unit[mm]
            if u_alive[u] == 0.0:
                continue
            x0, ns = u_xs[u], u_ns[u]
            acc = 0.0
            for r in range(ns):
                i = x0 + r
                if x_alg[i]:
                    acc += mu[i] * jc[u, r, Le] * dp_k[mm]
                elif not jump:
                    acc -= c * mu[i] * (jc[u, r, Le] * dp_k[mm] + jp[u, r, Le] * dp_p[mm])
            b = u_bus[u]
            acc += (mu[nx + 2 * b] * gc[S_ITR, u, Le] + mu[nx + 2 * b + 1] * gc[S_ITI, u, Le]) * u_kb[u] * dp_k[mm]
            grad[mm] -= acc
        stats[0] += 1
        # ---- the limits put onto at z_{k-1} (D_{k-1}), and at the start of the jump -------
        _held(Pc[10], F_p, UNa, held_k)
        if jump:
            held_j[:] = held_k
            _load_topology(seg[k - 1], T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, UNa, NET,
                           MON)
            cur_seg = seg[k - 1]
            zbuf[:] = Z[k - 1]
            evaluate(zbuf, F_p, f_ujd, FAM, Xb, NET, MON, zc)
            stats[1] += 1
            _held(Xb[10], F_p, UNa, held_k)
        # ---- next (earlier) step ---------------------------------------------------------
        mu, mu_next = mu_next, mu
        next_kind = JUMP if jump else TRAP
        c_next = c
        modes_next[:] = modes_cur
        Pn, Pc = Pc, Pn                # Cu (Pn or Xb) is not needed any more
    return True


def _mode_index(system) -> np.ndarray:
    """Positions of every family's discrete modes in the flat buffer FAM[2]."""
    meta = system.FAM[1]
    idx = [np.arange(m[O_MODE], m[O_MODE] + m[M_NM] * m[M_N]) for m in meta]
    return np.concatenate(idx + [np.zeros(0, np.int64)]).astype(np.int64)


def _unit_buffers(system):
    """A copy of system.UN with its own signal, signal-gradient and local-Jacobian arrays,
    one local column wider (the DPREF column)."""
    UN = system.UN
    sig, gsig, jloc = UN[7], UN[9], UN[10]
    g = np.zeros(gsig.shape[:2] + (gsig.shape[2] + 1,))
    j = np.zeros(jloc.shape[:2] + (jloc.shape[2] + 1,))
    return UN[:7] + (np.zeros_like(sig), UN[8], g, j, UN[11])


def gains_gradient(system, traj, dJw: np.ndarray, dJv: np.ndarray, k_stop: int = 0) -> tuple[np.ndarray, dict]:
    """dJ/dλ for J with ∂J/∂OMEGA = dJw (points × units) and ∂J/∂|V| = dJv (points × buses)
    along ``traj`` (engine.simulation.integrate with states=True: every state, the
    topology segment of each point and the segments' arrays). The system's topology and modes are
    reset afterwards. Returns (gradient, statistics)."""
    if traj.x is None or traj.segment is None:
        raise ValueError("the trajectory must be recorded with states=True")
    nb, nx = system.nb, system.nx
    n = len(traj.t)
    Z = np.empty((n, system.N))
    Z[:, :nx] = traj.x
    Z[:, nx::2] = traj.V.real
    Z[:, nx + 1::2] = traj.V.imag
    grad = np.zeros(len(system.m_lam))
    stats = np.zeros(3, np.int64)
    _, T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, _, _ = traj.topology
    ok = backward(Z, np.ascontiguousarray(traj.t), np.ascontiguousarray(traj.segment, dtype=np.int64), int(k_stop),
                  T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, system.FAM, _unit_buffers(system),
                  _unit_buffers(system), _unit_buffers(system), system.NET, system.MON, system.LU, system.EL,
                  _mode_index(system), np.ascontiguousarray(dJw, dtype=float),
                  np.ascontiguousarray(dJv, dtype=float), grad, stats)
    system.reset()
    if not ok:
        raise FloatingPointError("a Newton matrix of the adjoint sweep is singular")
    return grad, {"adjoint_steps": int(stats[0]), "adjoint_evaluations": int(stats[1]),
                  "adjoint_factorizations": int(stats[2]), "trajectory_bytes": int(Z.nbytes)}
