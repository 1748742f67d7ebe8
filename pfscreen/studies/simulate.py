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
from dataclasses import dataclass, field

import numpy as np

from pfscreen.case.model import Case, MetricOptions
from pfscreen.engine.events import Event
from pfscreen.engine.integrator import Options
from pfscreen.engine.simulation import integrate
from pfscreen.engine.system import System
from pfscreen.errors import InputError
from pfscreen.studies.metrics import MetricValue, compute_metric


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
            events: list[Event] | None = None, states: bool = False) -> SimulationResult:
        """Simulate ``fault`` or a list of ``events`` (None: undisturbed) up to ``t_end``
        (default: the last event + the metric window). ``keep=False`` skips the output
        arrays the metric does not need; ``states=True`` keeps the engine's trajectory
        with every state (``SimulationResult.trajectory``: the adjoint needs it)."""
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
        events = list(events or [])
        t_clear = max((e.t for e in events), default=case.fault_time)
        if t_end is None:
            t_end = t_clear + self.metric_options.T
        tr = integrate(sysm, events, t_end, self.options, states=states)
        omega = tr.signals["OMEGA"]
        vmag = np.abs(tr.V)
        stable = tr.status == "ok"
        on = tr.alive.all(axis=0)                       # units in service throughout
        mv = compute_metric(tr.t, omega[:, on], vmag, np.abs(sysm.pf.V), t_clear, self.metric_options, stable)
        d = tr.delta[:, on]
        spread = float(np.degrees(np.max(np.max(d, axis=1) - np.min(d, axis=1)))) if d.size else 0.0
        if keep:
            Sf, _ = sysm.br.flows(tr.V)
            p_branch = Sf.real * tr.branch_on
            theta = np.angle(tr.V)
            pm = tr.signals["PM"] * sysm.kb
            efd = tr.signals["EFD"]
        else:
            p_branch = theta = pm = efd = np.empty((0, 0))
        res = SimulationResult(tr.status, tr.message, fault, t_clear, tr.t, tr.delta, omega, vmag, theta,
                               p_branch, pm, efd, mv, spread, tr.stats, names=self._names, islands=tr.islands,
                               trajectory=tr if states else None)
        res.wall_s = time.perf_counter() - wall
        return res


def simulate(case: Case, fault: Fault | None = None, *, gains=None, t_end: float | None = None,
             options: Options | None = None, metric: MetricOptions | None = None) -> SimulationResult:
    """One-shot convenience: build a Simulator for ``case`` and run ``fault``."""
    return Simulator(case, options, metric).run(fault, t_end=t_end, gains=gains)
