"""Helpers of the system-level validation suite (``tests/validation``).

- where the shared (GPL) cases and ANDES references are: ``$PFSCREEN_SHARED``, else a
  ``shared/`` beside a parent of the checkout, else ``/work/shared``; tests that need them
  skip with the reason when absent. PSS/E's own references (BSD-3) are in
  ``tests/data/psse_reference`` (copied with their licence).
- reading a PSS/E reference CSV and comparing a run with it channel by channel, on the
  CSV's own time grid (PSS/E writes times in single precision, steps of 0.005 s summed in
  float32: t rounded to 1 ms is the step grid; the event instant is written twice, pre-
  and post-event, except in the EXST1 file);
- ``psse_integrate``: the engine's models and network solution stepped the way PSS/E's
  own runs are reproduced (see its doc), to separate model errors from integration ones;
- the ACTIVSg2000 init policy of these tests (controllers that cannot hold the dispatch
  at t = 0 are dropped, listed).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from pfscreen.case.model import LoadModel
from pfscreen.engine import events as ev
from pfscreen.engine.events import Event
from pfscreen.engine.integrator import Options, jump, no_modes
from pfscreen.engine.kernels import evaluate
from pfscreen.engine.simulation import REC_SIGNALS, Trajectory, integrate
from pfscreen.engine.system import System
from pfscreen.errors import InputError
from pfscreen.io.psse import read_psse
from pfscreen.models.base import SIG, UPDATE
from tests.shared_data import SHARED

REPO = Path(__file__).resolve().parents[2]
PSSE_REF = REPO / "tests" / "data" / "psse_reference"


def shared(rel: str) -> Path:
    """A file under the shared folder, or skip saying what is missing."""
    if SHARED is None:
        pytest.skip("the shared cases (GPL, not in the repository) are not found: set PFSCREEN_SHARED to the "
                    "folder holding cases/psse and reference/andes")
    p = SHARED / rel
    if not p.exists():
        pytest.skip(f"{p} is not present")
    return p


# ------------------------------------------------------------------ reading and running

def read(raw, dyr, loads="z", **kw):
    case, _ = read_psse(raw, dyr, **kw)
    return case.with_load_model(LoadModel.parse(loads))


def zsorce_from_xdpp(case):
    """The case with every subtransient machine's ZSORCE X set to its X''d (PSS/E requires
    them equal; ANDES uses X''d and ignores ZSORCE)."""
    gens = []
    for g in case.generators:
        if g.machine is not None and "Xd_pp" in g.machine.params:
            g = dataclasses.replace(g, x_source=float(g.machine.params["Xd_pp"]))
        gens.append(g)
    return dataclasses.replace(case, generators=tuple(gens))


def with_params(case, gen, role, **changes):
    """The case with parameters of one generator's device replaced."""
    gens = []
    for g in case.generators:
        if g.name == gen:
            dev = getattr(g, role)
            g = dataclasses.replace(g, **{role: dataclasses.replace(dev, params={**dev.params, **changes})})
        gens.append(g)
    return dataclasses.replace(case, generators=tuple(gens))


def unit(system, name):
    return system.unit_names.index(name)


def interp_pieces(t, y, tq, post, t_event):
    """Samples (t, y) of a run (an event instant recorded twice) at query times tq:
    queries flagged ``post`` from the post-event piece, the others from the pre-event one."""
    t = np.asarray(t)
    y = np.asarray(y)
    if t_event is None:
        return np.interp(tq, t, y)
    k = int(np.flatnonzero((t[1:] == t[:-1]) & (np.abs(t[1:] - t_event) < 1e-9))[0])
    pre = np.interp(tq, t[:k + 1], y[:k + 1])
    pst = np.interp(tq, t[k + 1:], y[k + 1:])
    return np.where(post, pst, pre)


# ------------------------------------------------------------------ PSS/E references

@dataclasses.dataclass
class PsseRef:
    key: str
    folder: str
    raw: str
    dyr: str
    csv: str
    branch: str            # the branch tripped at 1.0 s
    loads: str
    channels: tuple        # per CSV column after t: (kind, element[, end])


PSSE_REFS = {
    "omib": PsseRef("omib", "Test01", "OMIB.raw", "OMIB.dyr", "Test01_delta.csv", "101-102_1", "z",
                    (("ANGL", "102_1"),)),
    "genrou": PsseRef("genrou", "GENROU", "ThreeBusMulti.raw", "ThreeBus_GENROU.dyr", "TEST_GENROU.csv",
                      "101-102_1", "z", (("ANGL", "102_1"),)),
    "gensal": PsseRef("gensal", "GENSAL", "ThreeBusMulti.raw", "ThreeBus_GENSAL.dyr", "TEST_GENSAL.csv",
                      "101-102_1", "z", (("ANGL", "102_1"),)),
    "sexs": PsseRef("sexs", "SEXS", "ThreeBusMulti.raw", "ThreeBus_SEXS.dyr", "SEXS_RESULTS.csv", "101-102_1", "z",
                    (("VOLT", "102"), ("P", "101-103_1", 0), ("Q", "101-103_1", 0), ("P", "101-103_1", 1),
                     ("Q", "101-103_1", 1), ("EFD", "102_1"), ("PMECH", "102_1"))),
    "tgov1": PsseRef("tgov1", "TGOV1", "ThreeBusMulti.raw", "ThreeBus_TGOV1.dyr", "TEST_TGOV1.csv", "101-102_1",
                     "z", (("ANGL", "102_1"), ("EFD", "102_1"))),
    "esac1a": PsseRef("esac1a", "AC1A", "ThreeBusMulti.raw", "ThreeBus_ESAC1A.dyr", "TEST_ESAC1A.csv",
                      "101-102_1", "z", (("ANGL", "102_1"), ("VOLT", "102"))),
    "ieeest": PsseRef("ieeest", "IEEEST", "ThreeBusMulti.raw", "ThreeBus_IEEEST.dyr",
                      "IEEEST_SEXS_RESULTS_NOFILT.csv", "101-102_1", "z", (("EFD", "102_1"), ("VOLT", "102"))),
    "load_i": PsseRef("load_i", "LOAD", "ThreeBusMulti.raw", "ThreeBus_GENROU.dyr", "constantcurrent.csv",
                      "101-102_1", "i", (("VOLT", "102"), ("BUSANGL", "102"), ("VOLT", "103"), ("BUSANGL", "103"))),
    "exst1": PsseRef("exst1", "EXST1", "TVC_System_32.raw", "TVC_System.dyr", "results_PSSe.csv", "1-4_1", "z",
                     (("VOLT", "1"), ("VOLT", "2"), ("VOLT", "3"), ("VOLT", "4"), ("SPD", "2_1"), ("EFD", "2_1"))),
}
T_EVENT = 1.0


def psse_case(ref: PsseRef):
    d = PSSE_REF / "cases" / ref.folder
    return read(d / ref.raw, d / ref.dyr, ref.loads)


def psse_csv(ref: PsseRef):
    """(t on the step grid, post-event flags, columns) of a reference CSV. PSS/E's float32
    times are rounded to 1 ms (the 0.005-s step grid); of a repeated event instant the
    first row is pre-event, the second post-event; without a repeated row (EXST1) the
    row at the event is the pre-event one."""
    d = np.loadtxt(PSSE_REF / "cases" / ref.folder / ref.csv, delimiter=",")
    t = np.round(d[:, 0], 3)
    rep = np.flatnonzero(d[1:, 0] == d[:-1, 0])
    post = np.zeros(len(t), bool)
    if len(rep):
        post[rep[0] + 1:] = True
    else:
        post[t > T_EVENT + 1e-6] = True
    return t, post, d[:, 1:]


def channel(system, tr, ch):
    """A run's value of a PSS/E channel, in the CSV's units: ANGL deg (network frame),
    SPD ω - 1, EFD pu field base, PMECH pu MBASE, VOLT pu, BUSANGL deg, P/Q MW/Mvar
    entering the branch at its from (0) or to (1) end."""
    kind, name = ch[0], ch[1]
    case = system.case
    if kind in ("ANGL", "SPD", "EFD", "PMECH"):
        u = unit(system, name)
        if kind == "ANGL":
            return np.degrees(tr.delta[:, u])
        if kind == "SPD":
            return tr.signals["OMEGA"][:, u] - 1.0
        return tr.signals["PM" if kind == "PMECH" else "EFD"][:, u]
    if kind in ("VOLT", "BUSANGL"):
        b = system.bidx[case.bus_by_key()[name]]
        return np.abs(tr.V[:, b]) if kind == "VOLT" else np.degrees(np.angle(tr.V[:, b]))
    k = case.branch_index()[name]
    sf, st = system.br.flows(tr.V, tr.branch_on)
    s = (sf if ch[2] == 0 else st)[:, k] * case.base_mva
    return s.real if kind == "P" else s.imag


def psse_errors(ref: PsseRef, method="engine", h=0.005, t_end=20.0):
    """{channel: (max |ours - PSS/E| over the CSV rows, time of it)} for one run:
    ``engine`` the engine's trapezoid at step h, ``psse`` ``psse_integrate``."""
    system = System(psse_case(ref))
    evs = [Event(T_EVENT, "open", ref.branch)]
    tr = (integrate(system, evs, t_end, Options(h=h)) if method == "engine"
          else psse_integrate(system, evs, t_end, h))
    tq, post, cols = psse_csv(ref)
    m = tq <= t_end + 1e-9
    out = {}
    for j, ch in enumerate(ref.channels):
        got = interp_pieces(tr.t, channel(system, tr, ch), tq[m], post[m], T_EVENT)
        err = np.abs(got - cols[m, j])
        i = int(np.argmax(err))
        out[ch] = (float(err[i]), float(tq[m][i]))
    return out


# ------------------------------------------------------------------ PSS/E's integration

def psse_integrate(system, events, t_end, h=0.005, exact_transducers=True):
    """The engine's models and network solved the way PSS/E's exported runs turn out to be
    integrated (found by fitting these references, not taken from PSS/E's manual): an
    explicit two-step Adams-Bashforth step on the differential states,

        x(t+h) = x(t) + h (3/2 f(t) - 1/2 f(t-h)),

    the network (and algebraic states) solved after every step, and at an event instant
    f(t) taken as the mean of the derivatives just before and just after the event (the
    two rows PSS/E writes there), the history f(t-h) kept. Its phase error for an
    oscillation of ω h is +5/12 (ω h)³ per step (Heun's, the "modified Euler", is +1/6):
    that is what PSS/E's OMIB swing shows at DELT = 0.005 s. The exciters' voltage
    transducers (a state ``vm`` or ``VC`` with its TR > 0) are advanced by their exact
    step instead, x(t+h) = u + (x(t) - u) e^{-h/TR} with the input u = VT(t) held: with
    TR = 0.01 s = 2 DELT that is what PSS/E's EXST1 and ESAC1A runs show (their voltage and
    angle residuals fall 3.4x and 2.2x; AB2 on a lag of h/T = 0.5 is far from exact).
    Same trajectory record as ``integrate`` (event instant twice)."""
    system.reset()
    z = system.z0.copy()
    nx = system.nx
    F = np.empty(system.N)
    zc = np.empty(system.zc_n)
    stats = np.zeros(4, np.int64)
    diff = ~system.x_alg
    groups = ev.group(events)
    ts, Z, S, B = [], [], [], []

    def deriv():
        evaluate(z, F, UPDATE, system.FAM, system.UN, system.NET, system.MON, zc)
        return F[:nx].copy()

    def record(t):
        deriv()
        ts.append(t)
        Z.append(z.copy())
        S.append(system.sig.copy())
        B.append(system.topo.branch_on.copy())

    def network():
        if not jump(z, system.FAM, system.UN, system.NET, system.MON, system.LU, system.EL,
                    system.newton_inv_tol(Options(tol=1e-10)), 20, stats, system.zc_n, no_modes(), 0, system.ENG):
            raise RuntimeError("network solution failed")

    lags = [(int(col), float(inst.p[inst.family.row("TR"), d]))
            for inst in system.instances for name in ("vm", "VC")
            if name in inst.family.states and "TR" in inst.family.param_names
            for d, col in enumerate(inst.xidx[inst.family.states.index(name)])
            if inst.p[inst.family.row("TR"), d] > 0 and exact_transducers]
    record(0.0)
    f_prev = deriv()
    gi = 0
    for n in range(int(round(t_end / h))):
        t = n * h
        f_pre = None
        while gi < len(groups) and groups[gi][0] <= t + 1e-9:
            f_pre = deriv()
            ev.apply(system, groups[gi][1])
            system.apply_topology()
            network()
            record(t)
            gi += 1
        f = deriv()
        held = [(c, tr_, z[c] + tr_ * f[c], z[c]) for c, tr_ in lags]     # (state, TR, input VT, value)
        if f_pre is not None:
            f = 0.5 * (f + f_pre)
        z[:nx][diff] += h * (1.5 * f - 0.5 * f_prev)[diff]
        for c, tr_, u, x0 in held:
            z[c] = u + (x0 - u) * np.exp(-h / tr_)
        f_prev = f
        network()
        record((n + 1) * h)
    Z = np.array(Z)
    S = np.array(S)
    V = Z[:, nx::2] + 1j * Z[:, nx + 1::2]
    return Trajectory(np.array(ts), Z[:, system.ang_idx], V, {k: S[:, SIG[k], :] for k in REC_SIGNALS},
                      np.ones((len(ts), system.ng), bool), "ok", branch_on=np.array(B), x=Z[:, :nx])


# ------------------------------------------------------------------ init policy

# ------------------------------------------------------------------ limits

def signals_at(system, tr):
    """Every unit signal (SIGNALS rows × unit) at every recorded point of a run made with
    ``states=True``, re-evaluated from the recorded states and bus voltages."""
    nx = system.nx
    F = np.empty(system.N)
    zc = np.empty(system.zc_n)
    out = np.empty((len(tr.t), system.sig.shape[0], system.ng))
    z = system.z0.copy()
    for i in range(len(tr.t)):
        z[:nx] = tr.x[i]
        z[nx::2] = tr.V[i].real
        z[nx + 1::2] = tr.V[i].imag
        evaluate(z, F, 0, system.FAM, system.UN, system.NET, system.MON, zc)
        out[i] = system.sig
    return out


# family: [(what, name, low parameter or value, high parameter or value, scaled by VT)]
# what: "state" (a state held within [lo, hi]: non-windup), "signal" (a unit signal
# clipped to [lo, hi]), "rate" (a state's rate clipped to [lo, hi])
LIMITS = {
    "TGOV1": [("state", "valve", "VMIN", "VMAX", False)],
    "GAST": [("state", "valve", "VMIN", "VMAX", False)],
    "HYGOV": [("state", "gate", "GMIN", "GMAX", False)],
    "IEEEG1": [("state", "valve", "PMIN", "PMAX", False), ("rate", "valve", "Uc", "Uo", False)],
    "GGOV1": [("state", "valve", "vmin", "vmax", False)],
    "SEXS": [("state", "efd", "EMIN", "EMAX", False)],
    "SCRX": [("state", "xe", "EMIN", "EMAX", False)],
    "IEEET1": [("state", "vr", "VRMIN", "VRMAX", False)],
    "ESDC1A": [("state", "vr", "VRMIN", "VRMAX", False), ("state", "efd", 0.0, None, False)],
    "ESDC2A": [("state", "vr", "VRMIN", "VRMAX", True), ("state", "efd", 0.0, None, False)],
    "EXDC2": [("state", "vr", "VRMIN", "VRMAX", True)],
    "EXST1": [("signal", "EFD", "VRMIN", "VRMAX", True)],
    "ESAC1A": [("state", "VA", "VAMIN", "VAMAX", False), ("state", "VE", 0.0, None, False)],
    "EXAC1": [("state", "VR", "VRMIN", "VRMAX", False), ("state", "VE", 0.0, None, False)],
    "EXAC2": [("state", "VA", "VAMIN", "VAMAX", False), ("state", "VE", 0.0, None, False)],
    "ESAC6A": [("state", "VE", 0.0, None, False)],
    "ESST3A": [("state", "VR", "VRMIN", "VRMAX", False), ("state", "VM", "VMMIN", "VMMAX", False)],
    "EXPIC1": [("signal", "EFD", "EFDMIN", "EFDMAX", False)],
    "IEEEST": [("signal", "VS", "LSMIN", "LSMAX", False)],
    "ST2CUT": [("signal", "VS", "LSMIN", "LSMAX", False)],
}


def limit_report(system, tr, tol=1e-6):
    """{(family, quantity, 'low'|'high'): (reached, worst excess)} over the units of each
    limited family in the run: reached = some unit came within ``tol`` (relative) of the
    bound; excess = the largest amount beyond it (0 when respected)."""
    sig = None
    out = {}
    VT = np.abs(tr.V[:, system.unit_bus])
    for inst in system.instances:
        fam = inst.family
        for what, name, lo, hi, by_vt in LIMITS.get(fam.name, ()):
            units = inst.units
            if what in ("state", "rate"):
                col = inst.xidx[fam.states.index(name)]
                y = tr.x[:, col]
                if what == "rate":
                    keep = np.diff(tr.t) > 0
                    y = np.diff(y, axis=0)[keep] / np.diff(tr.t)[keep, None]
            else:
                if sig is None:
                    sig = signals_at(system, tr)
                from pfscreen.models.base import SIG
                y = sig[:, SIG[name], units]
            for side, par in (("low", lo), ("high", hi)):
                if par is None:
                    continue
                b = np.broadcast_to(inst.p[fam.row(par)] if isinstance(par, str) else np.full(len(units), par),
                                    (len(units),)).astype(float)
                bound = np.broadcast_to(b, y.shape)
                if by_vt and what != "rate":
                    bound = b * VT[:, units]
                scale = np.maximum(1.0, np.abs(bound))
                if side == "high":
                    excess = (y - bound) / scale
                else:
                    excess = (bound - y) / scale
                key = (fam.name, name if what != "rate" else f"d{name}/dt", side)
                r, e = out.get(key, (False, 0.0))
                out[key] = (r or bool(np.any(excess > -tol)), max(e, float(np.max(excess, initial=-np.inf))))
    return out
