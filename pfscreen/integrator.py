"""Implicit trapezoidal integration of the DAE 0 = F(z) with exact events.

Each step solves, for z = [x; y] at t + h,

    x - x_n - h/2 (f(z) + f(z_n)) = 0,      g(z) = 0

by Newton's method with the system's analytic Jacobian. The first evaluation of a
step, at z_n, supplies both the history term f(z_n) and the first Newton iterate, so
a step costs one evaluation per Newton iteration. The Jacobian is refactorized only
when Newton converges slowly (a simplified Newton): on a smooth trajectory one LU
serves many steps.

Events (fault on, fault cleared) are hit exactly: a step ends at the event time, the
topology switches, and the algebraic jump is solved with the states held fixed. Both
the pre- and post-event points are recorded at the same t.

A step whose Newton iteration fails is retried with half the step, down to
``h_min``; beyond that the run ends with status ``newton_failed``. Loss of synchronism
(rotor-angle spread above ``max_spread``) ends it with ``unstable``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg.lapack import dgetrf, dgetrs


@dataclass
class Event:
    t: float
    topology: object       # passed to system.set_topology
    label: str = ""


@dataclass
class Options:
    h: float = 0.01            # nominal step, s
    h_min: float = 1e-5        # smallest step before giving up, s
    tol: float = 1e-8          # Newton: largest update (pu / rad)
    max_iter: int = 12         # Newton iterations per step attempt
    max_spread: float = np.pi  # loss-of-synchronism threshold on max δ - min δ, rad
    stop_on_unstable: bool = True


@dataclass
class Trajectory:
    t: np.ndarray
    z: np.ndarray          # (npoints, N)
    topo: np.ndarray       # topology index per point, into ``topologies``
    topologies: list
    status: str            # "ok", "unstable", "newton_failed"
    message: str = ""
    t_unstable: float | None = None
    stats: dict = field(default_factory=dict)


class _Recorder:
    """Growable store of accepted points (t, z, topology index)."""

    def __init__(self, N, cap):
        self.t = np.empty(cap)
        self.z = np.empty((cap, N))
        self.topo = np.empty(cap, dtype=np.int16)
        self.n = 0

    def add(self, t, z, topo):
        if self.n == len(self.t):
            self.t = np.concatenate([self.t, np.empty_like(self.t)])
            self.z = np.concatenate([self.z, np.empty_like(self.z)])
            self.topo = np.concatenate([self.topo, np.empty_like(self.topo)])
        k = self.n
        self.t[k] = t
        self.z[k] = z
        self.topo[k] = topo
        self.n += 1


def integrate(system, t_end: float, events: list[Event], opts: Options | None = None,
              z0: np.ndarray | None = None) -> Trajectory:
    """Integrate ``system`` (a DynamicSystem) from t = 0 to ``t_end``."""
    o = opts or Options()
    nx, N = system.nx, system.N
    z = (system.z0 if z0 is None else z0).copy()
    events = sorted(events, key=lambda e: e.t)
    topologies = [None] + [e.topology for e in events]
    cur = 0
    system.set_topology(None)
    dsl = system.sl["delta"]
    rec = _Recorder(N, int(t_end / o.h * 1.1) + 64)
    stats = {"steps": 0, "newton_iterations": 0, "jacobians": 0, "step_rejections": 0,
             "min_step": o.h}
    diag = np.arange(nx)
    F = np.empty(N)
    R = np.empty(N)
    system.residual(z, F, update_discrete=True)
    rec.add(0.0, z, cur)
    t, h, ev_i = 0.0, o.h, 0
    lu = piv = None
    lu_h = None
    z_prev = None      # previous accepted point, for the predictor
    h_prev = None
    status, message, t_unst = "ok", "", None

    def factor(zk, hh):
        A = system.jacobian(zk)
        A[:nx] *= -0.5 * hh
        A[diag, diag] += 1.0
        stats["jacobians"] += 1
        lu_, piv_, info = dgetrf(A, overwrite_a=True)
        if info > 0:
            raise np.linalg.LinAlgError("singular iteration matrix")
        return lu_, piv_

    while t < t_end - 1e-12:
        t_next_ev = events[ev_i].t if ev_i < len(events) else np.inf
        h_try, t_target = h, None
        if t + h_try > t_end - 1e-9 * o.h:
            h_try, t_target = t_end - t, t_end
        if t + h_try > t_next_ev - 1e-9 * o.h:
            h_try, t_target = t_next_ev - t, t_next_ev
        fn = F[:nx].copy()
        zn = z
        while True:
            # predictor: linear extrapolation through the last two points
            if z_prev is not None:
                zk = zn + (zn - z_prev) * (h_try / h_prev)
                system.residual(zk, F)
            else:
                zk = zn.copy()
                F[:nx] = fn
            ok, fresh, prev = False, False, np.inf
            if lu is None or lu_h != h_try:
                try:
                    lu, piv = factor(zk, h_try)
                except np.linalg.LinAlgError:
                    lu = None
                    break
                lu_h, fresh = h_try, True
            for it in range(o.max_iter):
                np.subtract(zk[:nx], zn[:nx], out=R[:nx])
                R[:nx] -= 0.5 * h_try * (F[:nx] + fn)
                R[nx:] = F[nx:]
                dz, info = dgetrs(lu, piv, R)
                stats["newton_iterations"] += 1
                zk -= dz
                err = np.max(np.abs(dz))
                if not np.isfinite(err):
                    break
                # converged when the update, or the error left after it as estimated
                # from the contraction rate (rho/(1-rho)·|dz|), is below tol
                rho = err / prev if prev < np.inf else 1.0
                if err < o.tol or (rho < 0.5 and rho / (1.0 - rho) * err < o.tol):
                    ok = True
                    break
                system.residual(zk, F)
                if not fresh and (err > 0.25 * prev or it >= 3):
                    # a stale matrix converges too slowly: refactorize at this iterate
                    lu, piv = factor(zk, h_try)
                    fresh, prev = True, np.inf
                    continue
                if fresh and it >= 3 and err > 0.5 * prev:
                    break      # no longer contracting: give up on this step size
                prev = err
            if ok:
                break
            lu = None
            if not fresh:
                continue       # retry once with a matrix made at the predictor
            stats["step_rejections"] += 1
            h_try *= 0.5
            if h_try < o.h_min:
                status = "newton_failed"
                message = (f"Newton did not converge at t = {t:.6f} s even with a step of "
                           f"{h_try * 2:.2e} s")
                break
        if status != "ok":
            break
        system.end_step(zk)
        z_prev, h_prev = zn, h_try
        z = zk
        # land exactly on event and end times (no accumulated round-off)
        t = t + h_try
        if t_target is not None and abs(t - t_target) < 1e-9 * o.h:
            t = t_target
        stats["steps"] += 1
        stats["min_step"] = min(stats["min_step"], h_try)
        # history term of the next step (also re-decides limiter locks)
        system.residual(z, F, update_discrete=True)
        rec.add(t, z, cur)
        if h_try < h:
            h = min(o.h, 2 * h_try)
        d = z[dsl]
        if d.max() - d.min() > o.max_spread and t_unst is None:
            t_unst = t
            if o.stop_on_unstable:
                status = "unstable"
                message = (f"loss of synchronism at t = {t:.4f} s (rotor-angle spread above "
                           f"{np.degrees(o.max_spread):.0f} deg)")
                break
        while ev_i < len(events) and abs(events[ev_i].t - t) < 1e-9:
            cur = ev_i + 1
            system.set_topology(events[ev_i].topology)
            z, ok = _algebraic_jump(system, z, o)
            if not ok:
                status, message = "newton_failed", f"network solution failed after event at t = {t:.6f} s"
                break
            system.residual(z, F, update_discrete=True)
            rec.add(t, z, cur)
            lu, z_prev, h = None, None, o.h
            ev_i += 1
        if status != "ok":
            break
    if status == "ok" and t_unst is not None:
        status = "unstable"
    n = rec.n
    return Trajectory(rec.t[:n].copy(), rec.z[:n].copy(), rec.topo[:n].copy(), topologies,
                      status, message, t_unst, stats)


def _algebraic_jump(system, z, o: Options):
    """Solve g(x, y) = 0 for y with the states x held (after a topology change).
    g is linear in y for fixed x, so one solve is exact; the loop guards round-off."""
    nx = system.nx
    z = z.copy()
    F = np.empty(system.N)
    for _ in range(o.max_iter):
        system.residual(z, F)
        dy = np.linalg.solve(system.jacobian(z)[nx:, nx:], -F[nx:])
        z[nx:] += dy
        if np.max(np.abs(dy)) < o.tol:
            return z, True
    return z, False
