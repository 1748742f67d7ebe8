"""The steady state a System must settle to after events, computed independently as a
power flow of the post-event network.

For classical machines (constant e' behind ra + j x'd), droop governors (tg2, TGOV1) or
none, damping D and frequency-independent loads and network, a post-event equilibrium
is a *rotating* one: every unit of an island turns at one speed ω_s (its frequency),
all voltage phasors of the island turn at (ω_s - 1)·ω_b in the synchronous frame, and
magnitudes and angle differences are constant. That state is exactly the solution of a
power flow (each load as the time domain represents it) of the post-event network
augmented by an internal bus per unit behind ra + j x'd (on the system base), where
each internal bus is a PV bus at |e'| whose P is the unit's air-gap power at ω_s:

    P_i = kb_i (pm0_i + DPREF_i - (ω_s - 1) (G_i + D_i)),   G_i = 1/R (tg2), 1/R + Dt (TGOV1), 0
    DPREF_i = -Σ_m λ_m (on_m P_m - P_m0) / kb_i        (the paper's feedback, Eq. 4)

with P_m the flow entering monitored branch m at its measured end (zero for an opened
branch). The unknowns beyond the power flow are ω_s per island and the monitored flows;
one unit per island is the power flow's slack, and ω_s is the value at which the slack's
P also follows its droop law. So the comparison is exact: nothing is taken from the
simulation, and the two agree up to the integration's convergence to its equilibrium.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import fsolve
from scipy.sparse.csgraph import connected_components
import scipy.sparse as sp

from pfscreen.case.model import Branch, Bus, Generator, Shunt
from pfscreen.engine.powerflow import solve_power_flow
from pfscreen.models.base import SIG


@dataclasses.dataclass
class Equilibrium:
    V: np.ndarray               # case bus order (0 at dead buses)
    omega: np.ndarray           # per unit (nan for tripped units)
    island_of_unit: np.ndarray
    p_air: np.ndarray           # per unit, system base
    pf: object


def _unit_param(system, role, name, u, default=0.0):
    units, vals = system.params(role, name)
    hit = np.flatnonzero(units == u)
    return float(vals[hit[0]]) if len(hit) else default


def droop_equilibrium(system) -> Equilibrium:
    """The equilibrium of ``system`` in its current topology (``system.topo``, after
    ``events.apply`` and ``apply_topology``)."""
    case, topo = system.case, system.topo
    ng = system.ng
    for u in range(ng):
        assert system.unit_devices[u]["machine"].name == "classical", "classical machines only"
        assert "exciter" not in system.unit_devices[u]
    kb = system.kb
    pm0 = system.sig0[SIG["PM"]]
    gov = np.zeros(ng)
    for u in range(ng):
        g = system.unit_devices[u].get("governor")
        if g is None:
            continue
        if g.name == "tg2":
            gov[u] = 1.0 / _unit_param(system, "governor", "R", u)
        elif g.name == "TGOV1":
            gov[u] = 1.0 / _unit_param(system, "governor", "R", u) + _unit_param(system, "governor", "Dt", u)
        else:
            raise AssertionError(f"governor {g.name} not handled")
    D = np.array([_unit_param(system, "machine", "D", u) for u in range(ng)])
    ra = np.array([_unit_param(system, "machine", "ra", u) for u in range(ng)])
    xd1 = np.array([_unit_param(system, "machine", "xd_prime", u) for u in range(ng)])
    ep = np.array([_unit_param(system, "machine", "e_p", u) for u in range(ng)])
    alive = topo.unit_alive.copy()

    # islands of the post-event network (internal buses hang on their terminals)
    br = system.br
    on = topo.branch_on
    nb = system.nb
    g = sp.coo_matrix((np.ones(int(on.sum())), (br.f[on], br.t[on])), shape=(nb, nb))
    _, comp = connected_components(g, directed=False)
    isl_units: dict[int, list[int]] = {}
    for u in np.flatnonzero(alive):
        isl_units.setdefault(int(comp[system.unit_bus[u]]), []).append(int(u))
    islands = sorted(isl_units)
    slack_of = {i: isl_units[i][0] for i in islands}
    island_of_unit = np.full(ng, -1)
    for i in islands:
        island_of_unit[isl_units[i]] = islands.index(i)

    # the augmented case
    buses = [dataclasses.replace(b, kind="pq", vm=1.0, va_deg=0.0) for b in case.buses]
    branches = [dataclasses.replace(b, in_service=bool(on[k])) for k, b in enumerate(case.branches)]
    top = max(b.id for b in case.buses)
    internal = {}
    for u in np.flatnonzero(alive):
        bid = top + 1 + int(u)
        internal[int(u)] = bid
        buses.append(Bus(bid, f"E{u}", vm=float(ep[u])))
        term = case.buses[system.unit_bus[u]].id
        branches.append(Branch(f"int{u}", bid, term, r=float(ra[u] / kb[u]), x=float(xd1[u] / kb[u])))
    # each load as the time domain simulates it (the load model's conversion made at
    # the pre-event power-flow voltage), with the events' trips and scalings
    w = topo.load_on * topo.load_scale
    loads = [dataclasses.replace(ld, p=f * system.load_s[k].real, q=f * system.load_s[k].imag,
                                 ip=f * system.load_i[k].real, iq=f * system.load_i[k].imag,
                                 yp=f * system.load_y[k].real, yq=f * system.load_y[k].imag, in_service=True)
             for k, (ld, f) in enumerate(zip(case.loads, w))]
    shunts = list(case.shunts)
    for b, yf in topo.fault_y.items():
        shunts.append(Shunt(f"fault{b}", case.buses[b].id, g=float(yf.real), b=float(yf.imag)))
    mon = [(k, system.m_unit[k], system.m_branch[k], system.m_a[k], system.m_b[k], system.m_yaa[k],
            system.m_yab[k], system.m_lam[k], system.m_p0[k]) for k in range(len(system.m_unit))]

    def p_air(omegas, flows):
        p = np.zeros(ng)
        dpref = np.zeros(ng)
        for (k, u, brk, a, b, yaa, yab, lam, p0), pk in zip(mon, flows):
            dpref[u] += -lam / kb[u] * ((pk if on[brk] else 0.0) - p0)
        for u in np.flatnonzero(alive):
            dw = omegas[island_of_unit[u]] - 1.0
            p[u] = kb[u] * (pm0[u] + (dpref[u] if "governor" in system.unit_devices[u] else 0.0)
                            - dw * (gov[u] + D[u]))
        return p

    def power_flow(omegas, flows):
        p = p_air(omegas, flows)
        gens = []
        for u in np.flatnonzero(alive):
            g0 = case.generators[system.unit_gen[u]]
            kind = "slack" if slack_of[comp[system.unit_bus[u]]] == u else "pv"
            gens.append(dataclasses.replace(g0, bus=internal[int(u)], kind=kind, p_set=float(p[u]),
                                            v_set=float(ep[u]), reg_bus=None, q_max=np.inf, q_min=-np.inf,
                                            feedback=()))
        c = dataclasses.replace(case, buses=tuple(buses), branches=tuple(branches), generators=tuple(gens),
                                loads=tuple(loads), shunts=tuple(shunts))
        res = solve_power_flow(c, q_limits=False, start="flat", tol=1e-12)
        return res, p, gens

    def flows_of(V):
        out = []
        for (k, u, brk, a, b, yaa, yab, lam, p0) in mon:
            va, vb = V[a], V[b]
            out.append(float((va * np.conj(yaa * va + yab * vb)).real))
        return np.array(out)

    n_isl = len(islands)

    def resid(xv):
        omegas, flows = xv[:n_isl], xv[n_isl:]
        res, p, gens = power_flow(omegas, flows)
        r = []
        for j, i in enumerate(islands):
            u = slack_of[i]
            pos = [gg.name for gg in gens].index(case.generators[system.unit_gen[u]].name)
            r.append((res.S_gen[pos].real - p[u]) / kb[u])
        return np.concatenate([r, flows_of(res.V[:nb]) - flows])

    x0 = np.concatenate([np.ones(n_isl), system.m_p0.copy()])
    sol, info, ier, msg = fsolve(resid, x0, xtol=1e-14, full_output=True)
    assert np.max(np.abs(resid(sol))) < 1e-10, msg
    res, p, _ = power_flow(sol[:n_isl], sol[n_isl:])
    omega = np.full(ng, np.nan)
    for u in np.flatnonzero(alive):
        omega[u] = sol[island_of_unit[u]]
    return Equilibrium(res.V[:nb], omega, island_of_unit, p, res)
