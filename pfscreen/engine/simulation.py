"""One time-domain run of a System through a list of events: trajectories, status,
statistics. The metric and verdicts of the studies are computed from this elsewhere
(``studies/simulate.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pfscreen.engine import events as ev
from pfscreen.engine.integrator import Options, _record, run_segments
from pfscreen.engine.kernels import evaluate
from pfscreen.models.base import SIG, UPDATE

REC_SIGNALS = ("OMEGA", "PM", "EFD", "PE", "QE")


@dataclass
class Trajectory:
    """Recorded points (an event instant appears twice: before and after it).
    Units: s, rad, pu (voltages), pu on each unit's MBASE (unit signals)."""
    t: np.ndarray
    delta: np.ndarray            # time × unit, rad
    V: np.ndarray                # time × bus, complex
    signals: dict                # name -> time × unit (REC_SIGNALS)
    alive: np.ndarray            # time × unit, bool
    status: str                  # "ok", "unstable", "newton_failed"
    message: str = ""
    t_unstable: float | None = None
    islands: list = field(default_factory=list)     # per event instant: the island summary
    branch_on: np.ndarray | None = None             # time × branch status (bool)
    stats: dict = field(default_factory=dict)
    x: np.ndarray | None = None                     # time × state (with states=True)
    unit_island: np.ndarray | None = None           # time × unit: island number of each live unit (-1: none)
    segment: np.ndarray | None = None               # time: topology segment of each point (0 before any event)
    overrides: list = field(default_factory=list)   # per segment: {branch: (yff, yft, ytf, ytt, from closed,
                                                    #  to closed)} of branches open at one end or faulted along
    topology: tuple | None = None                   # the stacked topology arrays of every segment (run_segments')
    modes: tuple | None = None                      # with states=True: (M, Prior, Mj), time × discrete mode, the
                                                    #  modes after and before each point's last UPDATE and those of
                                                    #  the jump at a post-event point (engine/adjoint.py)
    steps: np.ndarray | None = None                 # with states=True: time × 6, how each point's step got its
                                                    #  size (h candidate, h trial, crossing, a, b) and whether
                                                    #  UPDATE clipped a state there (integrator.advance)


def _hold_tripped(sigs: dict, alive: np.ndarray) -> None:
    """After a unit's trip its recorded PE and QE are 0 and its other signals hold their
    value at the trip instant (its states are frozen; what the kernels still compute for
    it, e.g. the current of the disconnected machine against the bus voltage, is not an
    output of anything)."""
    for u in np.flatnonzero(~alive.all(axis=0)):
        dead = ~alive[:, u]
        first = int(np.argmax(dead))
        for name, arr in sigs.items():
            arr[dead, u] = 0.0 if name in ("PE", "QE") else arr[max(first - 1, 0), u]


def prepare_topologies(system, events: list, t_end: float, breaks=()):
    """Every topology the events up to ``t_end`` produce, in order: (event groups,
    Topology list, TopologyArrays list, the stacked arrays run_segments takes).
    ``breaks`` are instants the steps must land on without an event (an empty group,
    the topology unchanged)."""
    groups = ev.group(events)
    at = [g[0] for g in groups]
    groups += [(b, []) for b in breaks if all(abs(b - a) >= 1e-12 for a in at)]
    groups = sorted((g for g in groups if g[0] < t_end + 1e-12), key=lambda g: g[0])
    topos = [system.initial_topology()]
    for _, group in groups:
        nxt = topos[-1].copy()
        ev.apply(system, group, nxt)
        topos.append(nxt)
    arrays = [system.topology_arrays(tp) for tp in topos]
    stack = lambda name: np.ascontiguousarray(np.stack([getattr(a, name) for a in arrays]))
    T = (np.array([g[0] for g in groups], float), stack("y_val"), stack("dead"), stack("loads"), stack("m_on"),
         stack("m_yaa"), stack("m_yab"), stack("u_alive"), stack("sig0"), stack("unit_island"),
         np.array([a.n_island for a in arrays], np.int64))
    return groups, topos, arrays, T


class _Buffers:
    """What run_segments records into: the points (grown when full), the statistics and
    the modes around every point's UPDATEs (for the adjoint)."""

    def __init__(self, system, t_end: float, o: Options, n_groups: int, states: bool):
        nb, nx, ng = system.nb, system.nx, system.ng
        self.rec_idx = np.concatenate([system.ang_idx, nx + np.arange(2 * nb)] + ([np.arange(nx)] if states else [])
                                      ).astype(np.int64)
        self.sig_rows = np.array([SIG[s] for s in REC_SIGNALS], np.int64)
        # located crossings and growth after them add steps: ACTIVSg2000's line faults take
        # 1.3x (kinks stepped) to 2.2x (located) the nominal count. Growing copies every
        # buffer and restarts the run, while rows never written cost no memory (pages are
        # touched on write), so the first guess is generous
        cap = int(t_end / o.h * 2.5) + 64 + 2 * n_groups
        self.rec_t = np.empty(cap)
        self.rec_z = np.empty((cap, len(self.rec_idx)))
        self.rec_s = np.empty((cap, len(self.sig_rows) * ng))
        self.rec_seg = np.zeros(cap, np.int64)
        self.stats = np.zeros(5, np.int64)            # steps, Newton iterations, Jacobians, rejections, mutes
        self.zc_hits = np.zeros(system.zc_n, np.int64)   # steps ended at a located crossing, per switching function
        self.midx = system.mode_index() if states else np.zeros(0, np.int64)
        self.MR = ((self.midx,) + tuple(np.zeros((cap if states else 0, len(self.midx))) for _ in range(3))
                   + (np.zeros((cap if states else 0, 6)),))

    def grow(self):
        self.rec_t = np.concatenate([self.rec_t, np.empty_like(self.rec_t)])
        self.rec_z = np.concatenate([self.rec_z, np.empty_like(self.rec_z)])
        self.rec_s = np.concatenate([self.rec_s, np.empty_like(self.rec_s)])
        self.rec_seg = np.concatenate([self.rec_seg, np.zeros_like(self.rec_seg)])
        self.MR = (self.midx,) + tuple(np.concatenate([a, np.zeros_like(a)]) for a in self.MR[1:])


def _segments_args(system, z, t, seg, T, t_end, o: Options, B: _Buffers, nrec, ENG) -> tuple:
    """run_segments' arguments, in its order."""
    return (z, t, seg, *T, float(t_end), system.FAM, system.UN, system.NET, system.MON, system.LU, system.EL,
            o.h, o.h_min, float(o.h_max), float(o.lte_tol), system.zc_watch(o), system.newton_inv_tol(o), o.max_iter,
            o.max_spread,
            B.rec_t, B.rec_z, B.rec_idx, B.rec_s, B.sig_rows, B.rec_seg, nrec, B.stats, system.ang_idx, system.zc_n,
            B.zc_hits, system.zc_locate(o), B.MR, ENG)


def run_segments_signature(system) -> tuple:
    """The numba types of run_segments' arguments as ``integrate`` passes them (every case
    has the same), the engine table's included without compiling its kernels: what
    engine/precompile.py compiles in a child beside them."""
    from numba import typeof
    from pfscreen.engine.kernels import engine_table_type
    o = Options()
    _, _, _, T = prepare_topologies(system, [], 1.0)
    args = _segments_args(system, system.z0.copy(), 0.0, 0, T, 1.0, o, _Buffers(system, 1.0, o, 0, False), 1, None)
    eng = engine_table_type(system.z0, system.FAM, system.UN, system.NET, system.MON, system.LU, system.EL)
    return tuple(typeof(a) for a in args[:-1]) + (eng,)


def integrate(system, events: list, t_end: float, opts: Options | None = None, states: bool = False,
              breaks=()) -> Trajectory:
    """Integrate ``system`` from t = 0 to ``t_end`` through ``events`` (engine.events.Event),
    from its initial point and topology. ``states`` also records every device state
    (``Trajectory.x``, names in ``system.state_names``). A step lands on each instant of
    ``breaks`` as on ``t_end`` (the trajectory up to it is the one a run ending there
    gives), the instant recorded twice as an event's.

    Every topology the events produce is prepared first (events do not depend on the
    trajectory), so the run itself is one compiled call."""
    o = opts or Options()
    groups, topos, arrays, T = prepare_topologies(system, events, t_end, breaks)
    system.reset()
    z = system.z0.copy()
    nb, ng = system.nb, system.ng
    B = _Buffers(system, t_end, o, len(groups), states)
    evaluate(z, np.empty(system.N), UPDATE, system.FAM, system.UN, system.NET, system.MON, np.empty(system.zc_n))
    _record(z, 0.0, B.rec_t, B.rec_z, B.rec_idx, B.rec_s, B.sig_rows, system.sig, 0)
    nrec, t, seg = 1, 0.0, 0
    ENG = system.ENG
    while True:
        code, t, seg, nrec = run_segments(*_segments_args(system, z, t, seg, T, t_end, o, B, nrec, ENG))
        if code != 3:
            break
        B.grow()
    rec_t, rec_z, rec_s, rec_seg, stats, zc_hits, MR = B.rec_t, B.rec_z, B.rec_s, B.rec_seg, B.stats, B.zc_hits, B.MR
    status, message, t_unst = "ok", "", None
    if code == 1:
        status, t_unst = "unstable", t
        message = (f"loss of synchronism at t = {t:.4f} s (rotor-angle spread above "
                   f"{np.degrees(o.max_spread):.0f} deg)")
    elif code == 2:
        status = "newton_failed"
        message = f"Newton did not converge at t = {t:.6f} s even with a step of {o.h_min:.1e} s"
    elif code == 4:
        status, message = "newton_failed", f"network solution failed after the event at t = {t:.6f} s"
    islands = []
    for k in range(1, seg + 1):
        if not groups[k - 1][1]:
            continue                    # a break: no topology change to report
        s_ = dict(arrays[k].summary)
        s_["t"] = float(groups[k - 1][0])
        islands.append(s_)
    n = nrec
    Vr = rec_z[:n, ng:ng + 2 * nb:2]
    Vi = rec_z[:n, ng + 1:ng + 2 * nb:2]
    sigs = {name: rec_s[:n, j * ng:(j + 1) * ng].copy() for j, name in enumerate(REC_SIGNALS)}
    sg = rec_seg[:n]
    alive = np.array([tp.unit_alive for tp in topos])[sg]
    _hold_tripped(sigs, alive)
    st = {"steps": int(stats[0]), "newton_iterations": int(stats[1]), "jacobians": int(stats[2]),
          "step_rejections": int(stats[3]), "located": int(zc_hits.sum()), "chattering": int(stats[4])}
    if zc_hits.any():
        top = np.argsort(zc_hits)[::-1][:5]
        st["located_by"] = {system.zc_names[q]: int(zc_hits[q]) for q in top if zc_hits[q]}
    return Trajectory(rec_t[:n].copy(), rec_z[:n, :ng].copy(), Vr + 1j * Vi, sigs,
                      alive, status, message, t_unst, islands,
                      np.array([tp.branch_on for tp in topos])[sg], st,
                      rec_z[:n, ng + 2 * nb:].copy() if states else None,
                      np.array([a.unit_island for a in arrays])[sg], sg.copy(),
                      [dict(a.override) for a in arrays[:seg + 1]], T,
                      tuple(a[:n].copy() for a in MR[1:4]) if states else None,
                      MR[4][:n].copy() if states else None)
