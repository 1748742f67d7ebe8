"""The case model → pfscreen's YAML case format (the inverse of ``io/yaml_case.py``).

``case_to_yaml(case)`` writes every field the YAML reader knows, so that reading the
text back gives the same Case (:func:`same_case`: equal in every field but the
provenance — the source text, file names and the ``file:line`` of each device record).
Floats are written with ``repr`` (the shortest text that reads back to the same
double), in YAML 1.1's float form (``1.0e-05``, ``.inf``). Powers are written in MW /
Mvar where that value divided by the system base reads back to the same double, and
otherwise in pu (``p_pu``). Fields at the reader's default are left out.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re

from pfscreen.case.model import Case, Device
from pfscreen.errors import InputError

_PLAIN_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_YAML11_WORDS = {"y", "n", "yes", "no", "on", "off", "true", "false", "null"}


def fnum(v) -> str:
    """A number as YAML text that reads back to exactly ``v``."""
    if isinstance(v, bool):
        raise TypeError("a boolean is not a number")
    if isinstance(v, int):
        return str(v)
    v = float(v)
    if math.isnan(v):
        raise ValueError("NaN cannot be written")
    if math.isinf(v):
        return ".inf" if v > 0 else "-.inf"
    r = repr(v)
    if "e" in r:
        mant, exp = r.split("e")
        if "." not in mant:
            mant += ".0"
        if exp[0] not in "+-":
            exp = "+" + exp
        r = f"{mant}e{exp}"
    return r


def fstr(s) -> str:
    """A string as a double-quoted YAML scalar (JSON's escapes are YAML's)."""
    return json.dumps(str(s))


def fkey(k: str) -> str:
    return k if _PLAIN_KEY.fullmatch(k) and k.lower() not in _YAML11_WORDS else fstr(k)


def fval(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return fnum(v)
    return fstr(v)


def flow(items: list[tuple[str, object]]) -> str:
    return "{" + ", ".join(f"{fkey(k)}: {fval(v)}" for k, v in items) + "}"


def _same(v, d) -> bool:
    """``v`` equals the default ``d`` (with the same sign for zeros)."""
    if isinstance(v, float) and isinstance(d, (int, float)) and not isinstance(d, bool):
        return v == d and math.copysign(1.0, v) == math.copysign(1.0, d)
    return type(v) is type(d) and v == d


class _Row:
    """The fields of one element, leaving out those at the reader's default."""

    def __init__(self):
        self.items: list[tuple[str, object]] = []

    def put(self, key: str, v, default=dataclasses.MISSING):
        if default is dataclasses.MISSING or not _same(v, default):
            self.items.append((key, v))
        return self

    def power(self, key: str, v: float, base: float, default: float | None = 0.0):
        """``key`` in MW/Mvar (``p_mw``) when it reads back exactly, else its ``_pu`` form."""
        if default is not None and _same(v, default):
            return self
        mw = mw_exact(v, base)
        if mw is not None:
            self.items.append((key, mw))
        else:
            self.items.append((key.rsplit("_", 1)[0] + "_pu", v))
        return self


def mw_exact(v: float, base: float) -> float | None:
    """A value m with m / base == v exactly (the reader's conversion), near v·base, or None."""
    if math.isinf(v):
        return v
    m = v * base
    if not math.isfinite(m):
        return None
    if m / base == v:
        return m
    up = dn = m
    for _ in range(4):
        up, dn = math.nextafter(up, math.inf), math.nextafter(dn, -math.inf)
        for c in (up, dn):
            if c / base == v:
                return c
    return None


def _device(key: str, dev: Device, indent: str) -> str:
    src = dev.source.replace("\n", " ")
    return f"{indent}{key}: {flow([('model', dev.model)] + list(dev.params.items()))}" + (f"   # {src}" if src else "")


def case_to_yaml(case: Case, header: str = "") -> str:
    """The YAML text of ``case`` (``header``: comment lines to put first)."""
    S = case.base_mva
    out: list[str] = [f"# {line}" if line else "#" for line in header.splitlines()]
    out.append(f"name: {fstr(case.name)}")
    if case.description:
        out.append(f"description: {fstr(case.description)}")
    out.append(f"system: {flow([('base_mva', case.base_mva), ('frequency_hz', case.freq_hz)])}")
    lm = case.load_model
    if (lm.v_low_p, lm.v_low_i) == (0.7, 0.5):
        out.append(f"load_model: {fstr(lm.spec)}")
    else:
        out.append(f"load_model: {flow([('model', lm.spec), ('v_low_p', lm.v_low_p), ('v_low_i', lm.v_low_i)])}")
    out.append(f"init_limits: {case.init_limits}")
    m = case.metric
    out.append(f"metric: {flow([('alpha', m.alpha), ('T', m.T), ('tau', m.tau), ('m_bar', m.m_bar)])}")
    out.append(f"fault: {flow([('time', case.fault_time), ('x', case.fault_x)])}")

    out.append("buses:")
    for b in case.buses:
        r = _Row().put("id", b.id).put("name", b.name, f"Bus {b.id}").put("base_kv", b.base_kv, 0.0)
        r.put("type", b.kind, "pq").put("vm", b.vm, 1.0).put("va_deg", b.va_deg, 0.0)
        r.put("area", b.area, 1).put("zone", b.zone, 1).put("owner", b.owner, 1).put("label", b.label, "")
        out.append(f"  - {flow(r.items)}")

    if case.branches:
        out.append("branches:")
    for br in case.branches:
        r = _Row().put("name", br.name).put("from", br.from_bus).put("to", br.to_bus)
        r.put("kind", br.kind, "line").put("ckt", br.ckt, "1").put("r", br.r, 0.0).put("x", br.x)
        for k in ("b", "g_from", "b_from", "g_to", "b_to"):
            r.put(k, getattr(br, k), 0.0)
        r.put("tap", br.tap, 1.0).put("shift_deg", br.shift_deg, 0.0)
        r.put("tap_to", br.tap_to, 1.0).put("shift_to_deg", br.shift_to_deg, 0.0)
        r.put("g_mag", br.g_mag, 0.0).put("b_mag", br.b_mag, 0.0).put("rate_mva", br.rate_mva, 0.0)
        r.put("in_service", br.in_service, True)
        out.append(f"  - {flow(r.items)}")

    if case.loads:
        out.append("loads:")
    for ld in case.loads:
        r = _Row().put("name", ld.name).put("bus", ld.bus).put("id", ld.id)
        for key, attr in (("p_mw", "p"), ("q_mvar", "q"), ("ip_mw", "ip"), ("iq_mvar", "iq"),
                          ("yp_mw", "yp"), ("yq_mvar", "yq")):
            r.power(key, getattr(ld, attr), S)
        r.put("in_service", ld.in_service, True).put("scalable", ld.scalable, True)
        r.put("area", ld.area, 1).put("zone", ld.zone, 1)
        out.append(f"  - {flow(r.items)}")

    if case.shunts:
        out.append("shunts:")
    for sh in case.shunts:
        r = _Row().put("name", sh.name).put("bus", sh.bus).put("id", sh.id).put("kind", sh.kind, "fixed")
        r.power("g_mw", sh.g, S).power("b_mvar", sh.b, S).put("in_service", sh.in_service, True)
        out.append(f"  - {flow(r.items)}")

    out.append("generators:")
    for g in case.generators:
        r = _Row().put("name", g.name).put("bus", g.bus).put("id", g.id).put("type", g.kind)
        r.put("v_set", g.v_set).power("p_mw", g.p_set, S, None).power("q_mvar", g.q_set, S)
        r.power("q_max_mvar", g.q_max, S, math.inf).power("q_min_mvar", g.q_min, S, -math.inf)
        r.power("p_max_mw", g.p_max, S, math.inf).power("p_min_mw", g.p_min, S, -math.inf)
        if g.reg_bus is not None:
            r.put("reg_bus", g.reg_bus)
        r.put("q_share", g.q_share, 100.0).put("mva", g.mbase).put("r_source", g.r_source, 0.0)
        r.put("x_source", g.x_source, 0.0).put("in_service", g.in_service, True)
        first = True
        for k, v in r.items:
            out.append(f"  {'- ' if first else '  '}{fkey(k)}: {fval(v)}")
            first = False
        for role in ("machine", "exciter", "governor", "stabilizer"):
            dev = getattr(g, role)
            if dev is not None:
                out.append(_device(role, dev, "    "))
        if g.feedback:
            out.append("    feedback:")
            for mon in g.feedback:
                out.append(f"      - {flow([('branch', mon.branch), ('at_bus', mon.bus), ('gain', mon.gain)])}")

    if case.dropped:
        out.append("dropped:")
        for d in case.dropped:
            row = [("model", d.model), ("bus", d.bus), ("id", d.id), ("source", d.source), ("treatment", d.treatment)]
            out.append(f"  - {flow(row)}")
    return "\n".join(out) + "\n"


# ---------------------------------------------------------------------------------
# comparing cases

def without_provenance(case: Case) -> Case:
    """``case`` with the fields that say where it was read blanked: text, file,
    sources and each device record's ``source``."""
    def gen(g):
        devs = {role: dataclasses.replace(getattr(g, role), source="")
                for role in ("machine", "exciter", "governor", "stabilizer") if getattr(g, role) is not None}
        return dataclasses.replace(g, **devs)
    return dataclasses.replace(case, text="", file="", sources=(), generators=tuple(gen(g) for g in case.generators))


def first_difference(a: Case, b: Case) -> str | None:
    """Where two cases differ (a field path), ignoring provenance; None if they are the same."""
    a, b = without_provenance(a), without_provenance(b)
    if a == b:
        return None
    for f in dataclasses.fields(Case):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if va == vb:
            continue
        if isinstance(va, tuple) and isinstance(vb, tuple):
            if len(va) != len(vb):
                return f"{f.name}: {len(va)} against {len(vb)} elements"
            for i, (x, y) in enumerate(zip(va, vb)):
                if x != y:
                    if dataclasses.is_dataclass(x) and type(x) is type(y):
                        for g in dataclasses.fields(x):
                            if getattr(x, g.name) != getattr(y, g.name):
                                return f"{f.name}[{i}].{g.name}: {getattr(x, g.name)!r} against {getattr(y, g.name)!r}"
                    return f"{f.name}[{i}]: {x!r} against {y!r}"
        return f"{f.name}: {va!r} against {vb!r}"
    return "?"


def same_case(a: Case, b: Case) -> bool:
    return first_difference(a, b) is None


def checked_yaml(case: Case, header: str = "", file: str = "<converted>") -> str:
    """``case_to_yaml``, read back and compared: InputError when the YAML reader refuses
    the text (a case the YAML format cannot hold), RuntimeError when it reads back to
    another case (a bug)."""
    from pfscreen.io.cases import parse_case_text
    if not case.generators:
        raise InputError("the case has no generators; a YAML case needs at least one", case.file)
    text = case_to_yaml(case, header)
    try:
        back = parse_case_text(text, file)
    except InputError as exc:
        raise InputError(f"the case cannot be written as a pfscreen YAML case: the YAML reader refuses it "
                         f"({exc})", case.file) from None
    diff = first_difference(case, dataclasses.replace(back, scale=case.scale))
    if diff is not None:
        raise RuntimeError(f"the YAML written for {case.name} reads back to another case ({diff})")
    return text
