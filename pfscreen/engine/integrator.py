"""Implicit trapezoidal integration of the DAE with events hit exactly.

Each step solves, for z = [x; y] at t + h,

    x - x_n - h/2 (f(z) + f(z_n)) = 0   (differential states),   f(z) = 0 (algebraic states),
    g(z) = 0                            (network)

by Newton's method with the engine's analytic Jacobian (``engine/kernels.py``: device
states eliminated unit by unit, the network by a sparse block LU). The matrix is
refactorized only when Newton converges slowly (simplified Newton), so on a smooth
trajectory one factorization serves many steps. The first evaluation at z_n supplies the
history term and the discrete modes of the step (limiter locks), decided once per step.

Discrete changes inside a step (a limit reached or released, a load crossing its
low-voltage threshold) are located: every family returns switching functions, and a
step in which one changes sign is redone to end where the linear interpolation puts the
crossing. A family's *kinks* (``Family.kinks``: a windup clip or a min/max selector,
evaluated pointwise at every Newton iterate, so the residual stays continuous and only
its slope changes) may be stepped over instead (``Options.locate_kinks = False``): a
kink inside a step costs that step one order of local error, O(h²), so the method stays
second order globally, and each kink not located saves two to three factorizations
(ACTIVSg2000's stabilizer clips are crossed hundreds of times per run: 2.4× fewer
factorizations). The constant depends on the loop behind the clip: ieee14's bus fault moves 4.9e-3 rad from a fine-step reference instead of 4.4e-4,
against 3.4e-3 instead of 2.2e-3 rad on an ACTIVSg2000 line fault (docs/validation.md);
so locating stays the default. A non-windup limit (a state held at its limit,
``Family.nonwindup``) switches the state's derivative, not the state: stepped over
(``Options.locate_limits = False``) the state ends the step beyond its limit and UPDATE
puts it back on it, so its loop sees the overshoot for less than a step, an O(h²) local
error like a kink's. A cut-off or a threshold that switches an output changes the
residual discontinuously and is always located.

Events (faults, switching, trips) are applied between calls to ``advance``:
the algebraic jump is the same Newton iteration with h = 0 (states held), so both the
pre- and post-event points are recorded at the same t.

A step whose Newton iteration fails is retried with half the step, down to h_min; beyond
that the run ends ``newton_failed``. Loss of synchronism (within an island, the rotor-
angle spread above max_spread) ends it ``unstable``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from pfscreen.models.base import JAC, UPDATE

# flags and booleans passed between compiled functions as typed values, not literals: a
# literal argument makes numba compile the callee once more per distinct value


ZC_TOL = 1e-9      # switching functions within this of zero at both ends of a step: no crossing
CHATTER_STEPS, CHATTER_COUNT, MUTE_STEPS = 5, 3, 50   # located 3 times within 5 steps: muted for 50
GROWTH = 4.0       # after a shortened step the next may be this much longer (engine/adjoint.py mirrors it)
QUIET_STEPS = 3    # steps in a row with room for twice the step before it is doubled (Options.h_max)
# Newton's test on the states of exciters, governors and stabilizers, relative to Options.tol:
# they reach the network only through the machine's field and torque, which integrate them
# (EFD through T'do, PM through the rotor), while a regulator's state behind a high gain moves
# far more per iteration than the voltage it regulates (ACTIVSg2000's EXAC2, KA = 1000:
# about 90x the terminal voltage's update at h = 0.01). Held to tol itself, those states
# cost a further Newton iteration on most steps (21 % more iterations on ACTIVSg2000's line
# faults) for no change in the network's solution, and at tol = 1e-10 they sometimes do
# not converge (a step halved on 4002-3119, which moved that run by 8e-5 rad)
CONTROL_TOL = 100.0


@dataclass
class Options:
    h: float = 0.01            # nominal step, s
    h_min: float = 1e-5        # smallest step before giving up, s
    tol: float = 1e-8          # Newton: largest update of a bus voltage or machine state (pu / rad);
                               # a control system's states are held to CONTROL_TOL times it
    max_iter: int = 12         # Newton iterations per step attempt
    max_spread: float = np.pi  # loss-of-synchronism threshold on max δ - min δ within an island, rad
    locate_kinks: bool = True  # False: step over the families' kinks (see the module doc)
    locate_limits: bool = True  # False: step over their non-windup limits too (see the module doc)
    h_max: float = 0.0         # > h: a step may grow to h_max where the local error allows (0: fixed h)
    lte_tol: float = 1e-5      # the local error allowed a step longer than h (pu of voltage, rad)


@njit(cache=True, inline="always", error_model="numpy")
def _copy(dst, src):
    """dst[:] = src as a loop (array-to-array slice assignment compiles a shape check
    with its formatted error message: seconds of first-use compilation)."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


@njit(cache=True, inline="always", error_model="numpy")
def predict(zk, zn, zprev, zprev2, n_prev, hprev, hprev2, h):
    """zk = the predictor of a step h (s) from zn: the polynomial through the last (up to)
    three points of the segment (zn, zprev hprev before it, zprev2 hprev2 before that;
    n_prev of them behind zn) evaluated at +h. (Loops, not array expressions: those compile
    to seconds of broadcasting code.)"""
    N = zk.shape[0]
    if n_prev >= 2:
        # Lagrange weights for nodes 0 (zn), -hprev, -(hprev + hprev2) at +h
        a1, a2 = hprev, hprev + hprev2
        w0 = (h + a1) * (h + a2) / (a1 * a2)
        w1 = -h * (h + a2) / (a1 * (a2 - a1))
        w2 = h * (h + a1) / (a2 * (a2 - a1))
        for k in range(N):
            zk[k] = w0 * zn[k] + w1 * zprev[k] + w2 * zprev2[k]
    elif n_prev == 1:
        r = h / hprev
        for k in range(N):
            zk[k] = zn[k] + (zn[k] - zprev[k]) * r
    else:
        _copy(zk, zn)


@njit(cache=True, error_model="numpy")
def newton(zk, zn, fn, cc, F, R, zc, FAM, UN, NET, MON, LU, EL, inv_tol, max_iter, have_lu, lu_cc, stats, ENG):
    """Newton iteration for one step (cc = h/2) or an algebraic jump (cc = 0) from the
    predictor zk (updated in place), to the tolerance 1/inv_tol[k] on each unknown's
    update (``System.newton_inv_tol``; pu, rad). ``have_lu``: the factorization in LU/EL may be
    reused (it is refreshed when convergence is slow); every factorization records its cc
    in lu_cc[0]. ENG: the engine's kernels (``kernels.engine_table``). Returns
    (converged, a factorization is in LU/EL)."""
    evaluate, build_and_factor, newton_solve = ENG[0][0], ENG[1][0], ENG[2][0]
    nb = NET[3].shape[0]
    N = zk.shape[0]
    nx = N - 2 * nb
    x_alg = UN[11]
    f_none, f_jac = np.int64(0), np.int64(JAC)
    fresh = False
    if not have_lu:
        stats[2] += 1
        evaluate(zk, F, f_jac, FAM, UN, NET, MON, zc)
        lu_cc[0] = cc
        if not build_and_factor(cc, zk, UN, NET, LU, EL):
            return False, False
        have_lu, fresh = True, True
    else:
        evaluate(zk, F, f_none, FAM, UN, NET, MON, zc)
    prev = np.inf
    it = 0
    while it < max_iter:
        for k in range(nx):
            if x_alg[k]:
                R[k] = F[k]
            else:
                R[k] = zk[k] - zn[k] - cc * (F[k] + fn[k])
        for k in range(nx, N):
            R[k] = F[k]
        newton_solve(R, UN, LU, EL, nx)
        stats[1] += 1
        err = 0.0              # the largest update, in units of its tolerance
        for k in range(N):
            zk[k] -= R[k]
            a = abs(R[k]) * inv_tol[k]
            if not a < np.inf:
                err = np.inf
            elif a > err:
                err = a
        if not err < np.inf:
            return False, False
        # converged when the update, or the error left after it as estimated from the
        # contraction rate (rho/(1-rho)·|dz|), is below tolerance
        # (F and zc are left from the iterate before this last update: within tolerance of the
        # converged point, which is all the history term and the crossing test need)
        rho = err / prev if prev < np.inf else 1.0
        if err < 1.0 or (rho < 0.5 and rho / (1.0 - rho) * err < 1.0):
            return True, have_lu
        # a jump (cc = 0) is rare and may be far from linear: full Newton there
        if cc == 0.0 or (not fresh and (err > 0.25 * prev or it >= 3)):
            # a stale matrix converges too slowly: refactorize at this iterate
            stats[2] += 1
            evaluate(zk, F, f_jac, FAM, UN, NET, MON, zc)
            lu_cc[0] = cc
            if not build_and_factor(cc, zk, UN, NET, LU, EL):
                return False, False
            fresh, prev = True, np.inf
            it += 1
            continue
        evaluate(zk, F, f_none, FAM, UN, NET, MON, zc)
        if fresh and it >= 3 and err > 0.5 * prev:
            return False, False      # no longer contracting
        prev = err
        it += 1
    return False, False


@njit(cache=True, inline="always", error_model="numpy")
def local_error(zk, zp, h, hprev, hprev2, nx, ang_idx):
    """The trapezoidal step's local error (pu, rad) estimated from the corrector zk's
    distance to the predictor zp (Milne's device): both errors are third order in z''',
    -h³/12 z''' for the corrector and h (h + a1)(h + a2)/6 z''' for the quadratic
    extrapolation through the points a1 = hprev and a2 = hprev + hprev2 back. Measured on
    what the screening judges, the bus voltages (real and imaginary parts, pu) and the
    rotor angles (rad), not on the controllers' internal states: a regulator's output
    behind a gain of 400 carries a large error that its machine's voltage does not show."""
    a1, a2 = hprev, hprev + hprev2
    ct = h * h * h / 12.0
    w = ct / (ct + h * (h + a1) * (h + a2) / 6.0)
    est = 0.0
    for k in range(nx, zk.shape[0]):
        e = abs(zk[k] - zp[k])
        if e > est:
            est = e
    for u in range(ang_idx.shape[0]):
        e = abs(zk[ang_idx[u]] - zp[ang_idx[u]])
        if e > est:
            est = e
    return w * est


@njit(cache=True, inline="always", error_model="numpy")
def _sign_change(a, b):
    """A switching function crossed zero between a and b (a sign change within round-off
    of zero is a quantity sitting on its boundary, a state at its limit: no crossing)."""
    return ((a > 0.0 and b < 0.0) or (a < 0.0 and b > 0.0)) and max(abs(a), abs(b)) > ZC_TOL


@njit(cache=True, inline="always", error_model="numpy")
def _crossed(zc0, zc1, watch):
    """One of the switching functions ``watch`` (indices) changed sign over the step."""
    for i in range(watch.shape[0]):
        if _sign_change(zc0[watch[i]], zc1[watch[i]]):
            return True
    return False


@njit(cache=True, error_model="numpy")
def _spread_exceeded(z, ang_idx, island, n_island, max_spread):
    if n_island == 0:
        return False
    lo = np.full(n_island, np.inf)
    hi = np.full(n_island, -np.inf)
    for u in range(ang_idx.shape[0]):
        i = island[u]
        if i >= 0:
            d = z[ang_idx[u]]
            if d < lo[i]:
                lo[i] = d
            if d > hi[i]:
                hi[i] = d
    for i in range(n_island):
        if hi[i] - lo[i] > max_spread:
            return True
    return False


@njit(cache=True, error_model="numpy")
def _record(z, t, rec_t, rec_z, rec_idx, rec_s, sig_rows, sig, nrec):
    rec_t[nrec] = t
    for j in range(rec_idx.shape[0]):
        rec_z[nrec, j] = z[rec_idx[j]]
    ng = sig.shape[1]
    for r in range(sig_rows.shape[0]):
        for u in range(ng):
            rec_s[nrec, r * ng + u] = sig[sig_rows[r], u]


def no_modes() -> tuple:
    """MR (see ``advance``) of a run that records no modes and no step record."""
    e = np.zeros((0, 0))
    return (np.zeros(0, np.int64), e, e, e, np.zeros((0, 6)))


@njit(cache=True, inline="always", error_model="numpy")
def _snap(fb, midx, dst, k):
    """dst[k] = the discrete modes now in place (positions midx of the family buffer)."""
    for q in range(midx.shape[0]):
        dst[k, q] = fb[midx[q]]


@njit(cache=True, inline="always", error_model="numpy")
def advance(z, t, t_stop, FAM, UN, NET, MON, LU, EL, h_nom, h_min, grow, inv_tol, max_iter, max_spread,
            rec_t, rec_z, rec_idx, rec_s, sig_rows, nrec, stats, ang_idx, island, n_island, zc_n, zc_hits, zc_loc,
            MR, ENG):
    """Trapezoidal steps from t to t_stop, recording every accepted point. Returns
    (status, t, nrec): 0 reached t_stop, 1 loss of synchronism, 2 Newton failed,
    3 record buffer full (call again to continue). MR = (mode positions, M, Prior, Mj,
    steps): the modes after (M) and before (Prior) each point's last UPDATE, and how each
    point's step got its size (steps[k] = candidate size h_c (s), the trial size h_t (s)
    whose switching function q crossed, q, and q's values a at the step's start and b at
    the trial end, so h_k = a/(a - b) h_t; h_t = 0, q = -1 when no crossing shortened it;
    1 if the UPDATE at the step's end moved a state onto its limit, else 0), for the
    adjoint (engine/adjoint.py; no rows: nothing recorded).

    grow = (h_max, lte_tol, zc_watch) (``Options``; zc_watch: the switching functions
    stepped over, indices): with h_max > h_nom, a step of at least h_nom
    whose estimated local error (``local_error``) leaves room for twice the step
    (8 · error < lte_tol / 2, the error being O(h³)) QUIET_STEPS times in a row doubles, up
    to h_max; a step longer than h_nom whose error exceeds lte_tol, or inside which one of
    zc_watch changed sign, is redone at half the size. Events and crossings bring the
    step back to h_nom, so the growth only spans quiet stretches (a run's pre-fault
    second, a decaying tail)."""
    evaluate = ENG[0][0]
    nb = NET[3].shape[0]
    N = z.shape[0]
    nx = N - 2 * nb
    F = np.empty(N)
    R = np.empty(N)
    zprev = np.empty(N)
    zprev2 = np.empty(N)
    zn = np.empty(N)
    zk = np.empty(N)
    fn = np.empty(nx)
    h_max, lte_tol, zc_watch = grow
    growing = h_max > h_nom
    zp = np.empty(N if growing else 0)       # the predictor, for the local error
    quiet = 0
    zc0 = np.empty(zc_n)
    zc1 = np.empty(zc_n)
    zc_last = np.full(zc_n, -1000000, np.int64)
    zc_streak = np.zeros(zc_n, np.int64)
    zc_mute = np.zeros(zc_n, np.int64)
    sig = UN[7]
    f_upd = np.int64(UPDATE)
    fb, midx, steps = FAM[2], MR[0], MR[4]
    _snap(fb, midx, MR[2], nrec - 1)         # the segment's first UPDATE, at the last recorded point
    evaluate(z, F, f_upd, FAM, UN, NET, MON, zc0)
    _snap(fb, midx, MR[1], nrec - 1)
    no_lu = np.zeros(1, np.bool_)[0]          # False, typed (see the note on literals above)
    have_lu = no_lu
    lu_cc = np.zeros(1)
    n_prev, hprev, hprev2 = 0, 0.0, 0.0     # accepted points of this segment behind z
    h = h_nom
    while t < t_stop - 1e-12:
        if nrec >= rec_t.shape[0]:
            return 3, t, nrec
        h_try, target = h, -1.0
        if t + h_try > t_stop - 1e-9 * h_nom:
            h_try, target = t_stop - t, t_stop
        h_cand, h_loc, q_loc, a_loc, b_loc = h_try, 0.0, -1, 0.0, 0.0
        for k in range(nx):
            fn[k] = F[k]
        _copy(zn, z)
        located = False
        est = -1.0                  # the accepted step's local error (-1: not estimated)
        while True:
            predict(zk, zn, zprev, zprev2, n_prev, hprev, hprev2, h_try)
            if growing:
                _copy(zp, zk)
            if not (0.7 * lu_cc[0] < 0.5 * h_try < 1.4 * lu_cc[0]):
                have_lu = no_lu        # a matrix made for a step this different would converge slowly
            stale = have_lu
            ok, have_lu = newton(zk, zn, fn, 0.5 * h_try, F, R, zc1, FAM, UN, NET, MON, LU, EL, inv_tol, max_iter,
                                 have_lu, lu_cc, stats, ENG)
            if ok:
                # a discrete change inside the step: redo it to end where it happens
                theta = 1.0
                q_hit = -1
                if not located:
                    for q in range(zc_n):
                        a, b = zc0[q], zc1[q]
                        if not zc_loc[q] or zc_mute[q] > stats[0]:
                            continue           # a kink (not located), or chattering (not for a while)
                        if _sign_change(a, b):
                            th = a / (a - b)
                            if th < theta:
                                theta, q_hit = th, q
                if theta < 1.0 - 1e-9 and theta * h_try > h_min:
                    zc_hits[q_hit] += 1
                    # a function that ends a step again and again within a few steps chatters
                    # (a mode flipping back and forth): stop locating it for a while, so one
                    # element cannot hold the whole system at tiny steps
                    if stats[0] - zc_last[q_hit] <= CHATTER_STEPS:
                        zc_streak[q_hit] += 1
                        if zc_streak[q_hit] >= CHATTER_COUNT:
                            zc_mute[q_hit] = stats[0] + MUTE_STEPS
                            zc_streak[q_hit] = 0
                            stats[4] += 1
                    else:
                        zc_streak[q_hit] = 0
                    zc_last[q_hit] = stats[0]
                    h_loc, q_loc, a_loc, b_loc = h_try, q_hit, zc0[q_hit], zc1[q_hit]
                    h_try *= theta
                    target, est = -1.0, -1.0
                    located = True
                    continue
                if growing and not located and n_prev >= 2:
                    # a kink or limit stepped over inside the step: its error (O(h²) with the
                    # loop's gain) is not in the estimate, and over long steps it rings
                    # (ACTIVSg2000: 1 Hz modes at 1.6 % and 2.7 % damping where the fixed step
                    # has 2.6 % and 8.3 %), so a long step is redone and none grows past it
                    est = (-1.0 if _crossed(zc0, zc1, zc_watch)
                           else local_error(zk, zp, h_try, hprev, hprev2, nx, ang_idx))
                    if (est > lte_tol or est < 0.0) and h_try > h_nom * (1.0 + 1e-9):
                        stats[3] += 1
                        h_try = max(h_nom, 0.5 * h_try)
                        h_cand, target, quiet = h_try, -1.0, 0
                        continue
                break
            if stale:
                have_lu = no_lu
                continue       # retry once with a matrix made at the predictor
            stats[3] += 1
            h_try *= 0.5
            target = -1.0
            have_lu = no_lu
            if h_try < h_min:
                _copy(z, zn)
                return 2, t, nrec
        _copy(zprev2, zprev)
        _copy(zprev, zn)
        hprev2, hprev = hprev, h_try
        n_prev += 1
        _copy(z, zk)
        t = t + h_try
        if target >= 0.0 and abs(t - target) < 1e-9 * h_nom:
            t = target
        stats[0] += 1
        # grow back gradually after a shortened step (a located crossing or a halving): right
        # after a mode switch, short steps keep the local error of the stiff parts small
        # (jumping straight back to h_nom doubled the field-voltage error on ieee14's bus
        # fault; growing 4× at a time keeps every validation tolerance, at 25 % fewer
        # factorizations than 2× on ACTIVSg2000's N-1 runs)
        h = min(h_nom, GROWTH * h_try)
        if growing:
            # a full step (not shortened by a crossing, a halving or the segment's end)
            # of at least h_nom, with room for twice the size: doubled after QUIET_STEPS
            if est >= 0.0 and h_try == h_cand and target < 0.0 and h_try >= h_nom * (1.0 - 1e-9):
                if 16.0 * est < lte_tol:
                    quiet += 1
                else:
                    quiet = 0
                h = min(h_max, 2.0 * h_try) if quiet >= QUIET_STEPS else h_try
                if h > h_try:
                    quiet = 0
            else:
                quiet = 0
        # history term of the next step; re-decides the discrete modes (and clips)
        _snap(fb, midx, MR[2], nrec)
        evaluate(z, F, f_upd, FAM, UN, NET, MON, zc0)
        _snap(fb, midx, MR[1], nrec)
        _record(z, t, rec_t, rec_z, rec_idx, rec_s, sig_rows, sig, nrec)
        if steps.shape[0] > 0:
            steps[nrec, 0], steps[nrec, 1], steps[nrec, 2] = h_cand, h_loc, q_loc
            steps[nrec, 3], steps[nrec, 4] = a_loc, b_loc
            moved = 0.0                   # UPDATE put a state onto its limit (zk: Newton's solution)
            for i in range(nx):
                if z[i] != zk[i]:
                    moved = 1.0
                    break
            steps[nrec, 5] = moved
        nrec += 1
        if _spread_exceeded(z, ang_idx, island, n_island, max_spread):
            return 1, t, nrec
    return 0, t, nrec


@njit(cache=True, inline="always", error_model="numpy")
def jump(z, FAM, UN, NET, MON, LU, EL, inv_tol, max_iter, stats, zc_n, MR, k, ENG):
    """The algebraic jump after an event: modes re-decided (recorded as MR[3][k], the
    jump's modes), then g(x, y) = 0 (and the algebraic states) solved with the
    differential states held. True on success."""
    evaluate = ENG[0][0]
    N = z.shape[0]
    nb = NET[3].shape[0]
    nx = N - 2 * nb
    F = np.empty(N)
    R = np.empty(N)
    zc = np.empty(zc_n)
    f_upd = np.int64(UPDATE)
    evaluate(z, F, f_upd, FAM, UN, NET, MON, zc)
    _snap(FAM[2], MR[0], MR[3], k)
    zn = np.empty(N)
    _copy(zn, z)
    fn = np.zeros(nx)
    no_lu = np.zeros(1, np.bool_)[0]
    ok, _ = newton(z, zn, fn, 0.0 * inv_tol[0], F, R, zc, FAM, UN, NET, MON, LU, EL, inv_tol, 4 * max_iter, no_lu,
                   np.zeros(1), stats, ENG)
    if ok:
        evaluate(z, F, f_upd, FAM, UN, NET, MON, zc)
    return ok


@njit(cache=True, error_model="numpy")
def run_segments(z, t, seg, t_ev, T_y, T_dead, T_loads, T_mon, T_myaa, T_myab, T_alive, T_sig0, T_island, T_nisl, t_end,
                 FAM, UN, NET, MON, LU, EL, h_nom, h_min, h_max, lte_tol, zc_watch, inv_tol, max_iter, max_spread,
                 rec_t, rec_z, rec_idx, rec_s, sig_rows, rec_seg, nrec, stats, ang_idx, zc_n, zc_hits, zc_loc, MR, ENG):
    """The whole run in one compiled call: steps from (t, topology segment ``seg``) to
    t_end through the event instants t_ev; after event k the topology is T_*[k + 1]
    (Y values, dead buses, loads, monitored-branch status and two-ports, unit status, reference offsets,
    islands: prepared by the caller, see engine/simulation.py). Returns (code, t, seg, nrec):
    0 done, 1 loss of synchronism, 2 Newton failed, 3 record buffer full (grow it and call
    again with the returned t and seg), 4 the algebraic jump after an event failed."""
    K = t_ev.shape[0]
    u_alive, sig0 = UN[6], UN[8]
    y_val, dead, ld_ip, ld_iq, ld_sp, ld_sq = NET[2], NET[3], NET[4], NET[5], NET[6], NET[7]
    m_yaa, m_yab, m_on = MON[3], MON[4], MON[7]
    sig = UN[7]
    cap = rec_t.shape[0]
    while True:
        t_stop = min(t_ev[seg] if seg < K else t_end, t_end)
        code, t, n2 = advance(z, t, t_stop, FAM, UN, NET, MON, LU, EL, h_nom, h_min, (h_max, lte_tol, zc_watch),
                              inv_tol, max_iter, max_spread,
                              rec_t, rec_z, rec_idx, rec_s, sig_rows, nrec, stats, ang_idx, T_island[seg],
                              T_nisl[seg], zc_n, zc_hits, zc_loc, MR, ENG)
        for q in range(nrec, n2):
            rec_seg[q] = seg
        nrec = n2
        if code != 0:
            return code, t, seg, nrec
        if seg >= K or t >= t_end - 1e-12:
            return 0, t, seg, nrec
        if nrec >= cap:
            return 3, t, seg, nrec        # room for the post-event point first
        # the event: the topology after it, then the algebraic jump with the states held
        seg += 1
        _copy(y_val, T_y[seg])
        _copy(dead, T_dead[seg])
        _copy(ld_ip, T_loads[seg, 0])
        _copy(ld_iq, T_loads[seg, 1])
        _copy(ld_sp, T_loads[seg, 2])
        _copy(ld_sq, T_loads[seg, 3])
        _copy(m_on, T_mon[seg])
        _copy(m_yaa, T_myaa[seg])
        _copy(m_yab, T_myab[seg])
        _copy(u_alive, T_alive[seg])
        for r in range(sig0.shape[0]):
            _copy(sig0[r], T_sig0[seg, r])
        if not jump(z, FAM, UN, NET, MON, LU, EL, inv_tol, max_iter, stats, zc_n, MR, nrec, ENG):
            return 4, t, seg, nrec
        _record(z, t, rec_t, rec_z, rec_idx, rec_s, sig_rows, sig, nrec)
        rec_seg[nrec] = seg
        nrec += 1
