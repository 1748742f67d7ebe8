"""The power system as one differential-algebraic system 0 = F(z), z = [x; y].

x holds every device state (machines, exciters, governors: the layout is in
``DynamicSystem.state_names``); y the real and imaginary parts of the generator-bus
voltages. The passive network (lines, constant-admittance loads, fault shunt) is
Kron-reduced onto the generator buses once per topology, so the algebraic equations
are ``I_gen(x, y) - Y_red V_G = 0``; every other bus voltage is the linear map
``V = K V_G``. For fixed states these equations are linear in y, so the network
solution after an event is unique (no spurious post-clearing solution).

``eval`` returns the right-hand side f(x, y), the network mismatch g(x, y) and the
analytic Jacobian ∂[f; g]/∂[x; y]. Units: pu on the system base, rad, s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .case import Case
from .models import DC1Exciters, Machines, TG2Governors
from .models import exciter as exc_mod
from .models import governor as gov_mod
from .models import machine as mach_mod
from .network import Network, Reduced, kron
from .powerflow import PowerFlowResult, solve_power_flow


@dataclass
class Topology:
    red: Reduced
    G: np.ndarray      # real part of Y_red
    B: np.ndarray      # imaginary part of Y_red
    ka: np.ndarray     # (nm, nG) monitored-end voltage rows of K
    kc: np.ndarray     # (nm, nG) monitored-branch current rows


class DynamicSystem:
    """A case, its power-flow point and all device models, ready to integrate."""

    def __init__(self, case: Case, pf: PowerFlowResult | None = None):
        self.case = case
        self.net = Network.from_case(case)
        self.pf = pf if pf is not None else solve_power_flow(case, net=self.net)
        idx = case.bus_index()
        gens = case.generators
        self.ng = ng = len(gens)
        self.gen_names = [g.name for g in gens]
        self.gen_bus = np.array([idx[g.bus] for g in gens], dtype=np.intp)
        self.omega_b = 2 * np.pi * case.freq_hz

        self.mach = Machines([g.machine for g in gens], self.omega_b)
        self.e_gen = np.array([i for i, g in enumerate(gens) if g.exciter], dtype=np.intp)
        self.v_gen = np.array([i for i, g in enumerate(gens) if g.governor], dtype=np.intp)
        self.exc = DC1Exciters([gens[i].exciter for i in self.e_gen])
        govs = [gens[i].governor for i in self.v_gen]
        self.gov = TG2Governors(govs, [len(g.monitored) for g in govs])
        bidx = {b.name: k for k, b in enumerate(case.branches)}
        self.mon_branch = np.array([bidx[m.branch] for g in govs for m in g.monitored], dtype=np.intp)
        self.mon_at_from = np.array([case.branches[bidx[m.branch]].from_bus == m.bus
                                     for g in govs for m in g.monitored], dtype=bool)
        self.gain_names = [f"{gens[i].name}/{m.branch}" for i in self.v_gen
                           for m in gens[i].governor.monitored]

        # ---- state layout -----------------------------------------------------------
        ne, nv = self.exc.n, self.gov.n
        names, off = [], {}
        for s in mach_mod.STATES:
            off[s] = len(names)
            names += [f"{s}[{n}]" for n in self.gen_names]
        for s in exc_mod.STATES:
            off[s] = len(names)
            names += [f"{s}[{self.gen_names[i]}]" for i in self.e_gen]
        for s in gov_mod.STATES:
            off[s] = len(names)
            names += [f"{s}[{self.gen_names[i]}]" for i in self.v_gen]
        self.nx = nx = len(names)
        off["vR"], off["vI"] = nx, nx + ng
        self.state_names = names
        self.N = nx + 2 * ng
        self.off = off
        ar = np.arange
        self.ix = {s: off[s] + ar(ng) for s in mach_mod.STATES}
        self.ix.update({s: off[s] + ar(ne) for s in exc_mod.STATES})
        self.ix["x"] = off["x"] + ar(nv)
        self.ix["vR"], self.ix["vI"] = nx + ar(ng), nx + ng + ar(ng)
        # local columns of each machine: LOCAL = (delta, eq1, ed1, vr, vi)
        self.sl = {k: slice(int(v[0]), int(v[-1]) + 1) if len(v) else slice(0, 0)
                   for k, v in self.ix.items()}
        self.e_sel = slice(None) if ne == ng else self.e_gen
        self.v_sel = slice(None) if nv == ng else self.v_gen
        self.mcols = np.stack([self.ix["delta"], self.ix["eq1"], self.ix["ed1"],
                               self.ix["vR"], self.ix["vI"]])

        # ---- constant-admittance loads at the pre-fault voltage, topologies -------
        V0 = self.pf.V
        self.V0 = V0
        y_load = np.conj(self.pf.Sload) / np.abs(V0) ** 2
        self.Ybus = self.net.ybus(shunt=y_load).toarray()
        self._topos: dict[int | None, Topology] = {}
        self.set_topology(None)

        # ---- initial state ----------------------------------------------------------
        Vg = V0[self.gen_bus]
        delta, eq1, ed1, vf0, pm0 = self.mach.initialize(Vg, self.pf.Sgen)
        self.vf_const = vf0.copy()    # field voltage of machines without exciter
        self.pm_const = pm0.copy()    # mechanical power of machines without governor
        self.gov.pm0 = pm0[self.v_gen].copy()
        z0 = np.zeros(self.N)
        z0[self.ix["delta"]] = delta
        z0[self.ix["omega"]] = 1.0
        z0[self.ix["eq1"]] = eq1
        z0[self.ix["ed1"]] = ed1
        if ne:
            vm, vr, rf, vf = self.exc.initialize(np.abs(Vg[self.e_gen]), vf0[self.e_gen])
            for s, v in zip(exc_mod.STATES, (vm, vr, rf, vf)):
                z0[self.ix[s]] = v
        z0[self.ix["vR"]] = Vg.real
        z0[self.ix["vI"]] = Vg.imag
        self.z0 = z0
        Sf, St = self.net.flows(V0)
        self.P0 = np.where(self.mon_at_from, Sf.real[self.mon_branch], St.real[self.mon_branch])
        self._eye_x = (np.arange(nx), np.arange(nx))

    # ------------------------------------------------------------------------------
    def topology(self, key: tuple[int, float] | None) -> Topology:
        """The reduced network, intact (None) or with a fault shunt ``(bus index, x pu)``."""
        if key not in self._topos:
            Y = self.Ybus.copy()
            if key is not None:
                fault_bus, fault_x = key
                Y[fault_bus, fault_bus] += 1.0 / (1j * fault_x)
            red = kron(Y, self.gen_bus)
            K = red.K
            br = self.mon_branch
            f, t = self.net.f[br], self.net.t[br]
            a = np.where(self.mon_at_from, f, t)
            b = np.where(self.mon_at_from, t, f)
            Yaa = np.where(self.mon_at_from, self.net.Yff[br], self.net.Ytt[br])
            Yab = np.where(self.mon_at_from, self.net.Yft[br], self.net.Ytf[br])
            ka = K[a]
            kc = Yaa[:, None] * K[a] + Yab[:, None] * K[b]
            self._topos[key] = Topology(red, red.Y.real.copy(), red.Y.imag.copy(), ka, kc)
        return self._topos[key]

    def set_topology(self, key: tuple[int, float] | None) -> None:
        self.topo = self.topology(key)

    def set_gains(self, lam: np.ndarray) -> None:
        self.gov.set_gains(lam)

    # ------------------------------------------------------------------------------
    def residual(self, z: np.ndarray, F: np.ndarray, update_discrete: bool = False):
        """Write [f(z); g(z)] into F. ``update_discrete`` re-decides the exciter limit
        lock from z (done once at the start of every step). Returns (pm, vf)."""
        sl, mach, exc, gov, tp = self.sl, self.mach, self.exc, self.gov, self.topo
        delta, omega, eq1, ed1 = z[sl["delta"]], z[sl["omega"]], z[sl["eq1"]], z[sl["ed1"]]
        vr, vi = z[sl["vR"]], z[sl["vI"]]
        _, _, _, _, id_, iq, Ir, Ii, pe = mach.currents(delta, eq1, ed1, vr, vi)
        if exc.n:
            eg = self.e_sel
            vf = self.vf_const.copy()
            vfe = z[sl["vf"]]
            vf[eg] = vfe
            exc.rhs((F[sl["vm"]], F[sl["vr"]], F[sl["rf"]], F[sl["vf"]]),
                    np.hypot(vr[eg], vi[eg]), z[sl["vm"]], z[sl["vr"]], z[sl["rf"]], vfe,
                    update_discrete)
        else:
            vf = self.vf_const
        if gov.n:
            vg = self.v_sel
            pm = self.pm_const.copy()
            if gov.Lam.size and gov.any_gain:
                V = vr + 1j * vi
                P = (tp.ka @ V * np.conj(tp.kc @ V)).real
                u = gov.input(omega[vg], P - self.P0)
            else:
                u = (omega[vg] - 1.0) / gov.R
            xg = z[sl["x"]]
            pm[vg], _ = gov.output(xg, u)
            F[sl["x"]] = gov.rhs(xg, u)
        else:
            pm = self.pm_const
        mach.rhs((F[sl["delta"]], F[sl["omega"]], F[sl["eq1"]], F[sl["ed1"]]),
                 omega, eq1, ed1, pe, id_, iq, pm, vf)
        G, B = tp.G, tp.B
        F[sl["vR"]] = Ir - (G @ vr - B @ vi)
        F[sl["vI"]] = Ii - (B @ vr + G @ vi)
        return pm, vf

    def jacobian(self, z: np.ndarray) -> np.ndarray:
        """The dense analytic Jacobian ∂[f; g]/∂z at z (limiter locks as last decided)."""
        ix, sl = self.ix, self.sl
        mach, exc, gov, tp = self.mach, self.exc, self.gov, self.topo
        omega = z[sl["omega"]]
        vr, vi = z[sl["vR"]], z[sl["vI"]]
        st = mach.stator(z[sl["delta"]], z[sl["eq1"]], z[sl["ed1"]], vr, vi)
        J = np.zeros((self.N, self.N))
        if exc.n:
            eg = self.e_gen
            Vt = np.hypot(vr[eg], vi[eg])
            for (s, v), val in exc.jacobian(z[sl["vf"]]).items():
                if v == "Vt":
                    J[ix[s], ix["vR"][eg]] = val * vr[eg] / Vt
                    J[ix[s], ix["vI"][eg]] = val * vi[eg] / Vt
                else:
                    J[ix[s], ix[v]] = val
            J[ix["eq1"][eg], ix["vf"]] = 1.0 / mach.Td01[eg]
        if gov.n:
            vg = self.v_gen
            V = vr + 1j * vi
            va, ic = tp.ka @ V, tp.kc @ V
            P = (va * np.conj(ic)).real
            u = gov.input(omega[vg], P - self.P0)
            _, free = gov.output(z[sl["x"]], u)
            cic, cva = np.conj(ic)[:, None], va[:, None]
            du_dvr = gov.Lam @ (tp.ka * cic + cva * np.conj(tp.kc)).real
            du_dvi = gov.Lam @ (1j * tp.ka * cic - 1j * cva * np.conj(tp.kc)).real
            du_dw = 1.0 / gov.R
            cx = -(1.0 - gov.r12) / gov.T2
            J[ix["x"], ix["x"]] = -1.0 / gov.T2
            J[ix["x"], ix["omega"][vg]] = cx * du_dw
            J[np.ix_(ix["x"], ix["vR"])] = cx[:, None] * du_dvr
            J[np.ix_(ix["x"], ix["vI"])] = cx[:, None] * du_dvi
            # pm enters dω/dt: ∂pm = free·(∂x - (T1/T2) ∂u)
            rw = ix["omega"][vg]
            k = free / mach.M[vg]
            J[rw, ix["x"]] = k
            J[rw, ix["omega"][vg]] += -k * gov.r12 * du_dw
            J[np.ix_(rw, ix["vR"])] += (-k * gov.r12)[:, None] * du_dvr
            J[np.ix_(rw, ix["vI"])] += (-k * gov.r12)[:, None] * du_dvi
        mc = self.mcols
        J[ix["delta"], ix["omega"]] = self.omega_b
        J[ix["omega"], ix["omega"]] += -mach.D / mach.M
        J[ix["omega"][None, :], mc] += -st.dpe / mach.M
        J[ix["eq1"][None, :], mc] += -mach.kd * st.did / mach.Td01
        J[ix["eq1"], ix["eq1"]] += -1.0 / mach.Td01
        J[ix["ed1"][None, :], mc] += mach.kq * st.diq / mach.Tq01
        J[ix["ed1"], ix["ed1"]] += -1.0 / mach.Tq01
        rR, rI = ix["vR"], ix["vI"]
        J[np.ix_(rR, rR)] = -tp.G
        J[np.ix_(rR, rI)] = tp.B
        J[np.ix_(rI, rR)] = -tp.B
        J[np.ix_(rI, rI)] = -tp.G
        J[rR[None, :], mc] += st.dIr
        J[rI[None, :], mc] += st.dIi
        return J

    def outputs(self, zs: np.ndarray, V: np.ndarray):
        """Mechanical power pm and field voltage vf (time × generator) along a trajectory
        zs (time × N) with bus voltages V (time × bus)."""
        sl, gov = self.sl, self.gov
        nt = zs.shape[0]
        pm = np.tile(self.pm_const, (nt, 1))
        vf = np.tile(self.vf_const, (nt, 1))
        if self.exc.n:
            vf[:, self.e_gen] = zs[:, sl["vf"]]
        if gov.n:
            Sf, St = self.net.flows(V)
            P = np.where(self.mon_at_from, Sf.real[:, self.mon_branch], St.real[:, self.mon_branch])
            u = gov.input(zs[:, sl["omega"]][:, self.v_gen], P - self.P0)
            pm[:, self.v_gen], _ = gov.output(zs[:, sl["x"]], u)
        return pm, vf

    def end_step(self, z: np.ndarray) -> None:
        """Clip limited states after an accepted step (non-windup amplifier limit)."""
        if self.exc.n:
            i = self.ix["vr"]
            z[i] = self.exc.clip(z[i])

    # ------------------------------------------------------------------------------
    def deltas(self, z):
        return z[..., self.ix["delta"]]

    def bus_voltages(self, zs: np.ndarray, topo: Topology) -> np.ndarray:
        """Complex voltages at all buses for states zs (..., N) under ``topo``."""
        Vg = zs[..., self.ix["vR"]] + 1j * zs[..., self.ix["vI"]]
        return Vg @ topo.red.K.T
