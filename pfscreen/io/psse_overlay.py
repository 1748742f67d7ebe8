"""A YAML case that points at PSS/E files and adds what they lack (docs/case-format.md,
"YAML overlay on PSS/E files")::

    psse: {raw: grid.raw, dyr: [grid.dyr, renewables.dyr]}   # relative to this file
    loads: i/z
    unsupported: drop
    net_as: p
    unsupported_network: error
    init_limits: extend
    substitute:
      GGOV1: {model: TGOV1, params: {R: 0.05, T1: 0.5, VMAX: 1.0, VMIN: 0.0, T2: 1.0, T3: 5.0, Dt: 0.0}}
      "3001_1": {GENSAL: {model: GENCLS, params: {H: 4.0, D: 0.0}}}
    feedback:
      "102_1": [{branch: 102-103_1, at_bus: 102, gain: 0.1}]
    metric: {alpha: 1000, T: 5}
    fault: {time: 1.0, x: 1.0e-4}

Elements are named as ``pfscreen.case.model`` says (generators ``<bus>_<id>``,
branches ``<from>-<to>_<ckt>``). The command line's case options override the file's.
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
from pathlib import Path

from pfscreen.case.model import Case, Generator
from pfscreen.errors import InputError
from pfscreen.io.yamlio import Doc, Fields
from pfscreen.models import registry

_UNIT = re.compile(r"\d+_.+")
SETTINGS = ("loads", "unsupported", "unsupported_network", "net_as", "init_limits")


def parse_overlay(doc: Doc, options=None) -> tuple[Case, list[str]]:
    """The Case of an overlay document and the warnings of reading its PSS/E files."""
    from pfscreen.io.cases import CHOICES, CaseOptions, read_raw_case
    from pfscreen.io.yaml_case import load_model_field, study_settings
    options = options or CaseOptions()
    top = Fields(doc, doc.data, "")
    here = Path(doc.file).parent
    ps = Fields(doc, top.raw("psse"), "psse")
    raw = _path(doc, ps, "raw", here)
    dyr_v = ps.raw("dyr", [])
    dyr_items = dyr_v if isinstance(dyr_v, list) else [dyr_v]
    dyrs = [_path(doc, ps, "dyr" if not isinstance(dyr_v, list) else f"dyr[{k}]", here, v)
            for k, v in enumerate(dyr_items)]
    ps.done()
    defaults: dict = {"dyr": dyrs}
    for key in SETTINGS:
        if key == "loads" and top.has(key):
            defaults[key] = load_model_field(doc, top, key)      # a LoadModel (with its thresholds)
        elif top.has(key):
            defaults[key] = top.string(key, choices=CHOICES[key])
        else:
            top.raw(key, None)
    if options.dyr:
        raise InputError("--dyr goes with a RAW file; this overlay names its DYR files in `psse.dyr`",
                         doc.file, "--dyr")
    rules = _substitutions(doc, top)
    name = top.string("name", Path(doc.file).stem)
    description = top.string("description", None)
    metric, fault_time, fault_x = study_settings(doc, top)
    fb = top.raw("feedback", None)
    case, warnings = read_raw_case(str(raw), options, substitute=rules, defaults=defaults)
    if fb is not None:
        case = _feedback(doc, fb, case)
    top.done()
    sources = ((doc.file, hashlib.sha256(doc.text.encode()).hexdigest()),) + case.sources
    case = dataclasses.replace(case, name=name, description=case.description if description is None else description,
                               metric=metric, fault_time=fault_time, fault_x=fault_x, text=doc.text,
                               file=doc.file, sources=sources)
    return case, warnings


def _path(doc: Doc, f: Fields, key: str, here: Path, value=None) -> Path:
    """A file named in ``psse``, relative to the overlay's directory; it must exist."""
    v = f.string(key) if value is None else value
    path = f.sub(key)
    if not isinstance(v, str) or not v:
        raise doc.error(path, f"expected a file name, got {v!r}")
    p = Path(v)
    if not p.is_absolute():
        p = here / p
    if not p.is_file():
        raise doc.error(path, f"no such file: {p}")
    return p


def _substitutions(doc: Doc, top: Fields) -> list:
    """``substitute``: model name → replacement, or unit name → {model name → replacement};
    a replacement is ``{model: TARGET, params: {...}}`` (every parameter of TARGET without
    a default, by name, in TARGET's DYR units)."""
    from pfscreen.io.psse import Substitution
    if not top.has("substitute"):
        top.raw("substitute", None)
        return []
    f = Fields(doc, top.raw("substitute"), "substitute")
    rules = []
    for key in list(f.data):
        f.raw(key)
        path = f.sub(str(key))
        if not isinstance(key, str):
            raise doc.error(path, _number_key(key, "a unit name (<bus>_<id>) or a DYR model name"))
        if _UNIT.fullmatch(key):
            uf = Fields(doc, f.data[key], path)
            for model in list(uf.data):
                uf.raw(model)
                if not isinstance(model, str):
                    raise doc.error(uf.sub(str(model)), f"expected a DYR model name, got {model!r}")
                rules.append(_replacement(doc, uf.sub(model), uf.data[model], model.upper(), key, Substitution))
            uf.done()
        else:
            rules.append(_replacement(doc, path, f.data[key], key.upper(), None, Substitution))
    f.done()
    return rules


def _replacement(doc: Doc, path: str, raw, model: str, unit, Substitution):
    r = Fields(doc, raw, path)
    target = r.string("model")
    fam = registry.family(target)
    if fam is None:
        raise doc.error(r.sub("model"), f"pfscreen has no model {target!r}; supported: {', '.join(registry.names())}")
    if fam.name.upper() == model:
        raise doc.error(r.sub("model"), f"substitutes {model} by itself")
    pf = Fields(doc, r.raw("params", {}), r.sub("params"))
    from pfscreen.io.yaml_case import device_params
    params = device_params(doc, pf, fam)
    for p in fam.params:                        # the DYR form of a record: every value, finite
        if p.name not in params:
            params[p.name] = float(p.default)
        if params[p.name] in (float("inf"), float("-inf")):
            raise doc.error(pf.sub(p.name), "must be finite (a DYR parameter)")
    pf.done()
    r.done()
    line = doc.line_of(path)
    return Substitution(model, fam.name, params, unit, f"{doc.file}:{line}" if line else doc.file)


def _number_key(key, what: str) -> str:
    hint = ""
    if isinstance(key, int):
        hint = (f"; YAML reads an unquoted name of digits and '_' (such as 102_1) as a number, here {key}: "
                "write the name in quotes ('102_1')")
    return f"expected {what}, got {key!r}{hint}"


def _feedback(doc: Doc, raw, case: Case) -> Case:
    """``feedback``: generator name → list of ``{branch, at_bus, gain}`` (the paper's
    monitored branches and gains of that unit's governor)."""
    from pfscreen.io.yaml_case import monitors
    f = Fields(doc, raw, "feedback")
    gidx = case.generator_index()
    bnames = case.branch_index()
    buses = {b.id for b in case.buses}
    netted = {f"{d.bus}_{d.id}" for d in case.dropped if d.treatment.startswith("netted")}
    gens: list[Generator] = list(case.generators)

    def at_bus(mf: Fields) -> int:
        v = mf.integer("at_bus")
        if v not in buses:
            raise doc.error(mf.sub("at_bus"), f"unknown bus {v}")
        return v

    for key in list(f.data):
        f.raw(key)
        path = f.sub(str(key))
        if not isinstance(key, str):
            raise doc.error(path, _number_key(key, "a generator name (<bus>_<id>)"))
        if key not in gidx:
            why = (" (it was netted as a load: it has no supported machine model)" if key in netted else "")
            raise doc.error(path, f"unknown generator {key!r}{why}")
        g = gens[gidx[key]]
        if g.governor is None:
            raise doc.error(path, f"the paper's feedback acts on a governor; {key} has none"
                                  + (" (its governor record was dropped)" if any(
                                      d.bus == g.bus and d.id == g.id and d.treatment.startswith("dropped")
                                      for d in case.dropped) else ""))
        items = f.data[key]
        if not isinstance(items, list):
            raise doc.error(path, "expected a list of {branch, at_bus, gain}")
        mons = monitors(doc, [(f"{path}[{j}]", m) for j, m in enumerate(items)], key, at_bus, bnames,
                        case.branches)
        gens[gidx[key]] = dataclasses.replace(g, feedback=tuple(mons))
    f.done()
    return dataclasses.replace(case, generators=tuple(gens))
