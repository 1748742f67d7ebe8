"""Helpers for the engine tests: where the shared PSS/E cases are, and the checks of
the engine's Newton matrix and local Jacobians against finite differences of its own
residual (``kernels.evaluate``)."""

from __future__ import annotations


import numpy as np
import pytest

from pfscreen.engine.kernels import build_and_factor, evaluate, newton_solve
from pfscreen.models.base import JAC, SIG, UPDATE
from tests.shared_data import SHARED


def psse_case(raw: str, dyr: str, **kw):
    """A PSS/E case from shared/cases/psse (``unsupported="drop"``), or skip."""
    from pfscreen.io.psse import read_psse
    sh = SHARED
    if sh is None:
        pytest.skip("shared/cases/psse not found (set PFSCREEN_SHARED)")
    base = sh / "cases" / "psse"
    if not (base / raw).exists() or not (base / dyr).exists():
        pytest.skip(f"{raw} / {dyr} not in {base}")
    case, _ = read_psse(base / raw, base / dyr, unsupported="drop", **kw)
    return case


def shipped_cases() -> list[str]:
    """Every shipped YAML file that is a case (the others are contingency lists)."""
    from pfscreen.io.cases import builtin_names, resolve
    out = []
    for name in builtin_names():
        text = resolve(name).read_text()
        if "\nbuses:" in text or text.startswith("buses:"):
            out.append(name)
    return out


def fault_bus(case) -> str:
    """A bus to fault in a check: the one with the largest load (the far end of the
    first branch without loads)."""
    best, bus = -1.0, None
    for ld in case.loads:
        if abs(complex(ld.p + ld.ip + ld.yp, ld.q + ld.iq + ld.yq)) > best:
            best, bus = abs(complex(ld.p + ld.ip + ld.yp, ld.q + ld.iq + ld.yq)), ld.bus
    if bus is None:
        bus = case.branches[0].to_bus
    return next(b.key for b in case.buses if b.id == bus)


# ---------------------------------------------------------------------------------
# the residual as the engine's Newton iteration sees it

def F_of(system, z) -> np.ndarray:
    """F(z) with the modes as they stand (no UPDATE)."""
    F = np.empty(system.N)
    evaluate(z.copy(), F, 0, system.FAM, system.UN, system.NET, system.MON, np.empty(system.zc_n))
    return F


def step_residual(system, z, zn, fn, cc) -> np.ndarray:
    """R(z) of one Newton iteration (integrator.newton): x - x_n - c (f + f_n) on
    differential rows, f on algebraic rows, g on network rows. A tripped unit's states
    are frozen (F = 0 there), so its rows are x - x_n whatever their kind."""
    F = F_of(system, z)
    nx = system.nx
    R = F.copy()
    alg = system.x_alg.copy()
    dead_unit = np.zeros(nx, bool)
    for u in np.flatnonzero(system.u_alive == 0.0):
        dead_unit[system.u_xs[u]:system.u_xs[u] + system.u_ns[u]] = True
    alg &= ~dead_unit
    d = ~alg
    R[:nx][d] = z[:nx][d] - zn[:nx][d] - cc * (F[:nx][d] + fn[d])
    return R


def prepare(system, z):
    """Step-start update at z (modes re-decided, states at a limit clipped): returns
    the (possibly clipped) point."""
    z = z.copy()
    F = np.empty(system.N)
    evaluate(z, F, UPDATE, system.FAM, system.UN, system.NET, system.MON, np.empty(system.zc_n))
    return z


def factor_at(system, z, cc) -> None:
    """The engine's Newton matrix at z (evaluate with JAC, then unit elimination and LU)."""
    F = np.empty(system.N)
    evaluate(z.copy(), F, JAC, system.FAM, system.UN, system.NET, system.MON, np.empty(system.zc_n))
    ok = build_and_factor(cc, z, system.UN, system.NET, system.LU, system.EL)
    assert ok, "build_and_factor reported a singular block"


def solve(system, r) -> np.ndarray:
    d = np.ascontiguousarray(r, float).copy()
    newton_solve(d, system.UN, system.LU, system.EL, system.nx)
    return d


def scales(system, z) -> np.ndarray:
    return np.maximum(1.0, np.abs(z))


def directional(fun, z, v, s):
    """Two finite-difference estimates of the derivative of ``fun`` at z along v: fourth
    order with a step of 1e-4 and second order with 1e-6 (steps relative to the state
    sizes s). A check takes the better of the two, so that a step crossing a kink (a
    clip, a limit) does not count as an error while a wrong derivative fails both."""
    a = np.max(np.abs(v) / s)
    if a == 0.0:
        return [np.zeros_like(fun(z)), np.zeros_like(fun(z))]
    e = 1e-4 / a
    d4 = (8.0 * (fun(z + e * v) - fun(z - e * v)) - (fun(z + 2 * e * v) - fun(z - 2 * e * v))) / (12.0 * e)
    e = 1e-6 / a
    d2 = (fun(z + e * v) - fun(z - e * v)) / (2.0 * e)
    return [d4, d2]


def operator_errors(system, z, cc, n_dir=3, seed=0, zn=None) -> tuple[float, float]:
    """The engine's Newton solve against the finite-difference directional derivative
    J_fd of the step residual at z (modes as ``prepare`` left them), for random
    directions: (a) u = solve(v), error |J_fd u - v| / |v|; (b) w = J_fd v, error
    |solve(w) - v| / |v| (∞-norms). Returns the worst of each."""
    rng = np.random.default_rng(seed)
    zn = z.copy() if zn is None else zn
    fn = F_of(system, zn)[:system.nx]
    factor_at(system, z, cc)
    s = scales(system, z)
    R = lambda p: step_residual(system, p, zn, fn, cc)
    ea = eb = 0.0
    for _ in range(n_dir):
        v = rng.standard_normal(system.N) * s
        u = solve(system, v)
        ea = max(ea, min(np.max(np.abs(d - v)) for d in directional(R, z, u, s)) / np.max(np.abs(v)))
        v = rng.standard_normal(system.N) * s
        eb = max(eb, min(np.max(np.abs(solve(system, w) - v)) for w in directional(R, z, v, s)) / np.max(np.abs(v)))
    return float(ea), float(eb)


def _local_columns(system, u) -> np.ndarray:
    """Positions in z of unit u's local variables, in ``jloc``'s column order."""
    nx = system.nx
    cols = list(range(system.u_xs[u], system.u_xs[u] + system.u_ns[u]))
    for q in range(system.u_nbl[u]):
        b = system.u_lb[u, q]
        cols += [nx + 2 * b, nx + 2 * b + 1]
    return np.array(cols, np.int64)


def _groups(system) -> list[np.ndarray]:
    """Unknowns in groups such that no unit has two of one group among its local
    variables (k-th state of every unit; buses coloured greedily over the units' local
    bus sets; each bus's vr and vi apart), so one evaluation per group gives every
    unit's column for each of its local variables."""
    nx, nb = system.nx, system.nb
    groups = []
    for k in range(int(system.u_ns.max())):
        groups.append(np.array([system.u_xs[u] + k for u in range(system.ng) if k < system.u_ns[u]], np.int64))
    sets = [set(int(b) for b in system.u_lb[u, :system.u_nbl[u]]) for u in range(system.ng)]
    conflict = [set() for _ in range(nb)]
    for st in sets:
        for b in st:
            conflict[b] |= st - {b}
    colour = -np.ones(nb, np.int64)
    for b in range(nb):
        used = {colour[c] for c in conflict[b]}
        k = 0
        while k in used:
            k += 1
        colour[b] = k
    for k in range(int(colour.max()) + 1):
        bs = np.flatnonzero(colour == k)
        groups.append(nx + 2 * bs)
        groups.append(nx + 2 * bs + 1)
    return groups


def local_jacobian_errors(system, z, tamper=None) -> dict:
    """Each live unit's composed local Jacobian (``jloc``: ∂f of its states by its
    states and the (vr, vi) of its local buses) and its current's gradient (``gsig``
    rows ITR, ITI) against finite differences of ``evaluate``; also that a unit's rows
    depend on nothing outside its local variables ("nonlocal": the largest derivative
    seen there). Errors relative to max(1, |entry|); returns the worst of each kind."""
    N, nx, ng = system.N, system.nx, system.ng
    F = np.empty(N)
    zc = np.empty(system.zc_n)
    evaluate(z.copy(), F, JAC, system.FAM, system.UN, system.NET, system.MON, zc)
    jloc, gsig = system.jloc.copy(), system.gsig.copy()
    if tamper is not None:                  # (the test that the check can fail)
        tamper(jloc, gsig)
    rows_i = [SIG["ITR"], SIG["ITI"]]

    def out(p):
        evaluate(p.copy(), F, 0, system.FAM, system.UN, system.NET, system.MON, zc)
        return np.concatenate([F[:nx], system.sig[rows_i].ravel()])

    s = scales(system, z)
    groups = _groups(system)
    D = []
    for g in groups:
        e = np.zeros(N)
        e[g] = s[g]
        D.append(np.stack(directional(out, z, e, s), axis=-1))     # (nx + 2 ng, 2): d/dε of z + ε s_g
    err = {"jloc": 0.0, "current": 0.0, "nonlocal": 0.0}
    rel = lambda an, fd: float(np.max(np.min(np.abs(an[..., None] - fd) / np.maximum(1.0, np.abs(fd)), axis=-1)))
    for u in range(ng):
        if system.u_alive[u] == 0.0:
            continue
        x0, ns = system.u_xs[u], system.u_ns[u]
        cols = _local_columns(system, u)
        rows = np.r_[x0:x0 + ns]
        ri = np.array([nx + u, nx + ng + u])
        for g, d in zip(groups, D):
            hit = np.flatnonzero(np.isin(cols, g))
            if len(hit) == 0:
                err["nonlocal"] = max(err["nonlocal"], float(np.max(np.min(np.abs(d[np.r_[rows, ri]]), axis=-1))))
                continue
            assert len(hit) == 1
            j = hit[0]
            sj = s[cols[j]]
            err["jloc"] = max(err["jloc"], rel(jloc[u, :ns, j], d[rows] / sj))
            err["current"] = max(err["current"], rel(gsig[rows_i, u, j], d[ri] / sj))
    return err


# ---------------------------------------------------------------------------------
# points on a trajectory

def z_at(system, tr, k) -> np.ndarray:
    """The full unknown vector of record k of a trajectory run with ``states=True``."""
    z = np.empty(system.N)
    z[:system.nx] = tr.x[k]
    z[system.nx::2] = tr.V[k].real
    z[system.nx + 1::2] = tr.V[k].imag
    return z


def set_topology(system, events, t) -> None:
    """The topology after every event up to and including t (from the initial one)."""
    from pfscreen.engine import events as ev
    system.reset()
    for te, group in ev.group(events):
        if te <= t + 1e-12:
            ev.apply(system, group)
    system.apply_topology()


def unclipped_states(system) -> np.ndarray:
    """Differential states that no step-start update may move: those of families
    without discrete modes (a state held at a non-windup limit that moves with an
    input is put on the limit by the update, after a jump too)."""
    keep = ~system.x_alg.copy()
    for inst in system.instances:
        if inst.family.n_modes:
            keep[inst.xidx.ravel()] = False
    return keep


def held_modes(system) -> int:
    """Discrete modes currently non-zero (non-windup limits held), over all families."""
    return int(sum(np.count_nonzero(inst.mode) for inst in system.instances))
