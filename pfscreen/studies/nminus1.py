"""N-1 contingency lists generated from a case (``pfscreen contingencies``).

- ``lines``: every in-service line (``kind: line``; both end buses at or above
  ``kv_min``). ``faults_at="ends"``: two contingencies per line, a bolted fault on the
  line at each end (on the line side of the breakers, so it stays fed from the far end
  until that end opens), cleared by opening the near end after ``clearing`` cycles and
  the remote end after ``remote_clearing`` cycles (default the same). ``"mid"``: one
  fault at the middle of the line, both ends opened after ``clearing`` cycles.
- ``buses``: a bolted fault at every in-service bus that has an in-service branch
  (at or above ``kv_min``), cleared after ``clearing`` cycles without opening anything.
- ``generators``: every in-service unit with a machine model, tripped.

Times: the fault (or the trip) at the case's fault time, clearing times in cycles of
the case's frequency. Elements whose loss islands part of the grid (a line that is a
bridge of the network graph; a unit alone in what would become its island is not
looked for) are kept, marked ``islanding: true`` with a note saying how many buses
they separate; the engine simulates each island that keeps a unit and de-energizes
the others.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from pfscreen.errors import InputError

KINDS = ("lines", "buses", "generators")


@dataclass
class NMinus1:
    entries: list            # contingency-file entries (dicts)
    kind: str
    skipped: dict            # reason -> count
    islanding: int           # entries marked islanding

    def __len__(self):
        return len(self.entries)


def _t(x: float) -> float:
    return float(f"{x:.9g}")


def bridges(nb: int, f: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Which of the edges (f[k], t[k]) of an undirected multigraph on ``nb`` nodes are
    bridges (their removal disconnects their ends); parallel edges never are. Tarjan's
    low-link, iteratively."""
    m = len(f)
    adj_ptr = np.zeros(nb + 1, np.int64)
    np.add.at(adj_ptr, f + 1, 1)
    np.add.at(adj_ptr, t + 1, 1)
    adj_ptr = np.cumsum(adj_ptr)
    adj = np.empty(2 * m, np.int64)
    eid = np.empty(2 * m, np.int64)
    fill = adj_ptr[:-1].copy()
    for k in range(m):
        a, b = f[k], t[k]
        adj[fill[a]], eid[fill[a]] = b, k
        fill[a] += 1
        adj[fill[b]], eid[fill[b]] = a, k
        fill[b] += 1
    disc = np.full(nb, -1, np.int64)
    low = np.zeros(nb, np.int64)
    out = np.zeros(m, bool)
    timer = 0
    for root in range(nb):
        if disc[root] >= 0:
            continue
        disc[root] = low[root] = timer
        timer += 1
        stack = [(root, -1, adj_ptr[root])]
        while stack:
            u, pe, i = stack[-1]
            if i < adj_ptr[u + 1]:
                stack[-1] = (u, pe, i + 1)
                v, e = adj[i], eid[i]
                if e == pe:
                    continue
                if disc[v] < 0:
                    disc[v] = low[v] = timer
                    timer += 1
                    stack.append((v, e, adj_ptr[v]))
                else:
                    low[u] = min(low[u], disc[v])
            else:
                stack.pop()
                if stack:
                    p = stack[-1][0]
                    low[p] = min(low[p], low[u])
                    if low[u] > disc[p]:
                        out[pe] = True
    return out


def _separated(case, on: np.ndarray, k: int) -> tuple[int, int]:
    """(buses, units) cut off by removing branch ``k`` from the in-service branches
    ``on``: the smaller side."""
    idx = case.bus_index()
    n = len(case.buses)
    keep = np.flatnonzero(on)
    keep = keep[keep != k]
    f = np.array([idx[case.branches[j].from_bus] for j in keep], np.int64)
    t = np.array([idx[case.branches[j].to_bus] for j in keep], np.int64)
    _, comp = connected_components(sp.coo_matrix((np.ones(len(keep)), (f, t)), shape=(n, n)), directed=False)
    a = comp[idx[case.branches[k].from_bus]]
    b = comp[idx[case.branches[k].to_bus]]
    side = a if np.sum(comp == a) <= np.sum(comp == b) else b
    buses = int(np.sum(comp == side))
    units = sum(1 for g in case.generators if g.in_service and g.machine is not None and comp[idx[g.bus]] == side)
    return buses, units


def generate(case, kind: str, *, kv_min: float | None = None, clearing: float = 5.0,
             remote_clearing: float | None = None, faults_at: str = "ends") -> NMinus1:
    """The N-1 list of ``kind`` (see the module) as contingency-file entries."""
    if kind not in KINDS:
        raise InputError(f"expected one of {', '.join(KINDS)}, got {kind!r}", None, "--kind")
    if faults_at not in ("ends", "mid"):
        raise InputError(f"expected ends or mid, got {faults_at!r}", None, "--faults-at")
    for name, v in (("--clearing", clearing), ("--remote-clearing", remote_clearing)):
        if v is not None and not (v > 0 and math.isfinite(v)):
            raise InputError(f"must be a positive number of cycles, got {v!r}", None, name)
    remote = clearing if remote_clearing is None else remote_clearing
    cyc = 1.0 / case.freq_hz
    t0 = case.fault_time
    t_near, t_far = _t(t0 + clearing * cyc), _t(t0 + remote * cyc)
    kv = {b.id: b.base_kv for b in case.buses}
    label = {b.id: b.key for b in case.buses}
    skipped: dict[str, int] = {}
    entries = []
    n_isl = 0

    def skip(why):
        skipped[why] = skipped.get(why, 0) + 1

    def kv_ok(*buses):
        if kv_min is None:
            return True
        return all(kv[b] >= kv_min for b in buses)

    if kind == "lines":
        on = np.array([b.in_service for b in case.branches], bool)
        idx = case.bus_index()
        ks = np.flatnonzero(on)
        f = np.array([idx[case.branches[k].from_bus] for k in ks], np.int64)
        t = np.array([idx[case.branches[k].to_bus] for k in ks], np.int64)
        is_bridge = np.zeros(len(case.branches), bool)
        is_bridge[ks] = bridges(len(case.buses), f, t)
        for k, br in enumerate(case.branches):
            if br.kind != "line":
                continue
            if not br.in_service:
                skip("out of service")
                continue
            if not kv_ok(br.from_bus, br.to_bus):
                skip(f"below {kv_min:g} kV")
                continue
            extra = {}
            if is_bridge[k]:
                nbus, nunit = _separated(case, on, k)
                extra = {"islanding": True, "note": f"its loss separates {nbus} bus(es) with {nunit} unit(s)"}
                n_isl += 1 if faults_at == "mid" else 2
            a, b = label[br.from_bus], label[br.to_bus]
            if faults_at == "mid":
                entries.append({"name": f"{br.name}@mid", **extra, "events": [
                    {"t": t0, "fault": {"branch": br.name, "at": 0.5}},
                    {"t": t_near, "open": [br.name], "clearing": True}]})
                continue
            for near, far in ((a, b), (b, a)):
                ev = [{"t": t0, "fault": {"branch": br.name, "end": near}}]
                if t_far == t_near:
                    ev.append({"t": t_near, "open": [br.name], "clearing": True})
                else:
                    ev.append({"t": t_near, "open": [{"branch": br.name, "end": near}], "clearing": True})
                    ev.append({"t": t_far, "open": [{"branch": br.name, "end": far}]})
                entries.append({"name": f"{br.name}@{near}", **extra, "events": ev})
    elif kind == "buses":
        connected = set()
        for br in case.branches:
            if br.in_service:
                connected.update((br.from_bus, br.to_bus))
        for bus in case.buses:
            if bus.kind == "isolated" or bus.id not in connected:
                skip("isolated")
                continue
            if not kv_ok(bus.id):
                skip(f"below {kv_min:g} kV")
                continue
            entries.append({"name": f"bus{bus.key}", "events": [
                {"t": t0, "fault": {"bus": bus.key}},
                {"t": t_near, "clear_fault": True, "clearing": True}]})
    else:
        for g in case.generators:
            if not g.in_service:
                skip("out of service")
                continue
            if g.machine is None:
                skip("no machine model")
                continue
            if not kv_ok(g.bus):
                skip(f"below {kv_min:g} kV")
                continue
            entries.append({"name": f"trip-{g.name}", "events": [{"t": t0, "trip_generator": g.name}]})
    return NMinus1(entries, kind, skipped, n_isl)


_PLAIN = re.compile(r"[A-Za-z_][A-Za-z0-9_.@+-]*\Z")
_RESERVED = {"true", "false", "yes", "no", "on", "off", "null", "y", "n"}


def _flow(obj) -> str:
    """YAML flow text of the small structures of a contingency entry (what
    ``yaml.safe_dump(..., default_flow_style=True)`` writes, but fast: a list holds
    thousands of entries)."""
    if isinstance(obj, bool):
        return "true" if obj else "false"
    if isinstance(obj, int):
        return repr(obj)
    if isinstance(obj, float):
        if not math.isfinite(obj):
            return ".nan" if obj != obj else (".inf" if obj > 0 else "-.inf")
        r = repr(obj)
        if "e" in r and "." not in r:            # YAML 1.1 floats need a dot: 1e-05 -> 1.0e-05
            r = r.replace("e", ".0e")
        return r
    if isinstance(obj, str):
        if _PLAIN.match(obj) and obj.lower() not in _RESERVED:
            return obj
        return "'" + obj.replace("'", "''") + "'"
    if isinstance(obj, dict):
        return "{" + ", ".join(f"{_flow(k)}: {_flow(v)}" for k, v in obj.items()) + "}"
    if isinstance(obj, (list, tuple)):
        return "[" + ", ".join(_flow(v) for v in obj) + "]"
    raise TypeError(f"cannot write {type(obj).__name__}")


def to_yaml(n1: NMinus1, criteria, comment: str = "") -> str:
    """The list as a contingency file, with the security criteria it is judged by
    written out (``criteria``: a ``studies.criteria.Criteria``), one line per event."""
    flow = _flow
    head = "".join(f"# {line}\n" for line in comment.splitlines()) if comment else ""
    out = [head + f"description: {flow(f'N-1 {n1.kind}: {len(n1)} contingencies')}", "criteria:"]
    for sec, vals in criteria.as_dict().items():
        out.append(f"  {sec}: {flow({k: v for k, v in vals.items() if v is not None})}")
    out.append("contingencies:")
    for e in n1.entries:
        out.append(f"  - name: {flow(e['name'])}")
        for k in ("islanding", "note"):
            if k in e:
                out.append(f"    {k}: {flow(e[k])}")
        out.append("    events:")
        out += [f"      - {flow(ev)}" for ev in e["events"]]
    return "\n".join(out) + "\n"
