"""What a timed event list does to a case, worked out without simulating it.

``replay(case, events)`` walks the events in time order on the case's switching state
(branch ends, faults, units, loads) and returns when the disturbance starts, when the
last fault is cleared (a bus fault by ``clear_fault``, a fault along a branch by
``clear_line_fault`` or by opening both ends of its branch), which faults are never
cleared, which events clear the first fault (the default *clearing* events of a CCT
search) and every problem found: an unknown element, events out of time order, opening
an end that is already open (or closing a closed one), a second fault where one is
already applied, clearing a fault that is not there, tripping a unit or load that is
not in service, stepping a reference a unit does not have.

The same walk serves the contingency-file checks (``io/contingencies.py``, which names
the file, line and event) and :class:`pfscreen.studies.simulate.Simulator` (the clearing
time of the metric window, faults never cleared).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pfscreen.engine.events import Event

FAULTING = ("fault", "line_fault")


@dataclass
class Replay:
    t_first: float | None = None          # the first event (the initiating one), s
    t_fault: float | None = None          # the first fault, s
    t_clear: float | None = None          # the last fault cleared (None: a fault is never cleared), s
    uncleared: list = field(default_factory=list)      # descriptions of the faults never cleared
    clearing: list = field(default_factory=list)       # indices of the events that first act on the first fault
    problems: list = field(default_factory=list)       # (event index, message)
    islanding: bool = False               # an opening leaves two parts of the grid without a connection

    @property
    def never_cleared(self) -> bool:
        return bool(self.uncleared)


def acts_on(ev: Event, kind: str, target: str) -> bool:
    """Whether ``ev`` clears the fault ``(kind, target)`` (``bus`` and a bus label, or
    ``line`` and a branch name) or opens a breaker of its branch."""
    a, tgt = ev.action, str(ev.target)
    return tgt == target and ((a == "clear_fault" and kind == "bus") or
                              (a in ("clear_line_fault", "open") and kind == "line"))


def first_clearing(events: list[Event]) -> tuple[int | None, list[int]]:
    """(index of the first fault, indices of the events at the first instant after it
    that act on it): the default clearing events of a CCT search."""
    i0 = next((i for i, e in enumerate(events) if e.action in FAULTING), None)
    if i0 is None:
        return None, []
    f = events[i0]
    kind, target = ("bus" if f.action == "fault" else "line"), str(f.target)
    hit = [i for i in range(i0 + 1, len(events)) if acts_on(events[i], kind, target)]
    if not hit:
        return i0, []
    t1 = events[hit[0]].t
    return i0, [i for i in hit if abs(events[i].t - t1) < 1e-12]


def _unknown(what: str, name: str) -> str:
    """The message for an unknown element; a name YAML turned into a number (an unquoted
    ``102_1`` reads as 1021) gets a hint."""
    hint = " (YAML reads an unquoted name such as 102_1 as the number 1021: quote names)" if name.isdigit() else ""
    return f"unknown {what} {name!r}{hint}"


class CaseIndex:
    """The look-ups ``replay`` needs, built once per case (a screen replays thousands
    of contingencies)."""

    def __init__(self, case):
        self.case = case
        self.bidx = case.branch_index()
        self.gidx = case.generator_index()
        self.lidx = {ld.name: i for i, ld in enumerate(case.loads)}
        self.keys = case.bus_by_key()
        self.labels = {bid: key for key, bid in self.keys.items()}

    def end_names(self, k: int) -> tuple[str, str]:
        b = self.case.branches[k]
        return self.labels.get(b.from_bus, str(b.from_bus)), self.labels.get(b.to_bus, str(b.to_bus))


def replay(case, events: list[Event], index: CaseIndex | None = None, islanding: bool = False) -> Replay:
    """Walk ``events`` (engine Events, in the order given) on ``case``; see the module.
    ``islanding``: also find whether an opening splits the grid (a graph search per
    opening)."""
    out = Replay()
    if not events:
        return out
    ix = index if index is not None and index.case is case else CaseIndex(case)
    bidx, gidx, lidx, keys = ix.bidx, ix.gidx, ix.lidx, ix.keys
    touched = {bidx[str(e.target)] for e in events if e.action in ("open", "close", "line_fault")
               and str(e.target) in bidx}
    ends = _Ends(case, touched)
    gen_on = {}
    load_on = {}
    active: dict = {}                     # ("bus", key) / ("line", k) -> index of the faulting event
    first = None                          # the first fault's key
    prev_t = None
    out.t_first = min(e.t for e in events)

    def problem(i, msg):
        out.problems.append((i, msg))

    for i, ev in enumerate(events):
        a, tgt = ev.action, str(ev.target)
        if prev_t is not None and ev.t < prev_t - 1e-12:
            problem(i, f"t = {ev.t:g} s is before the previous event (t = {prev_t:g} s): list events in time order")
        prev_t = ev.t if prev_t is None else max(prev_t, ev.t)
        had_fault = bool(active)
        if a in ("fault", "line_fault"):
            if a == "fault" and tgt not in keys:
                problem(i, f"unknown bus {tgt!r}")
                continue
            if a == "line_fault" and tgt not in bidx:
                problem(i, _unknown("branch", tgt))
                continue
            key = ("bus", tgt) if a == "fault" else ("line", bidx[tgt])
            if key in active:
                what = f"bus {tgt}" if a == "fault" else f"branch {tgt!r}"
                problem(i, f"{what} is already faulted (by event {active[key] + 1})")
                continue
            if complex(ev.r, ev.x) == 0:
                problem(i, "a fault needs r + jx ≠ 0 (use a small x for a bolted fault)")
            if a == "line_fault":
                k = bidx[tgt]
                if ev.at != ev.at and ev.end is not None:
                    n0, n1 = ix.end_names(k)
                    problem(i, f"branch {tgt!r} has no end {ev.end!r} (its ends: from, to, or buses {n0} and {n1})")
                elif not 0.0 <= ev.at <= 1.0:
                    problem(i, f"the fault position must be between 0 and 1 (a fraction of the line), got {ev.at:g}")
                if case.branches[k].kind != "line":
                    problem(i, f"branch {tgt!r} is a {case.branches[k].kind}: a fault along a branch applies to "
                               "lines (fault one of its buses instead)")
                if not any(ends[k]):
                    problem(i, f"branch {tgt!r} is open at both ends: the fault would not be fed")
            active[key] = i
            if first is None:
                first, out.t_fault = key, ev.t
        elif a in ("clear_fault", "clear_line_fault"):
            bus = a == "clear_fault"
            if (bus and tgt not in keys) or (not bus and tgt not in bidx):
                problem(i, f"unknown {'bus' if bus else 'branch'} {tgt!r}")
                continue
            key = ("bus", tgt) if bus else ("line", bidx[tgt])
            if key not in active:
                problem(i, f"no fault at bus {tgt} to clear" if bus else f"no fault along branch {tgt!r} to clear")
                continue
            del active[key]
        elif a in ("open", "close"):
            if tgt not in bidx:
                problem(i, _unknown("branch", tgt))
                continue
            k = bidx[tgt]
            names = ix.end_names(k)
            if ev.end is None:
                which = [0, 1]
            elif ev.end in ("from", "to"):
                which = [0 if ev.end == "from" else 1]
            elif str(ev.end) in names:
                which = [names.index(str(ev.end))]
            else:
                problem(i, f"branch {tgt!r} has no end {ev.end!r} (its ends: from, to, or buses {names[0]} "
                           f"and {names[1]})")
                continue
            want = a == "close"
            if all(ends[k][e] == want for e in which):
                where = "" if len(which) == 2 else f" at its {('from', 'to')[which[0]]} end (bus {names[which[0]]})"
                problem(i, f"branch {tgt!r} is already {'closed' if want else 'open'}{where}")
                continue
            was_connected = all(ends[k])
            for e in which:
                ends[k][e] = want
            if islanding and was_connected and not all(ends[k]) and _is_bridge(case, ends, k):
                out.islanding = True
            if not want and ("line", k) in active and not any(ends[k]):
                del active[("line", k)]            # isolated: the fault is no longer fed
        elif a in ("trip", "trip_generator", "trip_load"):
            if a == "trip_generator" and tgt not in gidx:
                problem(i, _unknown("generator", tgt))
            elif a == "trip_load" and tgt not in lidx:
                problem(i, _unknown("load", tgt))
            elif a == "trip" and tgt not in gidx and tgt not in lidx:
                problem(i, _unknown("generator or load", tgt))
            elif tgt in gidx and a != "trip_load":
                g = case.generators[gidx[tgt]]
                if not g.in_service:
                    problem(i, f"generator {tgt!r} is out of service")
                elif g.machine is None:
                    problem(i, f"generator {tgt!r} has no machine model (it is not simulated as a unit)")
                elif not gen_on.get(tgt, True):
                    problem(i, f"generator {tgt!r} is already tripped")
                gen_on[tgt] = False
            else:
                if not load_on.get(tgt, case.loads[lidx[tgt]].in_service):
                    problem(i, f"load {tgt!r} is out of service or already tripped")
                load_on[tgt] = False
        elif a == "scale_load":
            if tgt not in lidx:
                problem(i, _unknown("load", tgt))
            elif not ev.value >= 0:
                problem(i, f"a load factor must not be negative, got {ev.value:g}")
        elif a in ("step_vref", "step_pref"):
            role = "exciter" if a == "step_vref" else "governor"
            if tgt not in gidx:
                problem(i, _unknown("generator", tgt))
            elif getattr(case.generators[gidx[tgt]], role) is None:
                problem(i, f"generator {tgt!r} has no {role} model (nothing to step)")
            elif not gen_on.get(tgt, case.generators[gidx[tgt]].in_service):
                problem(i, f"generator {tgt!r} is not in service")
        if had_fault and not active:
            out.t_clear = ev.t
    out.clearing = first_clearing(events)[1]
    bn = [b.name for b in case.branches]
    out.uncleared = [f"the fault at bus {k[1]}" if k[0] == "bus" else f"the fault along branch {bn[k[1]]!r}"
                     for k in active]
    if out.uncleared:
        out.t_clear = None
    elif first is None:
        out.t_clear = out.t_first          # no fault: the disturbance instant starts the window
    return out


class _Ends:
    """Breaker state (from, to) of the branches a sequence touches; the others as the
    case has them."""

    def __init__(self, case, touched):
        self.case = case
        self.state = {k: [case.branches[k].in_service] * 2 for k in touched}

    def __getitem__(self, k):
        if k not in self.state:
            self.state[k] = [self.case.branches[k].in_service] * 2
        return self.state[k]

    def items(self):
        for k, b in enumerate(self.case.branches):
            yield k, self.state.get(k, [b.in_service] * 2)


def _is_bridge(case, ends, k) -> bool:
    """Whether branch ``k`` (just disconnected) was the only path between its buses in
    the network of connected branches (``ends`` the switching state, ``k`` already off)."""
    import numpy as np
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    idx = case.bus_index()
    on = [j for j, e in ends.items() if all(e)]
    f = np.array([idx[case.branches[j].from_bus] for j in on], np.int64)
    t = np.array([idx[case.branches[j].to_bus] for j in on], np.int64)
    n = len(case.buses)
    g = sp.coo_matrix((np.ones(len(on)), (f, t)), shape=(n, n))
    _, comp = connected_components(g, directed=False)
    b = case.branches[k]
    return bool(comp[idx[b.from_bus]] != comp[idx[b.to_bus]])


def shift_clearing(events: list[Event], clearing: list[int], duration: float) -> list[Event]:
    """The sequence with its clearing events (indices ``clearing``) moved so that they
    come ``duration`` s after the first fault, and every later event moved with them (a
    delayed remote end keeps its delay, a reclosure its dead time); events between the
    fault and the clearing stay where they are."""
    from dataclasses import replace
    t_fault = min(e.t for e in events if e.action in FAULTING)
    t_mark = min(events[i].t for i in clearing)
    d = t_fault + duration - t_mark
    return [replace(e, t=e.t + d) if (e.t >= t_mark - 1e-12 or i in clearing) else e for i, e in enumerate(events)]
