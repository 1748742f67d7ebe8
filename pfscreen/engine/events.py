"""Timed events of a contingency, and how each changes a System's topology.

An event names its target by the names used in outputs (bus labels, branch, generator
and load names). Events at the same instant are applied together and the algebraic jump
is solved once. ``Fault(bus, duration)`` of the paper's study is the shorthand for a
``fault`` at the fault time and a ``clear_fault`` after the duration.

Actions:
- ``fault``: a shunt 1/(r + jx) (pu, system base) at ``bus``; ``clear_fault``: remove it.
- ``line_fault``: the same shunt on branch ``target`` at fraction ``at`` of its length
  from its from end (0 and 1: at an end, on the line side of the breakers), so opening
  the branch's two ends isolates it; ``clear_line_fault``: remove it.
- ``open`` / ``close``: a branch's breakers, both ends, or one end with ``end`` (``from``,
  ``to`` or the bus label of that end). A branch closed at one end only connects
  nothing: it is the shunt it leaves at the closed end (its charging, or a fault along
  it fed from that end); see ``network.admittance.one_end_shunt``.
- ``trip``: a generator (its devices stop, its current becomes zero) or a load;
  ``trip_generator`` / ``trip_load`` say which (PSS/E names can be both, ``102_1``).
- ``scale_load``: multiply every part of a load by ``value`` (0 is a trip).
- ``step_vref`` / ``step_pref``: add ``value`` to a unit's exciter voltage reference
  (pu) or governor load reference (pu on MBASE, in steady-state mechanical power).
"""

from __future__ import annotations

from dataclasses import dataclass

from pfscreen.errors import InputError

ACTIONS = ("fault", "clear_fault", "line_fault", "clear_line_fault", "open", "close", "trip", "trip_generator",
           "trip_load", "scale_load", "step_vref", "step_pref")


@dataclass(frozen=True)
class Event:
    t: float                     # s
    action: str
    target: str                  # bus label, branch, generator or load name
    r: float = 0.0               # fault resistance, pu
    x: float = 1e-4              # fault reactance, pu
    value: float = 0.0           # load factor or reference step
    at: float = 0.0              # line_fault: fraction of the branch from its from end
    end: str | None = None       # open/close: one end ("from", "to" or its bus label); None: both

    def __post_init__(self):
        if self.action not in ACTIONS:
            raise InputError(f"unknown event action {self.action!r}; one of {', '.join(ACTIONS)}", None, "events")


def apply(system, events: list[Event], topo=None) -> list[str]:
    """Apply events (all at one instant) to ``topo`` (default ``system.topo``), a
    system.Topology; returns notes."""
    case = system.case
    topo = system.topo if topo is None else topo
    notes = []
    for ev in events:
        a = ev.action
        if a in ("fault", "clear_fault"):
            b = _bus(system, ev.target)
            if a == "fault":
                z = complex(ev.r, ev.x)
                if z == 0:
                    raise InputError("a fault needs r + jx ≠ 0 (use a small x for a bolted fault)", None, "events")
                topo.fault_y[b] = topo.fault_y.get(b, 0.0) + 1.0 / z
            else:
                topo.fault_y.pop(b, None)
        elif a in ("line_fault", "clear_line_fault"):
            k = _index(case.branch_index(), ev.target, "branch")
            if a == "line_fault":
                z = complex(ev.r, ev.x)
                if z == 0:
                    raise InputError("a fault needs r + jx ≠ 0 (use a small x for a bolted fault)", None, "events")
                if not 0.0 <= ev.at <= 1.0:
                    raise InputError(f"a fault along a branch needs 0 <= at <= 1, got {ev.at!r}", None, "events")
                if k in topo.line_fault:
                    raise InputError(f"branch {ev.target!r} is already faulted", None, "events")
                topo.line_fault[k] = (float(ev.at), 1.0 / z)
            else:
                topo.line_fault.pop(k, None)
        elif a in ("open", "close"):
            k = _index(case.branch_index(), ev.target, "branch")
            topo.end_closed[k, branch_ends(case, k, ev.end)] = a == "close"
            topo.branch_on[k] = bool(topo.end_closed[k].all())
        elif a in ("trip", "trip_generator", "trip_load"):
            gi = case.generator_index().get(ev.target) if a != "trip_load" else None
            if gi is not None:
                try:
                    u = system.unit_gen.index(gi)
                except ValueError:
                    raise InputError(f"generator {ev.target!r} is not in service", None, "events") from None
                topo.unit_alive[u] = False
            else:
                what = {"trip": "generator or load", "trip_generator": "generator", "trip_load": "load"}[a]
                if a == "trip_generator":
                    _index({}, ev.target, what)
                k = _index({ld.name: i for i, ld in enumerate(case.loads)}, ev.target, what)
                topo.load_on[k] = False
        elif a == "scale_load":
            k = _index({ld.name: i for i, ld in enumerate(case.loads)}, ev.target, "load")
            topo.load_scale[k] *= ev.value
        elif a in ("step_vref", "step_pref"):
            gi = _index(case.generator_index(), ev.target, "generator")
            u = system.unit_gen.index(gi)
            role = "exciter" if a == "step_vref" else "governor"
            if role not in system.unit_devices[u]:
                raise InputError(f"generator {ev.target!r} has no {role}", None, "events")
            arr = topo.dvref if a == "step_vref" else topo.dpref
            arr[u] += ev.value
    return notes


def branch_ends(case, k: int, end: str | None) -> list[int]:
    """The breaker ends (0 from, 1 to) an open/close of branch ``k`` acts on: both for
    ``end`` None, else the one named ``from``/``to`` or by its bus label."""
    if end is None:
        return [0, 1]
    e = str(end)
    if e in ("from", "to"):
        return [0 if e == "from" else 1]
    b = case.branches[k]
    keys = case.bus_by_key()
    if keys.get(e) == b.from_bus:
        return [0]
    if keys.get(e) == b.to_bus:
        return [1]
    raise InputError(f"branch {b.name!r} has no end {e!r} (its ends: from, to, or buses "
                     f"{_key(case, b.from_bus)} and {_key(case, b.to_bus)})", None, "events")


def _key(case, bus_id) -> str:
    return next(b.key for b in case.buses if b.id == bus_id)


def _bus(system, label) -> int:
    m = system.case.bus_by_key()
    key = str(label)
    if key not in m:
        raise InputError(f"unknown bus {label!r}", None, "events")
    return system.bidx[m[key]]


def _index(mapping: dict, name, what: str) -> int:
    if name not in mapping:
        raise InputError(f"unknown {what} {name!r}", None, "events")
    return mapping[name]


def group(events: list[Event]) -> list[tuple[float, list[Event]]]:
    """Events sorted by time and grouped by instant."""
    out: list[tuple[float, list[Event]]] = []
    for ev in sorted(events, key=lambda e: e.t):
        if out and abs(out[-1][0] - ev.t) < 1e-12:
            out[-1][1].append(ev)
        else:
            out.append((ev.t, [ev]))
    return out


