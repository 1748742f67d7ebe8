"""A case as a differential-algebraic system ready to integrate: index maps, family
instances, the network, loads, the paper's feedback, and the initial point.

``System(case)`` solves the power flow, converts the loads to their dynamic model,
initializes every device (machine, governor, stabilizer, exciter, in that order, each
from the previous ones' outputs) and checks the result is an equilibrium. It owns the
mutable *topology* (branch status, fault shunts, tripped units, load changes, reference
steps) that events change; ``reset()`` restores the initial one. The numeric work is in
``engine/kernels.py`` and ``engine/integrator.py``; this module only builds arrays.

Units: pu on the system base for the network, pu on each unit's MBASE for its devices,
rad, s.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from pfscreen.case.model import Case
from pfscreen.engine.integrator import CONTROL_TOL
from pfscreen.errors import InputError
from pfscreen.models import registry
from pfscreen.models.base import F, KERNEL_SIG, N_SIGNALS, SIG, UPDATE, Y, InitError
from pfscreen.network.admittance import branches, faulted_two_port, one_end_shunt, shunt_admittance
from pfscreen.network.sparse import analyze

ROLE_ORDER = ("machine", "governor", "stabilizer", "exciter")    # state layout within a unit
INIT_MARGIN = 0.05      # init_limits="extend": a limit is widened to 105 % of the value the point needs


def _powerflow():
    from pfscreen.engine.powerflow import solve_power_flow
    return solve_power_flow


def _kernel_list(kernels):
    """A numba typed list of the kernels (first-class functions of KERNEL_SIG), built by
    cached compiled helpers: building it with typed-list methods from Python would compile
    those methods anew in every process (seconds)."""
    from pfscreen.engine.kernels import kernel_list_append, kernel_list_new
    L = kernel_list_new(kernels[0])
    for k in kernels[1:]:
        kernel_list_append(L, k)
    return L


def _kernel(fam):
    """The family's kernel compiled for the common signature (cached on disk by numba)."""
    from numba.core.errors import NumbaExperimentalFeatureWarning
    from pfscreen.engine import precompile
    precompile.wait()           # a child may be compiling it (System.__init__)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)
        fam.kernel.compile(KERNEL_SIG)
    return fam.kernel


@dataclass
class Instance:
    """One family in this case: its devices (in unit order) and their arrays."""
    family: object
    units: np.ndarray          # (n,) unit index per device
    gens: list                 # generator index per device
    p: np.ndarray
    xidx: np.ndarray           # (n_states, n) position in z
    x0: np.ndarray = None
    mode: np.ndarray = None


@dataclass
class TopologyArrays:
    """A topology as the compiled side sees it (System.topology_arrays)."""
    y_val: np.ndarray
    dead: np.ndarray
    loads: np.ndarray          # (4, nb): constant current (re, im), constant power (re, im)
    m_on: np.ndarray
    m_yaa: np.ndarray          # monitored branches' two-port seen from the measuring end
    m_yab: np.ndarray
    u_alive: np.ndarray
    sig0: np.ndarray
    unit_island: np.ndarray
    n_island: int
    summary: dict
    override: dict             # branch -> (yff, yft, ytf, ytt, from closed, to closed): the
                               # branches open at one end or faulted along their length


@dataclass
class Topology:
    """What events change (restored by System.reset). A branch's breakers are
    ``end_closed`` (from, to); ``branch_on`` is "both ends closed" (the branch connects
    its buses), kept in step by ``events.apply``. A branch closed at one end only is the
    shunt it leaves at that end; ``line_fault`` holds faults along branches."""
    branch_on: np.ndarray              # (n_branch,) bool
    fault_y: dict = field(default_factory=dict)     # bus index -> complex shunt admittance
    unit_alive: np.ndarray = None      # (n_units,) bool
    load_on: np.ndarray = None         # (n_load,) bool
    load_scale: np.ndarray = None      # (n_load,) factor on every part
    dvref: np.ndarray = None           # (n_units,)
    dpref: np.ndarray = None           # (n_units,)
    end_closed: np.ndarray = None      # (n_branch, 2) bool: the from- and to-end breakers
    line_fault: dict = field(default_factory=dict)  # branch index -> (fraction from the from end, admittance)

    def copy(self) -> "Topology":
        return Topology(self.branch_on.copy(), dict(self.fault_y), self.unit_alive.copy(), self.load_on.copy(),
                        self.load_scale.copy(), self.dvref.copy(), self.dpref.copy(), self.end_closed.copy(),
                        dict(self.line_fault))


class System:
    """A case, its power-flow point and every device, ready to integrate."""

    def __init__(self, case: Case, pf=None):
        self.case = case
        from pfscreen.engine import precompile
        precompile.start(case)      # on a cold cache: children compile while the power flow runs
        try:
            self._build(case, pf)
        except BaseException:
            precompile.cancel()
            raise

    def _build(self, case, pf, check: bool = True):
        self.pf = pf if pf is not None else _powerflow()(case)
        self.nb = len(case.buses)
        self.bidx = case.bus_index()
        self.br = branches(case)
        self.omega_b = 2 * math.pi * case.freq_hz
        self._units(case)
        self._layout()
        self._network()
        self._loads()
        self._monitors()
        self._pattern()
        self._initialize()
        self._topo_cache: dict = {}
        self._eng = None
        self._pack()
        self.reset()
        if check:       # (not for engine/precompile.py's type probe: it would compile evaluate)
            self._check_equilibrium()

    # ------------------------------------------------------------------------------
    def _units(self, case: Case):
        """Generating units (in-service generators with a machine) and their devices."""
        gens = case.generators
        self.unit_gen = [i for i, g in enumerate(gens) if g.in_service and g.machine is not None]
        self.ng = ng = len(self.unit_gen)
        if ng == 0:
            raise InputError("the case has no generating unit with a machine model", case.file, "generators")
        self.unit_names = [gens[i].name for i in self.unit_gen]
        self.unit_bus = np.array([self.bidx[gens[i].bus] for i in self.unit_gen], dtype=np.int64)
        self.mbase = np.array([gens[i].mbase for i in self.unit_gen], float)
        self.kb = self.mbase / case.base_mva
        by_family: dict[str, list[tuple[int, int]]] = {}
        self.unit_devices: list[dict] = []
        for u, gi in enumerate(self.unit_gen):
            g = gens[gi]
            devs = {}
            for role in ROLE_ORDER:
                dev = getattr(g, role)
                if dev is None:
                    continue
                fam = registry.family(dev.model)
                if fam is None or fam.role != role:
                    raise InputError(f"{g.name}: no {role} model {dev.model!r} in pfscreen", dev.source or case.file,
                                     f"generators.{g.name}.{role}")
                devs[role] = fam
                by_family.setdefault(fam.name, []).append((u, gi))
            self.unit_devices.append(devs)
        self.families = {name: registry.family(name) for name in by_family}
        self._by_family = by_family

    def _layout(self):
        """z = [unit states (each unit contiguous, roles in ROLE_ORDER); (vr, vi) per bus]."""
        ng = self.ng
        ns = np.zeros(ng, np.int64)
        offsets: dict[tuple[int, str], int] = {}
        for u, devs in enumerate(self.unit_devices):
            for role in ROLE_ORDER:
                if role in devs:
                    offsets[(u, role)] = int(ns[u])
                    ns[u] += len(devs[role].states)
        self.u_ns = ns
        self.u_xs = np.concatenate([[0], np.cumsum(ns)[:-1]]).astype(np.int64)
        self.nx = int(ns.sum())
        self.N = self.nx + 2 * self.nb
        gens = self.case.generators
        self.instances: list[Instance] = []
        self.state_names: list[str] = [""] * self.nx
        for name, members in self._by_family.items():
            fam = self.families[name]
            units = np.array([u for u, _ in members], np.int64)
            xidx = np.empty((len(fam.states), len(units)), np.int64)
            for d, u in enumerate(units):
                o = self.u_xs[u] + offsets[(int(u), fam.role)]
                xidx[:, d] = o + np.arange(len(fam.states))
                for s, sname in enumerate(fam.states):
                    self.state_names[o + s] = f"{sname}[{self.unit_names[u]}]"
            records = [getattr(gens[gi], fam.role).params for _, gi in members]
            unit = {"omega_b": self.omega_b, "mbase": self.mbase[units], "sbase": self.case.base_mva,
                    "r_source": np.array([gens[gi].r_source for _, gi in members], float),
                    "x_source": np.array([gens[gi].x_source for _, gi in members], float)}
            p = np.ascontiguousarray(fam.param_array(records, unit))
            self.instances.append(Instance(fam, units, [gi for _, gi in members], p, xidx))
        # machines: the rotor angle of each unit (angle spread, outputs)
        self.ang_idx = np.empty(ng, np.int64)
        for inst in self.instances:
            if inst.family.role == "machine":
                s = inst.family.states.index(inst.family.angle_state)
                self.ang_idx[inst.units] = inst.xidx[s]

    def _network(self):
        """The fixed CSR pattern of Y (every branch, open or not, and the diagonal)."""
        nb, br = self.nb, self.br
        diag = np.arange(nb)
        rows = np.concatenate([br.f, br.f, br.t, br.t, diag])
        cols = np.concatenate([br.f, br.t, br.f, br.t, diag])
        pat = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(nb, nb)).tocsr()
        pat.sum_duplicates()
        pat.sort_indices()
        self.y_ptr = pat.indptr.astype(np.int64)
        self.y_idx = pat.indices.astype(np.int64)
        self.y_rows = np.repeat(np.arange(nb), np.diff(pat.indptr)).astype(np.int64)
        # position of every two-port entry and of each diagonal in the CSR data
        pos = {(int(i), int(j)): k for k, (i, j) in enumerate(zip(self.y_rows, self.y_idx))}
        self.pos_ff = np.array([pos[(i, i)] for i in br.f], np.int64)
        self.pos_ft = np.array([pos[(i, j)] for i, j in zip(br.f, br.t)], np.int64)
        self.pos_tf = np.array([pos[(j, i)] for i, j in zip(br.f, br.t)], np.int64)
        self.pos_tt = np.array([pos[(j, j)] for j in br.t], np.int64)
        self.pos_diag = np.array([pos[(i, i)] for i in range(nb)], np.int64)
        self.y_shunt = shunt_admittance(self.case)

    def _loads(self):
        """Each load's dynamic representation, from its ZIP parts and the load model at the
        power-flow voltage: per load an admittance y (into Y), a constant current
        (ip, iq at 1 pu) and a constant power (sp, sq), all in load convention."""
        case, lm = self.case, self.case.load_model
        V0 = np.abs(self.pf.V)
        n = len(case.loads)
        self.load_bus = np.array([self.bidx[ld.bus] for ld in case.loads], np.int64)
        yl = np.zeros(n, complex)
        il = np.zeros(n, complex)
        sl = np.zeros(n, complex)
        for k, ld in enumerate(case.loads):
            v = V0[self.load_bus[k]]
            P = {"p": ld.p, "i": ld.ip, "y": ld.yp}
            Q = {"p": ld.q, "i": ld.iq, "y": ld.yq}
            parts = {"p": complex(ld.p, ld.q), "i": complex(ld.ip, ld.iq), "y": complex(ld.yp, ld.yq)}
            if lm.convert_all:
                s = parts["p"] + parts["i"] * v + parts["y"] * v * v     # the load at v
                if lm.p == "z":
                    yl[k] = s / (v * v)
                elif lm.p == "i":
                    il[k] = s / v
                else:
                    sl[k] = s
                continue
            yl[k] += parts["y"]
            il[k] += parts["i"]
            for comp, model, val in (("P", lm.p, P["p"]), ("Q", lm.q, Q["p"])):
                c = val if comp == "P" else 1j * val
                if model == "z":
                    yl[k] += c / (v * v)
                elif model == "i":
                    il[k] += c / v
                else:
                    sl[k] += c
        self.load_y, self.load_i, self.load_s = yl, il, sl
        self.vlow = np.array([lm.v_low_p, lm.v_low_i], float)
        self.zc_pbus = np.unique(self.load_bus[np.abs(sl) > 0]).astype(np.int64)
        self.zc_ibus = np.unique(self.load_bus[np.abs(il) > 0]).astype(np.int64)

    def _monitors(self):
        """The paper's feedback: every monitored branch of every unit with a governor."""
        case, br = self.case, self.br
        bi = case.branch_index()
        gens = case.generators
        rows = []
        local: list[list[int]] = [[int(self.unit_bus[u])] for u in range(self.ng)]
        self.gain_names: list[str] = []
        for u, gi in enumerate(self.unit_gen):
            g = gens[gi]
            if not g.feedback:
                continue
            if "governor" not in self.unit_devices[u]:
                raise InputError(f"{g.name}: the line-flow feedback needs a governor model", case.file,
                                 f"generators.{g.name}.feedback")
            for m in g.feedback:
                k = bi[m.branch]
                at_from = case.branches[k].from_bus == m.bus
                a, b = (br.f[k], br.t[k]) if at_from else (br.t[k], br.f[k])
                yaa, yab = (br.Yff[k], br.Yft[k]) if at_from else (br.Ytt[k], br.Ytf[k])
                for bus in (a, b):
                    if bus not in local[u]:
                        local[u].append(int(bus))
                rows.append((u, k, int(a), int(b), yaa, yab, m.gain))
                self.gain_names.append(f"{g.name}/{m.branch}")
        nm = len(rows)
        self.m_unit = np.array([r[0] for r in rows], np.int64)
        self.m_branch = np.array([r[1] for r in rows], np.int64)
        self.m_a = np.array([r[2] for r in rows], np.int64)
        self.m_b = np.array([r[3] for r in rows], np.int64)
        self.m_yaa = np.array([r[4] for r in rows], complex)
        self.m_yab = np.array([r[5] for r in rows], complex)
        self.m_yaa0, self.m_yab0 = self.m_yaa.copy(), self.m_yab.copy()     # restored after a special topology
        self.m_at_from = np.array([r[2] == br.f[r[1]] for r in rows], bool)    # measured at the from end
        self.m_lam = np.array([r[6] for r in rows], float)
        V = self.pf.V
        ia = self.m_yaa * V[self.m_a] + self.m_yab * V[self.m_b]
        self.m_p0 = np.ascontiguousarray((V[self.m_a] * np.conj(ia)).real) if nm else np.zeros(0)
        self.u_nbl = np.array([len(lb) for lb in local], np.int64)
        self.u_lb = np.full((self.ng, int(self.u_nbl.max())), -1, np.int64)
        for u, lb in enumerate(local):
            self.u_lb[u, :len(lb)] = lb
        self.m_la = np.array([2 * local[u].index(int(a)) for u, a in zip(self.m_unit, self.m_a)], np.int64)
        self.m_lb = np.array([2 * local[u].index(int(b)) for u, b in zip(self.m_unit, self.m_b)], np.int64)

    def _pattern(self):
        """Symbolic factorization of the network matrix: Y's pattern and every unit's
        coupling of its terminal bus to its local buses."""
        ur, uc = [], []
        for u in range(self.ng):
            for q in range(self.u_nbl[u]):
                ur.append(int(self.unit_bus[u]))
                uc.append(int(self.u_lb[u, q]))
        rows = np.concatenate([self.y_rows, np.array(ur, np.int64)])
        cols = np.concatenate([self.y_idx, np.array(uc, np.int64)])
        self.sym = sym = analyze(self.nb, rows, cols)
        self.y_slot = sym.slots(self.y_rows, self.y_idx)
        self.u_slot = np.zeros(self.u_lb.shape, np.int64)
        for u in range(self.ng):
            for q in range(self.u_nbl[u]):
                self.u_slot[u, q] = sym.slot(int(self.unit_bus[u]), int(self.u_lb[u, q]))

    # ------------------------------------------------------------------------------
    def _initialize(self):
        """Initial states from the power flow: machines, then governors, stabilizers and
        exciters from the machines' outputs."""
        case, pf = self.case, self.pf
        ng = self.ng
        V = pf.V[self.unit_bus]
        S = np.array([pf.S_gen[gi] for gi in self.unit_gen], complex) / self.kb     # pu on MBASE
        I = np.conj(S / V)
        sig = np.zeros((N_SIGNALS, ng))
        sig[SIG["VTR"]], sig[SIG["VTI"]], sig[SIG["VT"]] = V.real, V.imag, np.abs(V)
        sig[SIG["ITR"]], sig[SIG["ITI"]] = I.real, I.imag
        sig[SIG["PE"]], sig[SIG["QE"]] = S.real, S.imag
        sig[SIG["OMEGA"]] = 1.0
        self.z0 = np.zeros(self.N)
        self.z0[self.nx::2] = pf.V.real
        self.z0[self.nx + 1::2] = pf.V.imag
        produced = {"EFD": np.zeros(ng, bool), "PM": np.zeros(ng, bool)}
        self.init_notes: list[dict] = []
        failures: list[tuple[int, str, object]] = []       # (generator, message, family)
        for role in ROLE_ORDER:
            for inst in (i for i in self.instances if i.family.role == role):
                fam, u = inst.family, inst.units
                local = {name: sig[k, u].copy() for name, k in SIG.items()}
                x0 = self._initialize_family(inst, local, failures)
                if x0 is None:
                    continue
                x0 = np.asarray(x0, float).reshape(len(fam.states), len(u))
                inst.x0 = x0
                inst.mode = np.zeros((fam.n_modes, len(u)))
                for s in range(len(fam.states)):
                    self.z0[inst.xidx[s]] = x0[s]
                if role == "machine":
                    for k in ("EFD", "PM", "OMEGA", "IFD"):
                        sig[SIG[k], u] = inst.extra[k]
                # the family's outputs at the initial point, for those initialized after it
                y = self._outputs(inst, x0, sig)
                for o, name in enumerate(fam.outputs):
                    if role == "machine" and name in ("ITR", "ITI"):
                        err = np.max(np.abs(y[o] - sig[SIG[name], u]))
                        if err > 1e-6:
                            raise InputError(f"{fam.name}: its initial state does not reproduce the power-flow "
                                             f"current (error {err:.2e} pu)", case.file, "generators")
                    if name in produced:
                        produced[name][u] = True
                    sig[SIG[name], u] = y[o]
        if failures:
            self._init_failed(failures)
        self.sig_init = sig
        # signals without a producer keep their initial values: EFD, PM (and VS = 0)
        self.sig0 = np.zeros((N_SIGNALS, ng))
        self.sig0[SIG["EFD"]] = sig[SIG["EFD"]]
        self.sig0[SIG["PM"]] = sig[SIG["PM"]]
        x_alg = np.zeros(self.nx, bool)
        for inst in self.instances:
            if inst.family.algebraic is not None:
                a = np.asarray(inst.family.algebraic(inst.p), bool)
                for s in range(a.shape[0]):
                    x_alg[inst.xidx[s]] = a[s]
        self.x_alg = x_alg

    def _initialize_family(self, inst, local, failures):
        """A family's initial states (extra outputs of a machine: the ``extra`` dict, kept
        on ``inst``); None when some devices cannot be initialized (recorded in
        ``failures``). With the case's ``init_limits = "extend"``, a limit violated at t = 0
        is widened to the value the operating point needs, and the change is recorded in
        ``init_notes``."""
        fam = inst.family
        gens = self.case.generators
        for _ in range(8):                        # a widened limit may expose the next one
            try:
                x0, extra = fam.initialize(inst.p, local)
                inst.extra = extra
                return x0
            except InitError as exc:
                fixes = [pr[2] if len(pr) > 2 and set(pr[2]) <= set(fam.param_names) else {} for pr in exc.problems]
                if self.case.init_limits != "extend" or not all(fixes):
                    for pr, fix in zip(exc.problems, fixes):
                        hint = (" (--init-limits extend would widen " + ", ".join(fix) + ")") if fix else ""
                        failures.append((inst.gens[pr[0]], pr[1] + hint, fam))
                    return None
                for pr, fix in zip(exc.problems, fixes):
                    d = pr[0]
                    g = gens[inst.gens[d]]
                    for name, val in fix.items():
                        row = fam.row(name)
                        # beyond the needed value by a margin, so the unit does not start exactly on
                        # a limit (where every small disturbance would switch it)
                        old = inst.p[row, d]
                        val = val + INIT_MARGIN * abs(val) if val > old else val - INIT_MARGIN * abs(val)
                        self.init_notes.append({"generator": g.name, "model": fam.name, "param": name,
                                                "old": float(inst.p[row, d]), "new": float(val),
                                                "source": getattr(g, fam.role).source, "reason": pr[1]})
                        inst.p[row, d] = val
        failures.append((inst.gens[0], "the limits could not be widened to an equilibrium", fam))
        return None

    def _init_failed(self, failures):
        gens = self.case.generators
        lines = []
        for gi, msg, fam in failures[:20]:
            g = gens[gi]
            lines.append(f"  {g.name} ({fam.name}, {getattr(g, fam.role).source or self.case.file}): {msg}")
        more = f"\n  ... and {len(failures) - 20} more" if len(failures) > 20 else ""
        gi, _, fam = failures[0]
        raise InputError(f"{len(failures)} device(s) cannot start at an equilibrium at this operating point "
                         f"(a limit violated at t = 0):\n" + "\n".join(lines) + more,
                         getattr(gens[gi], fam.role).source or self.case.file, f"generators[{gi}].{fam.role}")

    def _outputs(self, inst, x, sig) -> np.ndarray:
        fam = inst.family
        n = len(inst.units)
        u = np.ascontiguousarray(np.array([sig[SIG[s], inst.units] for s in fam.inputs]).reshape(len(fam.inputs), n))
        ns, ny, nu = len(fam.states), len(fam.outputs), len(fam.inputs)
        y = np.zeros((ny, n))
        z3 = lambda a, b: np.zeros((n, a, b))
        _kernel(fam)(Y | F | UPDATE, inst.p, np.ascontiguousarray(x), u, np.zeros((ns, n)), y,
                     np.zeros((fam.n_zc, n)), inst.mode, z3(ns, ns), z3(ns, nu), z3(ny, ns), z3(ny, nu))
        return y

    # ------------------------------------------------------------------------------
    def reset(self):
        """Restore the initial topology and discrete modes, and forget the unit blocks'
        sparsity patterns (each run orders them from its own Jacobians: engine/unitlu.py)."""
        self.topo = self.initial_topology()
        for inst in self.instances:
            inst.mode[:] = 0.0
        self.EL[13][:] = 0
        self.EL[10][:] = 0
        self.apply_topology()

    def initial_topology(self) -> Topology:
        n_load = len(self.case.loads)
        return Topology(self.br.in_service.copy(), {}, np.ones(self.ng, bool),
                        np.array([ld.in_service for ld in self.case.loads], bool), np.ones(n_load),
                        np.zeros(self.ng), np.zeros(self.ng), np.repeat(self.br.in_service[:, None], 2, axis=1), {})

    def _pack(self):
        from pfscreen.engine.kernels import (M_N, M_NM, M_NP, M_NS, M_NU, M_NY, M_NZ, N_META, O_FO, O_IN, O_JU, O_JX,
                                             O_MODE, O_OUT, O_P, O_U, O_UNIT, O_X, O_XIDX, O_YO, O_YU, O_YX, O_ZC,
                                             PEQE, jacobian_masks)
        ng = self.ng
        kernels = []
        # every family's arrays live in three flat buffers (views given to the kernels), so
        # the compiled loop reaches them by offset instead of through typed lists
        meta = np.zeros((len(self.instances), N_META), np.int64)
        fsz = jsz = isz = 0
        for k, inst in enumerate(self.instances):
            fam = inst.family
            n = len(inst.units)
            ns, nu, ny = len(fam.states), len(fam.inputs), len(fam.outputs)
            m = meta[k]
            m[M_N], m[M_NS], m[M_NU], m[M_NY], m[M_NZ], m[M_NM], m[M_NP] = (n, ns, nu, ny, fam.n_zc, fam.n_modes,
                                                                         inst.p.shape[0])
            for col, rows in ((O_P, m[M_NP]), (O_X, ns), (O_U, nu), (O_FO, ns), (O_YO, ny), (O_ZC, fam.n_zc),
                              (O_MODE, fam.n_modes)):
                m[col] = fsz
                fsz += rows * n
            for col, size in ((O_JX, ns * ns), (O_JU, ns * nu), (O_YX, ny * ns), (O_YU, ny * nu)):
                m[col] = jsz
                jsz += size * n
            for col, size in ((O_XIDX, ns * n), (O_UNIT, n), (O_IN, nu), (O_OUT, ny)):
                m[col] = isz
                isz += size
            kernels.append(_kernel(fam))
        kern = _kernel_list(kernels)
        fb, jb, ib = np.zeros(fsz), np.zeros(jsz), np.zeros(isz, np.int64)
        zc_off = [0]
        for k, inst in enumerate(self.instances):
            fam, m = inst.family, meta[k]
            n = len(inst.units)
            fb[m[O_P]:m[O_P] + inst.p.size] = inst.p.ravel()
            inst.p = fb[m[O_P]:m[O_P] + inst.p.size].reshape(inst.p.shape)          # a view: set_gains etc.
            inst.mode = fb[m[O_MODE]:m[O_MODE] + fam.n_modes * n].reshape(fam.n_modes, n)
            ib[m[O_XIDX]:m[O_XIDX] + inst.xidx.size] = inst.xidx.ravel()
            ib[m[O_UNIT]:m[O_UNIT] + n] = inst.units
            ib[m[O_IN]:m[O_IN] + m[M_NU]] = [SIG[s] for s in fam.inputs]
            ib[m[O_OUT]:m[O_OUT] + m[M_NY]] = [SIG[s] for s in fam.outputs]
            zc_off.append(zc_off[-1] + fam.n_zc * n)
        calls = []
        idx = {id(inst): k for k, inst in enumerate(self.instances)}
        by_role = lambda r: [idx[id(i)] for i in self.instances if i.family.role == r]
        for k in by_role("machine"):
            calls.append((k, Y))
        calls.append((PEQE, 0))
        for role in ("governor", "stabilizer", "exciter"):
            calls += [(k, Y | F) for k in by_role(role)]
        calls += [(k, F) for k in by_role("machine")]
        self.calls = np.array(calls, np.int64)
        self.zc_n = zc_off[-1] + len(self.zc_pbus) + len(self.zc_ibus)
        names = []
        for inst in self.instances:
            fam = inst.family
            names += [f"{fam.name}[{self.unit_names[u]}].zc{q}" for q in range(fam.n_zc) for u in inst.units]
        names += [f"load V < v_low_p at bus {self.case.buses[b].key}" for b in self.zc_pbus]
        names += [f"load V < v_low_i at bus {self.case.buses[b].key}" for b in self.zc_ibus]
        self.zc_names = names
        kink = np.zeros(self.zc_n, np.bool_)
        held = np.zeros(self.zc_n, np.bool_)
        for inst, o in zip(self.instances, zc_off):
            n = len(inst.units)
            for q in inst.family.kinks:
                kink[o + q * n:o + (q + 1) * n] = True
            for q in inst.family.nonwindup:
                held[o + q * n:o + (q + 1) * n] = True
        self.zc_kink, self.zc_nonwindup = kink, held
        # located under (locate_kinks, locate_limits)
        self._inv_tol: dict = {}
        self._zc_loc = {(k, lim): ~((kink & (not k)) | (held & (not lim))) for k in (True, False)
                        for lim in (True, False)}
        self.FAM = (kern, meta, fb, jb, ib, self.calls, np.array(zc_off, np.int64))
        L = int(max(self.u_ns + 2 * self.u_nbl))
        nsm = int(self.u_ns.max())
        self.sig = np.zeros((N_SIGNALS, ng))
        self.gsig = np.zeros((N_SIGNALS, ng, L))
        self.jloc = np.zeros((ng, nsm, L))
        self.u_alive = np.ones(ng)
        self.sig0_run = self.sig0.copy()
        self.UN = (self.unit_bus, self.kb.astype(float), self.u_xs, self.u_ns, self.u_nbl, self.u_lb, self.u_alive,
                   self.sig, self.sig0_run, self.gsig, self.jloc, self.x_alg) + jacobian_masks(self.gsig, self.jloc)
        self.y_val = np.zeros(len(self.y_idx), complex)
        nb = self.nb
        self.dead = np.zeros(nb)
        self.ld_ip, self.ld_iq, self.ld_sp, self.ld_sq = (np.zeros(nb) for _ in range(4))
        self.NET = (self.y_ptr, self.y_idx, self.y_val, self.dead, self.ld_ip, self.ld_iq, self.ld_sp, self.ld_sq,
                    self.vlow, self.zc_pbus, self.zc_ibus)
        self.m_on = np.ones(len(self.m_unit))
        self.MON = (self.m_unit, self.m_a, self.m_b, self.m_yaa, self.m_yab, self.m_lam, self.m_p0, self.m_on,
                    self.m_la, self.m_lb)
        s = self.sym
        self.lu = np.zeros((s.nslot, 2, 2))
        self.dinv = np.zeros((nb, 2, 2))
        self.LU = (self.lu, self.dinv, s.order, s.diag, s.nb_ptr, s.nb_bus, s.nb_low, s.nb_up, s.tr_ptr, s.tr,
                   self.y_slot, self.u_slot)
        m = max(nsm, 1)
        # per-unit elimination (kernels.build_and_factor, engine/unitlu.py): the LU of each
        # unit's block (dense inverse), B, C, scratch, the unit patterns (ordering, filled
        # pattern), the compact sparse factors, their scratch and their entry list
        self.EL = (np.zeros((ng, m, m)), np.zeros((ng, m, 2 * int(self.u_nbl.max()))), np.zeros((ng, 2, m)),
                   np.zeros((m, m)), np.zeros(m), np.zeros((m, m)), np.zeros(m, np.int64),
                   np.zeros((ng, m), np.int64), np.zeros((ng, m), np.int64), np.zeros((ng, m, m), np.uint8),
                   np.zeros((ng, m, m), np.uint8), np.zeros((ng, m * m), np.int64), np.zeros((ng, m), np.int64),
                   np.zeros(ng, np.int64), np.zeros(ng, np.int64),
                   np.zeros((ng, m * m)), np.zeros((ng, m * m)), np.zeros((ng, m)), np.zeros((m, m)),
                   np.zeros((ng, m * m, 2), np.int32), np.zeros(ng, np.int64))

    @property
    def ENG(self) -> tuple:
        """The engine's kernels as first-class functions, for the integrator
        (``kernels.engine_table``; looked up once: typing the argument tuples costs ~2 ms)."""
        if self._eng is None:
            from pfscreen.engine.kernels import engine_table
            self._eng = engine_table(self.z0, self.FAM, self.UN, self.NET, self.MON, self.LU, self.EL)
        return self._eng

    def mode_index(self) -> np.ndarray:
        """Positions of every family's discrete modes in the flat family buffer FAM[2]."""
        from pfscreen.engine.kernels import M_N, M_NM, O_MODE
        idx = [np.arange(m[O_MODE], m[O_MODE] + m[M_NM] * m[M_N]) for m in self.FAM[1]]
        return np.concatenate(idx + [np.zeros(0, np.int64)]).astype(np.int64)

    def zc_locate(self, opts) -> np.ndarray:
        """The switching functions the integrator locates under ``opts`` (Options)."""
        return self._zc_loc[(bool(opts.locate_kinks), bool(opts.locate_limits))]

    def newton_inv_tol(self, opts) -> np.ndarray:
        """1 / Newton's tolerance on each unknown's update under ``opts`` (Options): tol
        for the bus voltages (pu) and the machines' states, CONTROL_TOL × tol for the
        states of exciters, governors and stabilizers (``integrator.CONTROL_TOL``)."""
        key = float(opts.tol)
        if key not in self._inv_tol:
            tol = np.full(self.N, key)
            for inst in self.instances:
                if inst.family.role != "machine":
                    tol[inst.xidx.ravel()] = CONTROL_TOL * key
            self._inv_tol[key] = 1.0 / tol
        return self._inv_tol[key]

    def zc_watch(self, opts) -> np.ndarray:
        """The switching functions ``opts`` steps over (kinks, non-windup limits;
        indices): their crossings keep a growing step at h (``integrator.advance``)."""
        return np.flatnonzero(~self.zc_locate(opts)).astype(np.int64)

    # ------------------------------------------------------------------------------
    def states(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(units, positions in z) of the state ``name`` for every unit whose devices have it."""
        us, pos = [], []
        for inst in self.instances:
            if name in inst.family.states:
                us.append(inst.units)
                pos.append(inst.xidx[inst.family.states.index(name)])
        if not us:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        u, p = np.concatenate(us), np.concatenate(pos)
        o = np.argsort(u, kind="stable")
        return u[o], p[o]

    def params(self, role: str, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(units, values) of parameter (or derived quantity) ``name`` of the ``role``
        devices that have it."""
        us, vals = [], []
        for inst in self.instances:
            fam = inst.family
            if fam.role == role and name in fam.param_names + fam.unit_params + fam.derived:
                us.append(inst.units)
                vals.append(inst.p[fam.row(name)])
        if not us:
            return np.zeros(0, np.int64), np.zeros(0)
        u, v = np.concatenate(us), np.concatenate(vals)
        o = np.argsort(u, kind="stable")
        return u[o], v[o]

    def set_gains(self, lam) -> None:
        lam = np.asarray(lam, float)
        if lam.shape != self.m_lam.shape:
            raise ValueError(f"expected {len(self.m_lam)} gains, got {lam.shape}")
        self.m_lam[:] = lam

    def apply_topology(self) -> dict:
        """Push the current topology into the compiled-side arrays. Returns the island
        summary."""
        ta = self.topology_arrays(self.topo)
        self.y_val[:] = ta.y_val
        self.dead[:] = ta.dead
        self.ld_ip[:], self.ld_iq[:], self.ld_sp[:], self.ld_sq[:] = ta.loads
        self.m_on[:] = ta.m_on
        self.m_yaa[:], self.m_yab[:] = ta.m_yaa, ta.m_yab
        self.branch_override = ta.override
        self.u_alive[:] = ta.u_alive
        self.sig0_run[:] = ta.sig0
        self.unit_island, self.n_island = ta.unit_island, ta.n_island
        return ta.summary

    def topology_arrays(self, t: Topology) -> "TopologyArrays":
        """What the compiled side needs of topology ``t``: Y values, de-energized buses,
        per-bus constant-current/power loads, monitored-branch status, unit status,
        reference offsets, islands. Islands and the branch part of Y are cached by branch
        and unit status (faults and load changes only touch the diagonal)."""
        br = self.br
        on = t.branch_on
        # branches closed at one end only, and faulted along their length, are added one
        # by one (_special_branches); their two-ports also serve the monitored branches
        special = sorted(set(np.flatnonzero(t.end_closed.any(axis=1) & ~on).tolist()) | set(t.line_fault))
        key = (on.tobytes() + t.unit_alive.tobytes() + t.end_closed.tobytes()
               + repr(sorted(t.line_fault.items())).encode())
        cached = self._topo_cache.get(key)
        if cached is None:
            y = np.zeros(len(self.y_idx), complex)
            plain = on.copy()
            plain[special] = False
            np.add.at(y, self.pos_ff[plain], br.Yff[plain])
            np.add.at(y, self.pos_ft[plain], br.Yft[plain])
            np.add.at(y, self.pos_tf[plain], br.Ytf[plain])
            np.add.at(y, self.pos_tt[plain], br.Ytt[plain])
            d_special = np.zeros(self.nb, complex)
            override = self._special_branches(t, special, y, d_special)
            # islands: buses connected by closed branches; one without a live unit is dead
            nb = self.nb
            g = sp.coo_matrix((np.ones(int(on.sum())), (br.f[on], br.t[on])), shape=(nb, nb))
            n_comp, comp = connected_components(g, directed=False)
            live = np.zeros(n_comp, bool)
            live[comp[self.unit_bus[t.unit_alive]]] = True
            dead = (~live[comp]).astype(float)
            # island numbers of the live units (for the angle-spread test), 0..n_live-1
            renum = -np.ones(n_comp, np.int64)
            renum[live] = np.arange(int(live.sum()))
            island = np.where(t.unit_alive, renum[comp[self.unit_bus]], -1).astype(np.int64)
            summary = {"islands": int(n_comp), "energized_islands": int(live.sum()),
                       "dead_buses": [self.case.buses[i].key for i in np.flatnonzero(dead)]}
            cached = (y, d_special, override, dead, island, int(live.sum()), summary)
            if len(self._topo_cache) < 256:
                self._topo_cache[key] = cached
        y_br, d_special, override, dead, island, n_island, summary = cached
        y = y_br.copy()
        diag = self.y_shunt + d_special
        w = t.load_on * t.load_scale
        np.add.at(diag, self.load_bus, np.conj(self.load_y) * w)    # drawn I = conj(y) V
        for b, yf in t.fault_y.items():
            diag[b] += yf
        y[self.pos_diag] += diag
        loads = np.zeros((4, self.nb))
        for row, src in enumerate((self.load_i.real, self.load_i.imag, self.load_s.real, self.load_s.imag)):
            np.add.at(loads[row], self.load_bus, src * w)
        m_on = on[self.m_branch].astype(float) if len(self.m_branch) else np.zeros(0)
        m_yaa, m_yab = self.m_yaa0.copy(), self.m_yab0.copy()
        for m in np.flatnonzero(np.isin(self.m_branch, special)):
            yff, yft, ytf, ytt, cf, ct = override[int(self.m_branch[m])]
            mine, other = (cf, ct) if self.m_at_from[m] else (ct, cf)
            m_on[m] = float(mine)
            if mine and other:
                m_yaa[m], m_yab[m] = (yff, yft) if self.m_at_from[m] else (ytt, ytf)
            elif mine:       # measured at the closed end of a branch open at the other
                m_yaa[m] = one_end_shunt(yff, yft, ytf, ytt, 0 if self.m_at_from[m] else 1)
                m_yab[m] = 0.0
        sig0 = self.sig0.copy()
        sig0[SIG["DVREF"]] = t.dvref
        sig0[SIG["DPREF"]] = t.dpref
        return TopologyArrays(y, dead, loads, m_on, m_yaa, m_yab, t.unit_alive.astype(float), sig0, island,
                              n_island, dict(summary), dict(override))

    def _special_branches(self, t: Topology, special, y, diag) -> dict:
        """Add the branches closed at one end only or faulted along their length to Y
        (``y`` the CSR values, ``diag`` the diagonal being built); returns, per such
        branch, its effective two-port and end status (yff, yft, ytf, ytt, from closed,
        to closed), for the branch flows and the monitored branches."""
        out = {}
        br = self.br
        for k in special:
            if k in t.line_fault:
                at, yf = t.line_fault[k]
                yff, yft, ytf, ytt = faulted_two_port(self.case.branches[k], at, yf)
            else:
                yff, yft, ytf, ytt = br.Yff[k], br.Yft[k], br.Ytf[k], br.Ytt[k]
            cf, ct = bool(t.end_closed[k, 0]), bool(t.end_closed[k, 1])
            if cf and ct:
                y[self.pos_ff[k]] += yff
                y[self.pos_ft[k]] += yft
                y[self.pos_tf[k]] += ytf
                y[self.pos_tt[k]] += ytt
            elif cf:
                diag[br.f[k]] += one_end_shunt(yff, yft, ytf, ytt, 0)
            elif ct:
                diag[br.t[k]] += one_end_shunt(yff, yft, ytf, ytt, 1)
            out[k] = (complex(yff), complex(yft), complex(ytf), complex(ytt), cf, ct)
        return out

    # ------------------------------------------------------------------------------
    def residual(self, z, flags=0) -> np.ndarray:
        """F(z) (for tests and diagnostics)."""
        from pfscreen.engine.kernels import evaluate
        F_ = np.zeros(self.N)
        zc = np.zeros(self.zc_n)
        evaluate(z, F_, flags, self.FAM, self.UN, self.NET, self.MON, zc)
        return F_

    def _check_equilibrium(self):
        from pfscreen.models.base import UPDATE as U
        z = self.z0.copy()
        F_ = self.residual(z, U)
        fx = np.abs(F_[:self.nx])
        fx[self.x_alg] = 0.0
        worst = int(np.argmax(fx)) if self.nx else 0
        if self.nx and fx[worst] > 1e-6:
            raise InputError(f"the initial point is not an equilibrium: d({self.state_names[worst]})/dt = "
                             f"{F_[worst]:.3g}", self.case.file, "generators")
        self.z0 = z      # the update may have clipped a state sitting exactly at its limit
        self.init_residual = float(max(fx.max(initial=0.0), np.abs(F_[self.nx:]).max(initial=0.0)))
