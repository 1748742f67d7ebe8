"""Contingency files: the credible contingencies to screen.

Schema (docs/contingency-format.md)::

    defaults:                 # apply to every entry that does not set the field
      duration: 0.24          # s
      threshold: 0.02         # P̄ of Eq. 7 (optional)
      x: 1.0e-4               # fault shunt reactance, pu (optional, else the case's)
    criteria:                 # transient security criteria (optional; studies/criteria.py)
      stability: {rule: coi}
    contingencies:
      - {name: bus4, bus: 4, threshold: 0.0183}
      - {buses: 4-9}          # compact form: one fault per bus, named bus4 ... bus9
      - {buses: [5, 7], duration: 0.1, name: "short{bus}"}
      - name: F7-L7-5         # a timed event list
        events:
          - {t: 1.0, fault: {branch: "7-5", end: "7"}}
          - {t: 1.0833, open: [{branch: "7-5", end: "7"}], clearing: true}
          - {t: 1.1, open: [{branch: "7-5", end: "5"}]}

Names must be unique; buses and elements must exist in the case, and an event list
must make sense on it (checked by ``check_against``, which names the contingency, the
event and its line).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import yaml

from pfscreen import limits
from pfscreen.case.model import Case
from pfscreen.engine.events import Event
from pfscreen.io.cases import resolve
from pfscreen.errors import InputError
from pfscreen.io.yamlio import Doc, Fields, read_yaml
from pfscreen.studies.criteria import RULES, SECTIONS, Criteria, spec

NO_BUS = -1                       # Contingency.bus of an event list without a bus fault


@dataclass(frozen=True)
class Contingency:
    """One contingency: a bus fault of the paper's study (``bus``, ``duration``) or a
    timed event list (``events``: engine Events, times in s from the start of the run;
    a fault's x of NaN stands for the case's default). ``clearing``: the indices of the
    events marked as clearing (empty: the first events that act on the first fault);
    ``duration``: for an event list, from the first fault to its clearing events."""
    name: str
    bus: int
    duration: float               # s
    threshold: float | None = None  # P̄
    x: float | None = None        # pu
    path: str = ""                # field path in the file, for messages
    events: tuple[Event, ...] | None = None
    event_paths: tuple[str, ...] = ()
    clearing: tuple[int, ...] = ()
    criteria: Criteria = field(default_factory=Criteria)
    islanding: bool = False       # marked by `pfscreen contingencies`: its loss splits the grid
    note: str = ""
    judge: bool = False           # the file states criteria: they decide the outcome (and P̄ defaults to M̄)

    @property
    def kind(self) -> str:
        return "bus_fault" if self.events is None else "events"

    def sequence(self, case: Case, index=None) -> list[Event]:
        """The engine events of this contingency on ``case`` (``index``: a
        ``sequence.CaseIndex`` of it, to look names up faster)."""
        if self.events is None:
            from pfscreen.studies.simulate import Fault
            return Fault(self.bus, self.duration, x=self.x).events(case)
        x0 = self.x if self.x is not None else case.fault_x
        out = []
        for e in self.events:
            if e.action in ("fault", "line_fault") and e.x != e.x:
                e = replace(e, x=x0)
            if e.action == "line_fault" and e.at != e.at:     # given by the end: at the from (0) or to (1) end
                e = replace(e, at=_end_position(case, e, index))
            out.append(e)
        return out

    def clearing_events(self, case: Case) -> list[int]:
        """Indices (in ``sequence(case)``) of the events whose time a CCT search moves."""
        if self.events is None:
            return [1]
        if self.clearing:
            return list(self.clearing)
        from pfscreen.studies.sequence import replay
        return replay(case, self.sequence(case)).clearing

    def describe(self) -> str:
        """One line: what happens when."""
        if self.events is None:
            return f"fault at bus {self.bus} for {self.duration:g} s"
        return "; ".join(_describe(e) for e in self.events)


def _end_position(case: Case, e: Event, index=None) -> float:
    """0 or 1: the end of the faulted branch named by ``e.end`` (NaN: no such end, which
    the sequence check reports)."""
    from pfscreen.studies.sequence import CaseIndex
    ix = index if index is not None and index.case is case else CaseIndex(case)
    k = ix.bidx.get(str(e.target))
    if k is None:
        return math.nan
    names = ix.end_names(k)
    if e.end in ("from", "to"):
        return 0.0 if e.end == "from" else 1.0
    return float(names.index(str(e.end))) if str(e.end) in names else math.nan


def _describe(e: Event) -> str:
    what = {"fault": f"fault at bus {e.target}", "clear_fault": f"clear the fault at bus {e.target}",
            "line_fault": f"fault on {e.target} at " + (f"end {e.end}" if e.at != e.at else f"{e.at:g}"), "clear_line_fault": f"clear the fault on {e.target}",
            "open": f"open {e.target}", "close": f"close {e.target}", "trip_generator": f"trip unit {e.target}",
            "trip_load": f"trip load {e.target}", "trip": f"trip {e.target}",
            "scale_load": f"load {e.target} × {e.value:g}", "step_vref": f"step Vref of {e.target} by {e.value:g}",
            "step_pref": f"step Pref of {e.target} by {e.value:g}"}[e.action]
    if e.action in ("open", "close") and e.end is not None:
        what += f" (end {e.end})"
    return f"{e.t:g} s {what}"


CALIBRATE_HINT = (": set 'threshold' per contingency or in 'defaults', or calibrate them at the base load with "
                  "screen --calibrate-thresholds")


@dataclass(frozen=True)
class ContingencySet:
    items: tuple[Contingency, ...]
    text: str = ""
    file: str = ""
    _doc: Doc | None = None
    criteria: Criteria = field(default_factory=Criteria)    # the file's criteria (before per-entry overrides)

    def __len__(self):
        return len(self.items)

    def __iter__(self):
        return iter(self.items)

    def _error(self, path: str, msg: str) -> InputError:
        if self._doc is not None:
            return self._doc.error(path, msg)
        return InputError(msg, self.file, path)

    def check_against(self, case: Case) -> list[str]:
        """Every fault bus must exist in ``case`` and every event list must make sense on
        it (unknown elements, time order, opening what is open, ...: an InputError naming
        the contingency, the event and its line). Returns warnings: faults never cleared
        (allowed: such a run is reported as incomplete, never stable)."""
        from pfscreen.studies.sequence import CaseIndex, replay
        buses = case.bus_index()
        index = CaseIndex(case)
        warnings = []
        for c in self.items:
            if c.events is None:
                if c.bus not in buses:
                    raise self._error(c.path, f"unknown bus {c.bus} (case {case.name!r} has buses {case.bus_ids})")
                continue
            rp = replay(case, c.sequence(case, index), index)
            if rp.problems:
                i, msg = rp.problems[0]
                raise self._error(c.event_paths[i], f"{c.name}, event {_event_no(c, i)} (t = {c.events[i].t:g} s): "
                                                    f"{msg}")
            if rp.uncleared:
                warnings.append(f"{c.name}: {', '.join(rp.uncleared)} is never cleared (the run will be reported "
                                "incomplete)")
        return warnings

    def require_thresholds(self, hint: str = CALIBRATE_HINT) -> None:
        """The optimizer and the sweep need every P̄_i: an InputError naming the first
        contingency without one (at its line) and, in ``hint``, how to get them."""
        missing = [c for c in self.items if c.threshold is None]
        if missing:
            more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
            raise self._error(missing[0].path, f"no threshold for {missing[0].name}{more}{hint}")

    def span(self, case: Case) -> float:
        """How long past ``case``'s fault time the longest disturbance lasts, s: a bus
        fault's duration, an event list's clearing or last event. With the metric window it
        makes the longest run, which ``limits.check_case`` bounds."""
        return max([c.duration for c in self.items]
                   + [max(e.t for e in c.events) - case.fault_time for c in self.items if c.events], default=0.0)

    def with_durations(self, durations) -> "ContingencySet":
        return replace(self, items=tuple(replace(c, duration=float(d)) for c, d in zip(self.items, durations)))


def load_contingencies(name_or_path: str | Path) -> ContingencySet:
    path = resolve(str(name_or_path))
    return parse_contingencies(read_yaml(path))


def _event_no(c: Contingency, i: int) -> str:
    """The 1-based number of the event entry holding action ``i`` (``events[k]``)."""
    p = c.event_paths[i]
    k = p.split(".events[", 1)[1].split("]", 1)[0] if ".events[" in p else str(i)
    return str(int(k) + 1)


def parse_contingencies(doc: Doc) -> ContingencySet:
    top = Fields(doc, doc.data, "")
    top.string("description", "")
    file_judge = top.has("criteria")
    file_criteria = _criteria(doc, top.raw("criteria"), "criteria", Criteria()) if file_judge else Criteria()
    top.raw("criteria", None)
    defaults = {}
    if top.has("defaults"):
        d = Fields(doc, top.raw("defaults"), "defaults")
        if d.has("duration"):
            defaults["duration"] = d.num("duration", positive=True)
        if d.has("threshold"):
            defaults["threshold"] = d.num("threshold", positive=True)
        if d.has("x"):
            defaults["x"] = d.num("x", positive=True)
        d.done()
    raw_items = top.items("contingencies")
    if not raw_items:
        raise doc.error("contingencies", "no contingencies listed")
    top.done()
    items: list[Contingency] = []
    names: dict[str, str] = {}
    for i, raw in enumerate(raw_items):
        path = f"contingencies[{i}]"
        f = Fields(doc, raw, path)
        if f.has("events"):
            c = _event_entry(doc, f, path, defaults, file_criteria, file_judge)
            if c.name in names:
                raise doc.error(f.sub("name"), f"duplicate contingency name {c.name!r} (also {names[c.name]})")
            if len(items) + 1 > limits.MAX_CONTINGENCIES:
                raise doc.error(path, f"more than {limits.MAX_CONTINGENCIES} contingencies in one file (the limit)")
            names[c.name] = path
            items.append(c)
            continue
        judge = file_judge or f.has("criteria")
        crit = _criteria(doc, f.raw("criteria"), f.sub("criteria"), file_criteria) if f.has("criteria") \
            else file_criteria
        f.raw("criteria", None)
        if f.has("buses") and f.has("bus"):
            raise doc.error(path, "give either bus or buses, not both")
        if f.has("buses"):
            buses = _bus_list(doc, f.raw("buses"), f.sub("buses"))
            pattern = f.string("name", "bus{bus}")
            if len(buses) > 1 and "{bus}" not in pattern:
                raise doc.error(f.sub("name"), "a name for several buses must contain {bus}")
            bus_path = f.sub("buses")
        else:
            buses = [f.integer("bus")]
            pattern = f.string("name", f"bus{buses[0]}")
            bus_path = f.sub("bus")
        if f.has("duration"):
            dur = f.num("duration", positive=True)
        elif "duration" in defaults:
            dur = defaults["duration"]
        else:
            raise doc.error(f.sub("duration"), "missing required field (no duration here or in defaults)")
        thr = f.num("threshold", positive=True) if f.has("threshold") else defaults.get("threshold")
        x = f.num("x", positive=True) if f.has("x") else defaults.get("x")
        f.done()
        if len(items) + len(buses) > limits.MAX_CONTINGENCIES:
            raise doc.error(path, f"more than {limits.MAX_CONTINGENCIES} contingencies in one file (the limit)")
        for b in buses:
            name = pattern.replace("{bus}", str(b))
            if name in names:
                raise doc.error(f.sub("name") if f.has("name") else path,
                                f"duplicate contingency name {name!r} (also {names[name]})")
            names[name] = path
            items.append(Contingency(name, b, dur, thr, x, bus_path, criteria=crit, judge=judge))
    return ContingencySet(tuple(items), doc.text, doc.file, doc, file_criteria)


EVENT_KEYS = ("t", "fault", "clear_fault", "open", "close", "trip_generator", "trip_load", "scale_load",
              "step_vref", "step_pref", "clearing")


def _event_entry(doc: Doc, f: Fields, path: str, defaults: dict, file_criteria: Criteria,
                 file_judge: bool) -> Contingency:
    """One contingency given as a timed event list."""
    for k in ("bus", "buses", "duration"):
        if f.has(k):
            raise doc.error(f.sub(k), f"give either events or {k}, not both (an event list says when each fault "
                                      "starts and ends)")
    name = f.string("name")
    thr = f.num("threshold", positive=True) if f.has("threshold") else defaults.get("threshold")
    x = f.num("x", positive=True) if f.has("x") else defaults.get("x")
    judge = file_judge or f.has("criteria")
    crit = _criteria(doc, f.raw("criteria"), f.sub("criteria"), file_criteria) if f.has("criteria") \
        else file_criteria
    f.raw("criteria", None)
    islanding = f.raw("islanding", False)
    if not isinstance(islanding, bool):
        raise doc.error(f.sub("islanding"), f"expected true or false, got {islanding!r}")
    note = f.string("note", "")
    raw_events = f.items("events")
    f.done()
    if not raw_events:
        raise doc.error(f.sub("events"), "no events listed")
    events: list[Event] = []
    paths: list[str] = []
    clearing: list[int] = []
    active: dict = {}                     # fault key -> action kind, to expand clear_fault: true
    prev_t = None
    for k, raw in enumerate(raw_events):
        ep = f"{f.sub('events')}[{k}]"
        e = Fields(doc, raw, ep)
        t = e.num("t", nonneg=True)
        if t > limits.MAX_TIME:
            raise doc.error(e.sub("t"), f"at most {limits.MAX_TIME:g} s")
        if prev_t is not None and t < prev_t:
            raise doc.error(e.sub("t"), f"{name}, event {k + 1}: t = {t:g} s is before the previous event "
                                        f"(t = {prev_t:g} s); list the events in time order")
        prev_t = t
        mark = e.raw("clearing", False)
        if not isinstance(mark, bool):
            raise doc.error(e.sub("clearing"), f"expected true or false, got {mark!r}")
        n0 = len(events)
        acts = [key for key in EVENT_KEYS[1:-1] if e.has(key)]
        if set(raw) - set(EVENT_KEYS):
            for key in EVENT_KEYS:
                e.raw(key, None)
            e.done()                      # names the unknown key
        if not acts:
            raise doc.error(ep, f"{name}, event {k + 1}: no action (one of {', '.join(EVENT_KEYS[1:-1])})")

        def add(ev, p):
            events.append(ev)
            paths.append(p)

        if e.has("clear_fault"):
            for ev, p in _clears(doc, e, name, k, t, active):
                add(ev, p)
        for key in ("open", "close"):
            if e.has(key):
                for j, (br, end) in enumerate(_branch_list(doc, e.raw(key), e.sub(key))):
                    add(Event(t, key, br, end=end), f"{e.sub(key)}[{j}]")
        if e.has("fault"):
            ev = _fault(doc, e.raw("fault"), e.sub("fault"), t, name, k)
            active[("bus", ev.target) if ev.action == "fault" else ("line", ev.target)] = ev.action
            add(ev, e.sub("fault"))
        for key, action in (("trip_generator", "trip_generator"), ("trip_load", "trip_load")):
            if e.has(key):
                for j, nm in enumerate(_names(doc, e.raw(key), e.sub(key))):
                    add(Event(t, action, nm), f"{e.sub(key)}[{j}]")
        for key in ("scale_load", "step_vref", "step_pref"):
            if e.has(key):
                for nm, val, p in _name_values(doc, e.raw(key), e.sub(key), key):
                    add(Event(t, key, nm, value=val), p)
        e.done()
        if mark:
            clearing.extend(range(n0, len(events)))
        if len(events) > limits.MAX_EVENTS:
            raise doc.error(ep, f"more than {limits.MAX_EVENTS} actions in one contingency (the limit)")
    from pfscreen.studies.sequence import first_clearing
    i_fault, marks = first_clearing(events)
    t_fault = events[i_fault].t if i_fault is not None else None
    if clearing:
        marks = clearing
        if t_fault is None or events[clearing[0]].t <= t_fault:
            raise doc.error(paths[clearing[0]], f"{name}: the events marked clearing must come after a fault")
    duration = round(events[marks[0]].t - t_fault, 9) if (t_fault is not None and marks) else 0.0
    first = events[i_fault] if i_fault is not None else None
    where = None if first is None else (first.target if first.action == "fault" else first.end)
    bus = int(where) if where is not None and str(where).lstrip("-").isdigit() else NO_BUS
    return Contingency(name, bus, duration, thr, x, path, tuple(events), tuple(paths), tuple(clearing), crit,
                       islanding, note, judge)


def _fault(doc: Doc, raw, path: str, t: float, name: str, k: int) -> Event:
    """``fault: BUS``, ``{bus: B, r:, x:}`` or ``{branch: NAME, at: F | end: BUS, r:, x:}``."""
    if not isinstance(raw, dict):
        if isinstance(raw, bool) or not isinstance(raw, (str, int)):
            raise doc.error(path, "expected a bus, or a mapping with bus or branch")
        return Event(t, "fault", str(raw), x=math.nan)
    f = Fields(doc, raw, path)
    r = f.num("r", 0.0, nonneg=True)
    x = f.num("x", math.nan)
    if x == x and complex(r, x) == 0:
        raise doc.error(f.sub("x"), "a fault needs r + jx ≠ 0 (use a small x, e.g. 1e-4, for a bolted fault)")
    if f.has("bus") == f.has("branch"):
        raise doc.error(path, f"{name}, event {k + 1}: a fault needs either bus or branch")
    if f.has("bus"):
        bus = f.string("bus")
        f.done()
        return Event(t, "fault", bus, r=r, x=x)
    br = f.string("branch")
    if f.has("at") and f.has("end"):
        raise doc.error(f.sub("end"), "give either at (a fraction of the line) or end (a bus), not both")
    if f.has("end"):
        end = f.string("end")
        f.done()
        return Event(t, "line_fault", br, r=r, x=x, at=math.nan, end=end)
    at = f.num("at")
    if not 0.0 <= at <= 1.0:
        raise doc.error(f.sub("at"), f"the fault position is a fraction of the line from its from end (0 to 1), "
                                     f"got {at:g}")
    f.done()
    return Event(t, "line_fault", br, r=r, x=x, at=at)


def _clears(doc: Doc, e: Fields, name: str, k: int, t: float, active: dict):
    """``clear_fault: true`` (every fault on), a bus, ``{branch: NAME}`` or a list."""
    raw = e.raw("clear_fault")
    path = e.sub("clear_fault")
    if raw is True:
        if not active:
            raise doc.error(path, f"{name}, event {k + 1}: no fault to clear")
        out = [(Event(t, "clear_fault" if kind == "bus" else "clear_line_fault", tgt), path)
               for (kind, tgt) in active]
        active.clear()
        return out
    items = raw if isinstance(raw, list) else [raw]
    out = []
    for j, it in enumerate(items):
        p = f"{path}[{j}]" if isinstance(raw, list) else path
        if isinstance(it, dict):
            g = Fields(doc, it, p)
            if g.has("bus") == g.has("branch"):
                raise doc.error(p, "give bus or branch")
            key = ("bus", g.string("bus")) if g.has("bus") else ("line", g.string("branch"))
            g.done()
        elif isinstance(it, (str, int)) and not isinstance(it, bool):
            key = ("bus", str(it))
        else:
            raise doc.error(p, "expected true, a bus, {branch: NAME} or a list of them")
        active.pop(key, None)
        out.append((Event(t, "clear_fault" if key[0] == "bus" else "clear_line_fault", key[1]), p))
    return out


def _branch_list(doc: Doc, raw, path: str) -> list[tuple[str, str | None]]:
    items = raw if isinstance(raw, list) else [raw]
    out = []
    for j, it in enumerate(items):
        p = f"{path}[{j}]" if isinstance(raw, list) else path
        if isinstance(it, dict):
            g = Fields(doc, it, p)
            br = g.string("branch")
            end = g.string("end") if g.has("end") else None
            g.done()
            out.append((br, end))
        elif isinstance(it, (str, int)) and not isinstance(it, bool):
            out.append((str(it), None))
        else:
            raise doc.error(p, "expected a branch name or {branch: NAME, end: BUS}")
    if not out:
        raise doc.error(path, "empty list")
    return out


def _names(doc: Doc, raw, path: str) -> list[str]:
    items = raw if isinstance(raw, list) else [raw]
    for j, it in enumerate(items):
        if isinstance(it, bool) or not isinstance(it, (str, int)):
            raise doc.error(f"{path}[{j}]" if isinstance(raw, list) else path, "expected a name")
    if not items:
        raise doc.error(path, "empty list")
    return [str(it) for it in items]


def _name_values(doc: Doc, raw, path: str, key: str):
    if not isinstance(raw, dict) or not raw:
        what = "load: factor" if key == "scale_load" else "generator: step"
        raise doc.error(path, f"expected a mapping {{{what}, ...}}")
    g = Fields(doc, raw, path)
    out = []
    for nm in list(raw):
        v = g.num(nm, nonneg=key == "scale_load")
        out.append((str(nm), v, g.sub(str(nm))))
    g.done()
    return out


def _criteria(doc: Doc, raw, path: str, base: Criteria) -> Criteria:
    """A ``criteria:`` mapping applied over ``base``."""
    f = Fields(doc, raw, path)
    over = {}
    for sec in SECTIONS:
        if not f.has(sec):
            f.raw(sec, None)
            continue
        g = Fields(doc, f.raw(sec), f.sub(sec))
        vals = {}
        for key, (typ, _default) in spec(sec).items():
            if not g.has(key):
                g.raw(key, None)
                continue
            t = str(typ)
            if t == "bool":
                v = g.raw(key)
                if not isinstance(v, bool):
                    raise doc.error(g.sub(key), f"expected true or false, got {v!r}")
            elif t == "str":
                v = g.string(key, choices=RULES if key == "rule" else ("load", "all"))
            else:
                v = g.num(key, positive=key not in ("start_after_s",), nonneg=True)
            vals[key] = v
        g.done()
        over[sec] = vals
    f.done()
    c = base.merged(over)
    v = c.voltage
    if not v.dip_pu < v.recover_pu:
        raise doc.error(f.sub("voltage"), f"dip_pu ({v.dip_pu:g}) must be below recover_pu ({v.recover_pu:g})")
    if not c.damping.f_min_hz < c.damping.f_max_hz:
        raise doc.error(f.sub("damping"), "f_min_hz must be below f_max_hz")
    return c


def _bus_list(doc: Doc, raw, path: str) -> list[int]:
    if isinstance(raw, list):
        if not raw or not all(isinstance(b, int) and not isinstance(b, bool) for b in raw):
            raise doc.error(path, "expected a list of bus numbers")
        if any(abs(b) > limits.MAX_INTEGER for b in raw):
            raise doc.error(path, "bus number out of range")
        return list(raw)
    if isinstance(raw, str) and "-" in raw:
        a, _, b = raw.partition("-")
        try:
            lo, hi = int(a), int(b)
        except ValueError:
            raise doc.error(path, f"expected a range like 4-9, got {raw!r}") from None
        if hi < lo:
            raise doc.error(path, f"empty range {raw!r}")
        if hi - lo >= limits.MAX_CONTINGENCIES:
            raise doc.error(path, f"the range {raw!r} holds more than {limits.MAX_CONTINGENCIES} buses (the limit "
                                  "of faults per file)")
        if max(abs(lo), abs(hi)) > limits.MAX_INTEGER:
            raise doc.error(path, f"bus number out of range in {raw!r}")
        return list(range(lo, hi + 1))
    if isinstance(raw, int) and not isinstance(raw, bool):
        if abs(raw) > limits.MAX_INTEGER:
            raise doc.error(path, "bus number out of range")
        return [raw]
    raise doc.error(path, f"expected a range like 4-9 or a list of buses, got {raw!r}")


def _event_entry_out(e: Event, clearing: bool) -> dict:
    """One engine Event as a file entry (one action per entry)."""
    out: dict = {"t": e.t}
    a = e.action
    imp = {k: v for k, v in (("r", e.r), ("x", e.x)) if v == v and (k == "x" or v)}
    if a == "fault":
        out["fault"] = {"bus": str(e.target), **imp}
    elif a == "line_fault":
        where = {"end": str(e.end)} if e.at != e.at else {"at": e.at}
        out["fault"] = {"branch": e.target, **where, **imp}
    elif a in ("clear_fault", "clear_line_fault"):
        out["clear_fault"] = str(e.target) if a == "clear_fault" else {"branch": e.target}
    elif a in ("open", "close"):
        out[a] = [e.target if e.end is None else {"branch": e.target, "end": str(e.end)}]
    elif a in ("trip_generator", "trip_load"):
        out[a] = [e.target]
    else:
        out[a] = {e.target: e.value}
    if clearing:
        out["clearing"] = True
    return out


def write_contingencies(path: str | Path, cset: ContingencySet, thresholds=None, comment: str = "", *,
                        overwrite: bool = True) -> None:
    """Write a contingency file (explicit entries), e.g. with calibrated thresholds,
    atomically (``overwrite=False``: refuse an existing file)."""
    from pfscreen.store.files import write_text_atomic
    entries = []
    for k, c in enumerate(cset.items):
        e = {"name": c.name} if c.events is not None else {"name": c.name, "bus": c.bus, "duration": c.duration}
        thr = thresholds[k] if thresholds is not None else c.threshold
        if thr is not None and math.isfinite(thr):
            e["threshold"] = float(f"{thr:.6g}")
        if c.x is not None:
            e["x"] = c.x
        if c.criteria != cset.criteria:
            e["criteria"] = c.criteria.as_dict()
        if c.events is not None:
            if c.islanding:
                e["islanding"] = True
            if c.note:
                e["note"] = c.note
            e["events"] = [_event_entry_out(ev, i in c.clearing) for i, ev in enumerate(c.events)]
        entries.append(e)
    head = "".join(f"# {line}\n" for line in comment.splitlines()) if comment else ""
    doc = {"criteria": cset.criteria.as_dict()} if any(c.judge for c in cset.items) else {}
    doc["contingencies"] = entries
    body = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)
    write_text_atomic(path, head + body, overwrite=overwrite, what="fault file")
