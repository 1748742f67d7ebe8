"""One run of a contingency with the paper's metric: the Python API behind
``pfscreen simulate``.

>>> from pfscreen import load_case, Simulator, Fault
>>> sim = Simulator(load_case("ieee11"))
>>> res = sim.run(Fault(bus=4, duration=0.10))
>>> res.metric.penalty, res.stable

A ``Simulator`` solves the power flow and builds the device models once; ``run`` can
then be called for many contingencies and gain sets (the screening and optimization
loops).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from pfscreen.case.model import Case, MetricOptions
from pfscreen.engine.events import Event
from pfscreen.engine.integrator import Options
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from pfscreen.errors import InputError
from pfscreen.studies import criteria as crit
from pfscreen.studies.metrics import MetricValue, compute_metric
from pfscreen.studies.sequence import CaseIndex, replay


@dataclass(frozen=True)
class Fault:
    """Three-phase fault at bus ``bus`` (its number or label), shunt reactance ``x`` (pu,
    default the case's), applied at ``time`` (s, default the case's) for ``duration`` s:
    the shorthand for a ``fault`` and a ``clear_fault`` event."""
    bus: int | str
    duration: float
    x: float | None = None
    time: float | None = None

    @classmethod
    def parse(cls, text: str) -> "Fault":
        """``BUS:DURATION`` as on the command line."""
        try:
            b, d = text.rsplit(":", 1)
            return cls(int(b) if b.strip().lstrip("-").isdigit() else b.strip(), float(d))
        except ValueError:
            raise InputError(f"expected BUS:DURATION (for example 4:0.10), got {text!r}",
                             None, "--fault") from None

    def events(self, case: Case) -> list[Event]:
        t0 = case.fault_time if self.time is None else self.time
        x = case.fault_x if self.x is None else self.x
        return [Event(t0, "fault", str(self.bus), x=float(x)), Event(t0 + self.duration, "clear_fault", str(self.bus))]


@dataclass
class SimulationResult:
    """Trajectories and figures of one run. Units: s, rad, pu (system base for powers)."""
    status: str                    # "ok" (stable), "unstable", "newton_failed"
    message: str
    fault: Fault | None
    t_clear: float
    t: np.ndarray
    delta: np.ndarray              # time × unit, rad
    omega: np.ndarray              # time × unit, pu
    v: np.ndarray                  # time × bus, |V| pu
    theta: np.ndarray              # time × bus, rad
    p_branch: np.ndarray           # time × branch, P entering at the from end, pu
    pm: np.ndarray                 # time × unit, pu on the system base
    efd: np.ndarray                # time × unit, field voltage, pu
    metric: MetricValue
    max_angle_spread_deg: float
    stats: dict = field(default_factory=dict)
    wall_s: float = 0.0
    names: dict = field(default_factory=dict)   # generators, buses, branches, branch_from, branch_to
    islands: list = field(default_factory=list)
    stability_rule: str = "spread"              # the rule that made the verdict (criteria.RULES)
    t_unstable: float | None = None             # when synchronism was lost (s)
    unstable_unit: str | None = None            # the unit that lost it (coi rule) or was farthest out
    t_fault: float | None = None                # the first fault (s)
    uncleared: list = field(default_factory=list)   # faults never cleared (then t_clear is the last event)
    criteria: dict | None = None                # per criterion: status, value, limit, stress, worst, t, message
    severity_class: int | None = None           # 3 unstable, 2 no verdict, 1 a criterion violated, 0 all met
    severity: float | None = None               # severity index SI (criteria module)
    alive: np.ndarray | None = None             # time × unit in service
    unit_island: np.ndarray | None = None       # time × unit island (-1: not energized)
    trajectory: object = None      # the engine's Trajectory with every state (run(states=True))

    @property
    def stable(self) -> bool:
        return self.status == "ok"

    def summary(self) -> dict:
        m = self.metric
        return {
            "status": self.status,
            "stable": self.stable,
            "message": self.message,
            "fault_bus": self.fault.bus if self.fault else None,
            "fault_duration": self.fault.duration if self.fault else None,
            "metric": m.metric,
            "metric_frequency": m.metric_frequency,
            "metric_voltage": m.metric_voltage,
            "penalty": m.penalty,
            "metric_window_complete": m.window_complete,
            "max_angle_spread_deg": self.max_angle_spread_deg,
            "stability_rule": self.stability_rule,
            "t_unstable": self.t_unstable,
            "unstable_unit": self.unstable_unit,
            "t_fault": self.t_fault,
            "t_clear": self.t_clear,
            "fault_cleared": not self.uncleared,
            "uncleared": list(self.uncleared),
            "islanded": any(i.get("energized_islands", 1) > 1 or i.get("dead_buses") for i in self.islands),
            "criteria": self.criteria,
            "severity_class": self.severity_class,
            "severity": self.severity,
            "steps": self.stats.get("steps"),
            "newton_iterations": self.stats.get("newton_iterations"),
            "jacobians": self.stats.get("jacobians"),
            "step_rejections": self.stats.get("step_rejections"),
            "wall_s": self.wall_s,
        }


class Simulator:
    """A case ready for repeated simulations (power flow and models built once)."""

    def __init__(self, case: Case, options: Options | None = None, metric: MetricOptions | None = None):
        self.case = case
        self.system = System(case)
        self.options = options or Options()
        self.metric_options = metric or case.metric
        self.gain_names = self.system.gain_names
        s = self.system
        br = s.br
        ids = np.array([b.id for b in case.buses])
        self._names = {"generators": list(s.unit_names), "buses": [int(b) for b in ids],
                       "branches": list(br.names), "branch_from": ids[br.f].tolist(),
                       "branch_to": ids[br.t].tolist()}
        self._gains = s.m_lam.copy()
        self._index = CaseIndex(case)
        self._weights = crit.inertia_weights(s)
        lb = sorted({int(s.bidx[ld.bus]) for ld in case.loads if ld.in_service and (ld.p or ld.ip or ld.yp)})
        self._load_buses = np.array(lb, np.int64)

    @property
    def gains(self) -> dict[str, float]:
        return dict(zip(self.gain_names, self._gains.tolist()))

    def set_gains(self, gains) -> None:
        """Set λ from a mapping name → value (others unchanged) or a full vector."""
        if isinstance(gains, dict):
            vec = self._gains.copy()
            pos = {n: i for i, n in enumerate(self.gain_names)}
            for k, v in gains.items():
                if k not in pos:
                    raise InputError(f"unknown gain {k!r}; the case has: "
                                     f"{', '.join(self.gain_names) or 'none'}", None, k)
                vec[pos[k]] = float(v)
        else:
            vec = np.asarray(gains, dtype=float)
            if vec.shape != self._gains.shape:
                raise ValueError(f"expected {len(self._gains)} gains, got {vec.shape}")
        self._gains = vec
        self.system.set_gains(vec)

    def run(self, fault: Fault | None = None, t_end: float | None = None, gains=None, keep: bool = True,
            events: list[Event] | None = None, rule: str | None = None,
            criteria: "crit.Criteria | None" = None, states: bool = False) -> SimulationResult:
        """Simulate ``fault`` or a list of ``events`` (None: undisturbed) up to ``t_end``
        (default: the later of the clearing and the last event, plus the metric window, or
        the end of the damping criterion's window if ``criteria`` are given and later).
        ``keep=False`` skips the output arrays the metric does not need; ``states=True``
        keeps the engine's trajectory with every state (``SimulationResult.trajectory``:
        the adjoint needs it).

        ``rule`` decides loss of synchronism (``spread``, the default: the angle spread
        within an island passes 180°; ``coi``: a machine slips a pole against its
        island's centre of inertia, decided over the whole window); it defaults to the
        one in ``criteria``. With ``criteria`` (a :class:`criteria.Criteria`) the
        security criteria and the severity index are evaluated too.

        The metric window starts when the last fault is cleared (a bus fault by
        ``clear_fault``, a fault along a branch when it is cleared or both ends of the
        branch are open; without a fault, at the first event). A fault never cleared is
        simulated and reported (``uncleared``; the study status is then ``incomplete``)."""
        wall = time.perf_counter()
        if gains is not None:
            self.set_gains(gains)
        case, sysm = self.case, self.system
        if fault is not None:
            if str(fault.bus) not in case.bus_by_key():
                raise InputError(f"unknown bus {fault.bus}", None, "fault.bus")
            if not (fault.duration > 0 and math.isfinite(fault.duration)):
                raise InputError(f"fault duration must be positive, got {fault.duration!r}", None, "fault.duration")
            events = fault.events(case) + list(events or [])
        events = sorted(events or [], key=lambda e: e.t)
        rule = rule or (criteria.stability.rule if criteria is not None else "spread")
        if rule not in crit.RULES:
            raise InputError(f"unknown stability rule {rule!r}; one of {', '.join(crit.RULES)}", None, "rule")
        rp = replay(case, events, self._index)
        if rp.problems:
            i, msg = rp.problems[0]
            e = events[i]
            raise InputError(f"event {i + 1} (t = {e.t:g} s, {e.action} {e.target}): {msg}", None, "events")
        t_last = max((e.t for e in events), default=case.fault_time)
        t_clear = rp.t_clear if rp.t_clear is not None else t_last
        if not events:
            t_clear = case.fault_time
        # a run the criteria extend steps onto the metric window's end (recorded twice, as
        # an event's instant), so that its penalty is the one a run ending there gives
        # (sweep's, optimize's)
        breaks = ()
        if t_end is None:
            w_end = run_end(t_clear, t_last, self.metric_options.T)
            t_end = run_end(t_clear, t_last, self.metric_options.T, criteria)
            breaks = (w_end,) if t_end > w_end + 1e-9 else ()
        opts = self.options if rule == "spread" else replace(self.options, max_spread=crit.COI_STOP)
        tr = integrate(sysm, events, t_end, opts, states=states, breaks=breaks)
        omega = tr.signals["OMEGA"]
        vmag = np.abs(tr.V)
        status, message, t_unst, unit = tr.status, tr.message, tr.t_unstable, None
        island = np.where(tr.alive, tr.unit_island, -1)
        dev = crit.coi_deviation(tr.delta, island, self._weights)
        if rule == "coi":
            lost, t_u, u = crit.coi_verdict(tr.t, dev, math.radians(criteria.stability.max_angle_deg)
                                            if criteria is not None else math.pi)
            if lost:
                unit = sysm.unit_names[u]
                note = "" if tr.status != "newton_failed" else f"; then {tr.message}"
                status, t_unst = "unstable", t_u
                message = (f"loss of synchronism at t = {t_u:.4f} s: unit {unit} slipped a pole against its "
                           f"island's centre of inertia (angle to it past 180° and growing){note}")
            elif tr.status == "unstable":       # cannot happen: a spread of 720° means a slip
                status, message = "failed", "loss of synchronism not confirmed by the centre-of-inertia rule"
        elif status == "unstable":
            k = len(tr.t) - 1
            if not np.all(np.isnan(dev[k])):
                unit = sysm.unit_names[int(np.nanargmax(np.abs(dev[k])))]
        if rp.uncleared:
            message = (message + "; " if message else "") + (", ".join(rp.uncleared) + " is never cleared")
        stable = status == "ok"
        on = tr.alive.all(axis=0)                       # units in service throughout
        mv = compute_metric(tr.t, omega[:, on], vmag, np.abs(sysm.pf.V), t_clear, self.metric_options, stable)
        spread = float(np.degrees(crit.island_spread(tr.delta, island)))     # within islands, live units
        if keep:
            p_branch = self._branch_flows(tr)
            theta = np.angle(tr.V)
            pm = tr.signals["PM"] * sysm.kb
            efd = tr.signals["EFD"]
        else:
            p_branch = theta = pm = efd = np.empty((0, 0))
        res = SimulationResult(status, message, fault, t_clear, tr.t, tr.delta, omega, vmag, theta,
                               p_branch, pm, efd, mv, spread, tr.stats, names=self._names, islands=tr.islands,
                               stability_rule=rule, t_unstable=t_unst, unstable_unit=unit, t_fault=rp.t_fault,
                               uncleared=list(rp.uncleared), alive=tr.alive, unit_island=island,
                               trajectory=tr if states else None)
        if criteria is not None:
            self._judge(res, tr, dev, criteria.with_rule(rule), rp, t_last)
        res.wall_s = time.perf_counter() - wall
        return res

    def _branch_flows(self, tr) -> np.ndarray:
        """P entering each branch at its from end (pu), with the effective two-port of a
        branch open at one end or faulted along its length in the segments where it is."""
        Sf, _ = self.system.br.flows(tr.V)
        p = Sf.real * tr.branch_on
        br = self.system.br
        for seg, over in enumerate(tr.overrides):
            if not over:
                continue
            rows = np.flatnonzero(tr.segment == seg)
            for k, (yff, yft, _, _, cf, ct) in over.items():
                if cf and ct:
                    Vf, Vt = tr.V[rows, br.f[k]], tr.V[rows, br.t[k]]
                    p[rows, k] = (Vf * np.conj(yff * Vf + yft * Vt)).real
                else:
                    p[rows, k] = 0.0
        return p

    def _judge(self, res: SimulationResult, tr, dev, c: "crit.Criteria", rp, t_last: float) -> None:
        """The security criteria and the severity of ``res`` (in place)."""
        names = self.system.unit_names
        bus_names = [b.key for b in self.case.buses]
        t0 = rp.t_first if rp.t_first is not None else self.case.fault_time
        out = {"stability": crit.stability(tr.t, dev, res.status, res.t_unstable, c.stability, names, t0)}
        if res.status != "ok":
            why = {"unstable": "the run lost synchronism", "newton_failed": "the simulation failed"}.get(
                res.status, f"the run ended {res.status}")
            for k in ("voltage", "frequency", "damping"):
                out[k] = crit._na(why)
        else:
            dead_end = self.system.dead.astype(bool)           # after the last event
            buses = self._load_buses if c.voltage.buses == "load" else np.arange(self.system.nb)
            buses = buses[~dead_end[buses]]
            t_cl = None if rp.uncleared else res.t_clear
            out["voltage"] = crit.voltage(tr.t, res.v, res.v[0], buses, t_cl, c.voltage, bus_names)
            fb = crit.bus_frequency(tr.t, tr.V[:, buses], self.case.freq_hz)
            out["frequency"] = crit.frequency(tr.t, fb, t_cl, self.case.freq_hz, c.frequency,
                                              [bus_names[b] for b in buses])
            out["damping"] = crit.damping(tr.t, res.omega, tr.alive, res.unit_island, self._weights, t_last,
                                          c.damping, names)
        res.criteria = out
        status = "incomplete" if (res.uncleared and res.status == "ok") else res.status
        res.severity_class, res.severity = crit.severity(out, status)


def run_end(t_clear: float, t_last: float, T: float, criteria: "crit.Criteria | None" = None) -> float:
    """The default end time (s) of a run: the metric window (``T`` s long) after the
    later of the clearing and the last event, or later if ``criteria`` need a longer record
    (the damping criterion's window)."""
    t_end = max(t_clear, t_last) + T
    return t_end if criteria is None else max(t_end, criteria.damping.run_until(t_last))


def simulate(case: Case, fault: Fault | None = None, *, gains=None, t_end: float | None = None,
             options: Options | None = None, metric: MetricOptions | None = None) -> SimulationResult:
    """One-shot convenience: build a Simulator for ``case`` and run ``fault``."""
    return Simulator(case, options, metric).run(fault, t_end=t_end, gains=gains)
