"""A PSS/E case: RAW power-flow data plus DYR dynamic data, read into one Case."""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pfscreen.case.model import Case, Dropped, LoadModel
from pfscreen.errors import InputError
from pfscreen.io.psse_dyr import DyrRecord, attach_dynamics, parse_dyr
from pfscreen.io.psse_raw import parse_raw, raw_to_case, read_text

DEFAULT_LOAD_MODEL = "i/z"   # PSS/E's usual conversion (CONL): constant current P, constant admittance Q


@dataclass(frozen=True)
class Substitution:
    """A user-written model substitution, the only way a DYR record is ever read as
    another model: records of ``model`` (of every unit, or only of ``unit``,
    ``<bus>_<id>``) are read as the pfscreen model ``target`` with ``params`` (every
    parameter of ``target`` by name, in its DYR units; checked by the caller).
    ``where`` names the rule's place (``case.yaml:12``) for messages and reports."""
    model: str
    target: str
    params: dict = field(default_factory=dict)
    unit: str | None = None
    where: str = ""

    def __hash__(self):
        return hash((self.model, self.target, tuple(sorted(self.params.items())), self.unit, self.where))


def substitute_records(records: list[DyrRecord], rules) -> tuple[list[DyrRecord], list[Dropped]]:
    """The records with every rule applied (a unit's own rule before a model-wide one),
    and one report entry per substituted record. A rule that matches no record, or
    that would put a model of one role in the place of a supported model of another,
    is an InputError at the rule."""
    from pfscreen.models import registry
    if not rules:
        return records, []
    by_unit = {(r.unit, r.model): r for r in rules if r.unit is not None}
    by_model = {r.model: r for r in rules if r.unit is None}
    used: set = set()
    out, report = [], []
    for rec in records:
        rule = by_unit.get((f"{rec.bus}_{rec.id}", rec.model)) or by_model.get(rec.model)
        if rule is None or rec.target:
            out.append(rec)
            continue
        fam = registry.family(rule.target)
        old = registry.family(rec.model)
        if old is not None and old.role != fam.role:
            raise InputError(f"{fam.name} ({fam.role} model) cannot take the place of {rec.model} ({old.role} "
                             f"model, {rec.source}): a substitute has the role of the model it replaces", rule.where,
                             f"substitute.{rule.unit + '.' if rule.unit else ''}{rule.model}")
        used.add(rule)
        toks = tuple(repr(float(rule.params[n])) for n in fam.param_names)
        out.append(dataclasses.replace(rec, model=fam.name, params=toks))
        report.append(Dropped(rec.model, rec.bus, rec.id, rec.source, f"substituted by {fam.name} ({rule.where})"))
    for rule in rules:
        if rule not in used:
            what = f"unit {rule.unit}" if rule.unit else "any unit"
            taken = "" if rule.unit or not any(r.model == rule.model for r in records) else \
                f" (every {rule.model} record is taken by a unit's own rule)"
            raise InputError(f"no {rule.model} record for {what} in the DYR data: nothing to substitute{taken}",
                             rule.where, f"substitute.{rule.unit or rule.model}")
    return out, report


def _digest(path: str | Path) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise InputError(f"cannot read file: {exc}", str(path)) from None


def read_psse(raw: str | Path, dyr: str | Path | list | tuple | None = None, *, unsupported: str = "error",
              net_as: str = "p", drop_unsupported_network: bool = False,
              load_model: LoadModel | str | None = None, substitute=()) -> tuple[Case, list[str]]:
    """Read a RAW file and optionally one or more DYR files into a Case.

    ``unsupported``: ``error`` (default) refuses DYR models pfscreen does not have and
    units without a machine record; ``drop`` drops such controllers and nets such
    units as negative loads (``net_as`` ``p`` constant power or ``i`` constant current),
    listing each in ``Case.dropped``. ``drop_unsupported_network`` leaves in-service dc
    lines, FACTS devices, GNE devices and induction machines out instead of refusing
    them. ``load_model`` (a LoadModel or its text) defaults to ``i/z``. ``substitute``:
    :class:`Substitution` rules applied to the DYR records before they are mapped (each
    substituted record is listed in ``Case.dropped`` as "substituted by ...").

    Returns the case and the warnings to show the user. ``Case.sources`` lists each
    file with its SHA-256; ``Case.text`` names them.
    """
    if unsupported not in ("error", "drop"):
        raise InputError(f"expected error or drop, got {unsupported!r}", None, "--unsupported")
    if net_as not in ("p", "i"):
        raise InputError(f"expected p or i, got {net_as!r}", None, "--net-as")
    raw = str(raw)
    data = parse_raw(read_text(raw), raw)
    case, warnings = raw_to_case(data, drop_unsupported=drop_unsupported_network)
    dyrs = [] if dyr is None else [str(d) for d in (dyr if isinstance(dyr, (list, tuple)) else [dyr])]
    if dyrs:
        records = [r for d in dyrs for r in parse_dyr(read_text(d), d)]
        records, subs = substitute_records(records, substitute)
        case, more = attach_dynamics(case, records, unsupported=unsupported, net_as=net_as)
        warnings += more + _source_impedance_warnings(case)
        if subs:
            case = dataclasses.replace(case, dropped=case.dropped + tuple(subs))
            warnings.append(f"{len(subs)} DYR record(s) read as another model by the case's `substitute` rules")
    elif substitute:
        r = substitute[0]
        raise InputError("substitution rules need DYR data, and the case has none", r.where, "substitute")
    sources = tuple((p, _digest(p)) for p in [raw] + dyrs)
    text = "PSS/E case: " + " + ".join(f"{Path(p).name} (sha256 {h})" for p, h in sources)
    if isinstance(load_model, str):
        load_model = LoadModel.parse(load_model)
    lm = load_model or LoadModel.parse(DEFAULT_LOAD_MODEL)
    case = dataclasses.replace(case, sources=sources, text=text, load_model=lm, file=raw)
    return case, warnings


def _source_impedance_warnings(case: Case) -> list[str]:
    """Machines whose data disagree with their generator's ZSORCE (PSS/E requires X''d =
    ZSORCE X for the subtransient models; the stator then uses ZSORCE, the rotor X''d):
    not an error — PSS/E runs such cases too — but the user must know."""
    from pfscreen.models import registry
    out = []
    for g in case.generators:
        m = g.machine
        fam = registry.family(m.model) if m is not None else None
        if fam is None or "x_source" not in fam.unit_params:
            continue
        for pname, msg in fam.validate(m.params, {"x_source": g.x_source, "r_source": g.r_source}):
            if "ZSORCE" in msg:
                out.append(f"{m.source}: {g.name} ({m.model}): {msg}")
    return out


def stored_solution(case: Case) -> np.ndarray:
    """The complex bus voltages stored with the case (pu, case bus order)."""
    vm = np.array([b.vm for b in case.buses], float)
    va = np.deg2rad([b.va_deg for b in case.buses])
    return vm * np.exp(1j * va)
