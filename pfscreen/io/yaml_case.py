"""pfscreen's YAML case format → the case model (schema in docs/case-format.md).

Units in the file: loads, shunts and dispatch in MW / Mvar (at 1 pu voltage for the
current and admittance parts of a load and for shunts), or any of them in pu on the
system base with the ``_pu`` form of the key (``p_pu`` for ``p_mw``); impedances in pu
on the system base; device parameters by the model's own names, in per unit on the
generator's ``mva`` base (default the system base), times in s. Every field is checked;
an unknown field is an error (a typo is never a silently used default).

A document with a top-level ``psse`` key is a PSS/E overlay (a RAW and DYR files plus
what they lack); it is read by :mod:`pfscreen.io.psse_overlay`.
"""

from __future__ import annotations

import math
from pathlib import Path

from pfscreen.case.model import (Branch, Bus, Case, Device, Dropped, Generator, Load, LoadModel, MetricOptions,
                                 Monitor, Shunt)
from pfscreen.errors import InputError
from pfscreen.io.yamlio import Doc, Fields
from pfscreen.models import registry

BUS_TYPES = ("pq", "pv", "slack", "isolated")
INIT_POLICIES = ("error", "extend")


def parse_case(doc: Doc, options=None) -> Case:
    """The Case of a YAML document. ``options`` (a ``pfscreen.io.cases.CaseOptions``)
    are the command line's case options; they override the file's settings."""
    if isinstance(doc.data, dict) and "psse" in doc.data:
        from pfscreen.io.psse_overlay import parse_overlay
        return parse_overlay(doc, options)[0]
    if options is not None:
        options.check_yaml(doc.file)
    top = Fields(doc, doc.data, "")
    name = top.string("name", Path(doc.file).stem)
    description = top.string("description", "")
    system = Fields(doc, top.raw("system", {}), "system")
    base = system.num("base_mva", 100.0, positive=True)
    freq = system.num("frequency_hz", 60.0, positive=True)
    system.done()

    buses: list[Bus] = []
    seen_bus: set[int] = set()
    blist = top.items("buses")
    if not blist:
        raise doc.error("buses", "the case has no buses")
    for i, raw in enumerate(blist):
        f = Fields(doc, raw, f"buses[{i}]")
        bid = f.integer("id")
        if bid in seen_bus:
            raise doc.error(f.sub("id"), f"duplicate bus id {bid}")
        buses.append(Bus(bid, f.string("name", f"Bus {bid}"), f.num("base_kv", 0.0, nonneg=True),
                         kind=f.string("type", "pq", BUS_TYPES),
                         vm=f.num("vm", 1.0, positive=True), va_deg=f.num("va_deg", 0.0),
                         area=f.integer("area", 1), zone=f.integer("zone", 1), owner=f.integer("owner", 1),
                         label=f.string("label", "")))
        f.done()
        seen_bus.add(bid)

    def bus_ref(f: Fields, key: str) -> int:
        v = f.integer(key)
        if v not in seen_bus:
            raise doc.error(f.sub(key), f"unknown bus {v}")
        return v

    branches: list[Branch] = []
    bnames: dict[str, int] = {}
    for i, raw in enumerate(top.items("branches", [])):
        f = Fields(doc, raw, f"branches[{i}]")
        fb, tb = bus_ref(f, "from"), bus_ref(f, "to")
        if fb == tb:
            raise doc.error(f.sub("to"), f"branch from bus {fb} to itself")
        kind = f.string("kind", "line", ("line", "transformer", "winding"))
        bname = f.string("name", f"{fb}-{tb}")
        if bname in bnames:
            raise doc.error(f.sub("name"), f"duplicate branch name {bname!r}")
        # a three-winding transformer's star equivalent may have a negative resistance
        r = f.num("r", 0.0) if kind == "winding" else f.num("r", 0.0, nonneg=True)
        x = f.num("x")                                  # x < 0: a series capacitor
        if r == 0.0 and x == 0.0:
            raise doc.error(f.sub("x"), "branch has zero impedance (r = x = 0)")
        br = Branch(bname, fb, tb, r, x, b=f.num("b", 0.0, nonneg=True),
                    g_from=f.num("g_from", 0.0), b_from=f.num("b_from", 0.0),
                    g_to=f.num("g_to", 0.0), b_to=f.num("b_to", 0.0),
                    tap=f.num("tap", 1.0, positive=True), shift_deg=f.num("shift_deg", 0.0),
                    tap_to=f.num("tap_to", 1.0, positive=True), shift_to_deg=f.num("shift_to_deg", 0.0),
                    g_mag=f.num("g_mag", 0.0), b_mag=f.num("b_mag", 0.0), kind=kind,
                    in_service=_status(f), ckt=f.string("ckt", "1"), rate_mva=f.num("rate_mva", 0.0, nonneg=True))
        f.done()
        bnames[bname] = i
        branches.append(br)

    loads: list[Load] = []
    lnames: set[str] = set()
    for i, raw in enumerate(top.items("loads", [])):
        f = Fields(doc, raw, f"loads[{i}]")
        bus = bus_ref(f, "bus")
        lid = f.string("id", "1")
        lname = f.string("name", f"{bus}_{lid}")
        if lname in lnames:
            raise doc.error(f.sub("name"), f"duplicate load name {lname!r} (give each load at a bus its own id)")
        lnames.add(lname)
        scalable = f.raw("scalable", True)
        if not isinstance(scalable, bool):
            raise doc.error(f.sub("scalable"), f"expected true or false, got {scalable!r}")
        loads.append(Load(lname, bus, p=power(f, "p_mw", base), q=power(f, "q_mvar", base),
                          ip=power(f, "ip_mw", base), iq=power(f, "iq_mvar", base),
                          yp=power(f, "yp_mw", base), yq=power(f, "yq_mvar", base),
                          id=lid, in_service=_status(f), scalable=scalable,
                          area=f.integer("area", 1), zone=f.integer("zone", 1)))
        f.done()

    shunts: list[Shunt] = []
    for i, raw in enumerate(top.items("shunts", [])):
        f = Fields(doc, raw, f"shunts[{i}]")
        bus = bus_ref(f, "bus")
        sid = f.string("id", "1")
        shunts.append(Shunt(f.string("name", f"{bus}_{sid}"), bus, g=power(f, "g_mw", base),
                            b=power(f, "b_mvar", base), id=sid, in_service=_status(f),
                            kind=f.string("kind", "fixed", ("fixed", "switched"))))
        f.done()

    gens: list[Generator] = []
    gnames: set[str] = set()
    glist = top.items("generators")
    if not glist:
        raise doc.error("generators", "the case has no generators")
    for i, raw in enumerate(glist):
        gens.append(_generator(doc, raw, f"generators[{i}]", base, bus_ref, bnames, branches, gnames))
    _check_slack(doc, buses, gens)
    _check_machines(doc, gens)
    metric, fault_time, fault_x = study_settings(doc, top)
    lm = load_model_field(doc, top, "load_model")
    policy = top.string("init_limits", "error", INIT_POLICIES)
    dropped = _dropped(doc, top)
    top.done()
    _check_connected(doc, buses, branches, gens)
    case = Case(name, tuple(buses), tuple(branches), tuple(gens), tuple(loads), tuple(shunts), description,
                base, freq, metric, lm, fault_time, fault_x, 1.0, dropped=dropped, init_limits=policy,
                text=doc.text, file=doc.file)
    return options.apply_yaml(case) if options is not None else case


def power(f: Fields, key: str, base: float, default: float | None = 0.0, *, allow_inf: bool = False,
          required: str | None = None) -> float:
    """A power in pu on the system base, given as ``key`` (``p_mw``: MW or Mvar) or as
    its ``_pu`` form (``p_pu``), not both. ``required``: the message when neither is
    given (else ``default``, in MW, applies)."""
    pu = key.rsplit("_", 1)[0] + "_pu"
    if f.has(key) and f.has(pu):
        raise f.doc.error(f.sub(pu), f"give {key} or {pu}, not both")
    if f.has(pu):
        f.raw(key, None)
        return f.num(pu, allow_inf=allow_inf)
    f.raw(pu, None)
    if required is not None and not f.has(key):
        raise f.doc.error(f.sub(key), required)
    return f.num(key, default, allow_inf=allow_inf) / base


def study_settings(doc: Doc, top: Fields) -> tuple[MetricOptions, float, float]:
    """The ``metric`` and ``fault`` blocks: (MetricOptions, fault time, fault x)."""
    metric = MetricOptions()
    if top.has("metric"):
        f = Fields(doc, top.raw("metric"), "metric")
        metric = MetricOptions(f.num("alpha", 1000.0, nonneg=True), f.num("T", 5.0, positive=True),
                               f.num("tau", 5.0, positive=True), f.num("m_bar", 0.1, positive=True))
        f.done()
    else:
        top.raw("metric", None)
    fault_time, fault_x = 1.0, 1e-4
    if top.has("fault"):
        f = Fields(doc, top.raw("fault"), "fault")
        fault_time = f.num("time", 1.0, nonneg=True)
        fault_x = f.num("x", 1e-4, positive=True)
        f.done()
    else:
        top.raw("fault", None)
    return metric, fault_time, fault_x


def load_model_field(doc: Doc, top: Fields, key: str, default: str = "z") -> LoadModel:
    """A load model: the text ``z``, ``i``, ``p``, ``raw`` or ``P/Q`` (``i/z``), or a
    mapping ``{model: i/z, v_low_p: 0.7, v_low_i: 0.5}`` (the thresholds below which the
    constant-power and constant-current parts are simulated as admittances)."""
    if not top.has(key):
        top.raw(key, None)
        return LoadModel.parse(default)
    v = top.raw(key)
    path = top.sub(key)
    f = None
    if isinstance(v, dict):
        f = Fields(doc, v, path)
        text, tpath = f.string("model"), f.sub("model")
    elif isinstance(v, str):
        text, tpath = v, path
    else:
        raise doc.error(path, f"expected a load model such as i/z (or a mapping with model:), got {v!r}")
    try:
        lm = LoadModel.parse(text, tpath)
    except InputError as exc:
        raise doc.error(tpath, exc.message) from None
    if f is not None:
        from dataclasses import replace
        lm = replace(lm, v_low_p=f.num("v_low_p", lm.v_low_p, nonneg=True),
                     v_low_i=f.num("v_low_i", lm.v_low_i, nonneg=True))
        f.done()
    return lm


def _dropped(doc: Doc, top: Fields) -> tuple[Dropped, ...]:
    """``dropped``: what a reader left out of, or netted into, the case (written by
    ``pfscreen convert``; informative: reported by ``info`` and kept in result files)."""
    out = []
    for i, raw in enumerate(top.items("dropped", [])):
        f = Fields(doc, raw, f"dropped[{i}]")
        out.append(Dropped(f.string("model"), f.integer("bus", 0), f.string("id", ""), f.string("source", ""),
                           f.string("treatment")))
        f.done()
    return tuple(out)


def _status(f: Fields) -> bool:
    v = f.raw("in_service", True)
    if not isinstance(v, bool):
        raise f.doc.error(f.sub("in_service"), f"expected true or false, got {v!r}")
    return v


def device(doc: Doc, path: str, raw, role: str, default_model: str | None, mva: float | None = None) -> Device:
    """One device record ``{model: NAME, <param>: value, ...}`` of ``role`` (``mva``: the
    unit's base, for parameters a model also takes in MW)."""
    d = Fields(doc, raw, path)
    model = d.string("model", default_model) if default_model else d.string("model")
    fam = registry.family(model)
    if fam is None or fam.role != role:
        known = [n for n in registry.names() if registry.role_of(n) == role]
        raise doc.error(d.sub("model"), f"unknown {role} model {model!r}; supported: {', '.join(known)}")
    params = device_params(doc, d, fam, skip=("monitored",), mva=mva)
    line = doc.line_of(path)
    return Device(fam.name, params, f"{doc.file}:{line}" if line else doc.file)


def device_params(doc: Doc, d: Fields, fam, skip: tuple = (), mva: float | None = None) -> dict:
    """A family's parameters by name from the mapping ``d`` (every one without a
    default required), checked by the family; other keys are errors."""
    params = {}
    for p in fam.params:
        mw_key = f"{p.name}_mw"
        if fam.name == "tg2" and p.name in ("pmax", "pmin") and mva and d.has(mw_key):
            # the original schema's MW form of the paper governor's limits
            if d.has(p.name):
                raise doc.error(d.sub(mw_key), f"give {p.name} or {mw_key}, not both")
            params[p.name] = d.num(mw_key) / mva
            d.raw(p.name, None)
        elif d.has(p.name) or p.default is None:
            params[p.name] = d.num(p.name, allow_inf=p.allow_inf)
        else:
            d.raw(p.name, None)
    extra = [k for k in d.data if k not in d.seen and k not in skip and not str(k).startswith("x-")]
    for k in extra:
        raise doc.error(d.sub(str(k)), f"not a parameter of {fam.name} (its parameters: {', '.join(fam.param_names)})")
    for pname, msg in fam.validate(params):
        raise doc.error(d.sub(pname), msg)
    return params


def _device(doc: Doc, f: Fields, key: str, role: str, default_model: str | None, mva: float | None = None
            ) -> Device | None:
    if not f.has(key):
        f.raw(key, None)
        return None
    return device(doc, f.sub(key), f.raw(key), role, default_model, mva)


def _generator(doc, raw, path, base, bus_ref, bnames, branches, gnames) -> Generator:
    f = Fields(doc, raw, path)
    name = f.string("name")
    if name in gnames:
        raise doc.error(f.sub("name"), f"duplicate generator name {name!r}")
    gnames.add(name)
    bus = bus_ref(f, "bus")
    kind = f.string("type", choices=("slack", "pv", "pq"))
    v_set = f.num("v_set", 1.0, positive=True)
    need = f"missing required field (a {kind.upper()} generator needs its dispatch)" if kind != "slack" else None
    p_set = power(f, "p_mw", base, required=need)
    mva = f.num("mva", base, positive=True)
    q_set = power(f, "q_mvar", base)
    q_max = power(f, "q_max_mvar", base, math.inf, allow_inf=True)
    q_min = power(f, "q_min_mvar", base, -math.inf, allow_inf=True)
    p_max = power(f, "p_max_mw", base, math.inf, allow_inf=True)
    p_min = power(f, "p_min_mw", base, -math.inf, allow_inf=True)
    reg_bus = bus_ref(f, "reg_bus") if f.has("reg_bus") else f.raw("reg_bus", None)
    machine = _device(doc, f, "machine", "machine", "two_axis")
    exciter = _device(doc, f, "exciter", "exciter", "ieee_dc1")
    if exciter is not None and machine is not None and machine.model == "classical":
        raise doc.error(f.sub("exciter.model"), "a classical machine has constant e'; it takes no exciter")
    governor = _device(doc, f, "governor", "governor", "tg2", mva)
    stabilizer = _device(doc, f, "stabilizer", "stabilizer", None)
    if machine is None and (exciter or governor or stabilizer):
        raise doc.error(f.sub("machine"), "missing required field (the generator has controllers but no machine)")
    # the paper's feedback: a list `feedback`, or (the original schema) `governor.monitored`
    mon_raw = []
    if f.has("feedback"):
        mon_raw = [(f"{f.sub('feedback')}[{j}]", m) for j, m in enumerate(f.items("feedback"))]
    if governor is not None:
        gv = f.raw("governor")
        if isinstance(gv, dict) and gv.get("monitored"):
            if mon_raw:
                raise doc.error(f.sub("feedback"), "give the monitored branches in `feedback` or in "
                                                  "`governor.monitored`, not both")
            mon_raw = [(f"{f.sub('governor')}.monitored[{j}]", m) for j, m in enumerate(gv["monitored"])]
    elif f.has("feedback"):
        raise doc.error(f.sub("feedback"), "the paper's feedback acts on a governor; this generator has none")
    mons = monitors(doc, mon_raw, name, lambda mf: bus_ref(mf, "at_bus"), bnames, branches)
    gid = f.string("id", "1")
    q_share = f.num("q_share", 100.0, positive=True)
    r_source, x_source = f.num("r_source", 0.0), f.num("x_source", 0.0)
    in_service = _status(f)
    f.done()
    return Generator(name, bus, id=gid, kind=kind, p_set=p_set, q_set=q_set, v_set=v_set, reg_bus=reg_bus,
                     q_max=q_max, q_min=q_min, p_max=p_max, p_min=p_min, q_share=q_share, mbase=mva,
                     r_source=r_source, x_source=x_source, in_service=in_service, machine=machine,
                     exciter=exciter, governor=governor, stabilizer=stabilizer, feedback=tuple(mons))


def monitors(doc: Doc, items, gen_name: str, at_bus, bnames: dict, branches) -> list[Monitor]:
    """The feedback entries ``{branch, at_bus, gain}`` of one generator (``items``:
    (path, raw) pairs; ``at_bus(fields)`` reads and checks the bus)."""
    mons, seen = [], set()
    for mpath, rawm in items:
        mf = Fields(doc, rawm, mpath)
        br = mf.string("branch")
        if br not in bnames:
            raise doc.error(mf.sub("branch"), f"unknown branch {br!r}")
        at = at_bus(mf)
        bobj = branches[bnames[br]]
        if at not in (bobj.from_bus, bobj.to_bus):
            raise doc.error(mf.sub("at_bus"), f"bus {at} is not an end of branch {br!r} "
                                              f"({bobj.from_bus}-{bobj.to_bus})")
        if br in seen:
            raise doc.error(mf.sub("branch"), f"branch {br!r} is monitored twice by {gen_name!r}")
        seen.add(br)
        mons.append(Monitor(br, at, mf.num("gain", 0.0)))
        mf.done()
    return mons


def _check_slack(doc: Doc, buses, gens) -> None:
    """One slack generator; several are allowed at one bus (PSS/E's units at the swing
    bus), and at several buses only where each such bus is typed ``slack``."""
    slack = [g for g in gens if g.kind == "slack" and g.in_service]
    at = sorted({g.bus for g in slack})
    typed = {b.id for b in buses if b.kind == "slack"}
    if (not slack and not typed) or (len(at) > 1 and not set(at) <= typed):
        raise doc.error("generators", f"exactly one generator must be the slack (in service), or several units "
                                      f"at one swing bus; found {len(slack)}"
                        + (f" at buses {', '.join(map(str, at))} (a case with several swing buses types each "
                           "`type: slack` in `buses`)" if len(at) > 1 else ""))


def _check_machines(doc: Doc, gens) -> None:
    """Every in-service generator has a machine model, unless none has (a power-flow
    case: it reads, `pfscreen info` solves it, simulating commands refuse it)."""
    bare = [k for k, g in enumerate(gens) if g.in_service and g.machine is None]
    if bare and len(bare) < sum(g.in_service for g in gens):
        raise doc.error(f"generators[{bare[0]}].machine",
                        f"missing required field (every in-service generator needs a machine model; "
                        f"{len(bare)} have none: {', '.join(gens[k].name for k in bare[:5])}"
                        + (" ..." if len(bare) > 5 else "") + ")")


def _check_connected(doc: Doc, buses, branches, gens) -> None:
    """Every bus not typed ``isolated`` is reached through in-service branches from a
    slack bus (one of an in-service slack generator, or typed ``slack``)."""
    live = {b.id for b in buses if b.kind != "isolated"}
    adj: dict[int, set[int]] = {b: set() for b in live}
    for br in branches:
        if br.in_service and br.from_bus in adj and br.to_bus in adj:
            adj[br.from_bus].add(br.to_bus)
            adj[br.to_bus].add(br.from_bus)
    roots = [g.bus for g in gens if g.kind == "slack" and g.in_service] + \
            [b.id for b in buses if b.kind == "slack"]
    seen = {r for r in roots if r in live}
    stack = list(seen)
    while stack:
        for n in adj[stack.pop()]:
            if n not in seen:
                seen.add(n)
                stack.append(n)
    if len(seen) != len(live):
        lost = sorted(live - seen)
        more = f" and {len(lost) - 20} more" if len(lost) > 20 else ""
        raise doc.error("branches", f"the network is not connected: bus(es) {lost[:20]}{more} cannot be reached "
                                    f"from a slack bus ({', '.join(map(str, sorted(set(roots))))}) through in-service "
                                    "branches (a bus left out on purpose is typed `type: isolated`)")
