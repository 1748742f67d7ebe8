"""Which governors get the paper's line-flow feedback, on which lines: the default for
cases read from PSS/E files (which carry no feedback), and the ``--gains-for`` selection.

Default (``default_feedback``): every in-service generator with a machine and a governor
model, and no feedback of its own yet, monitors the in-service *lines* at the high-voltage
bus of its step-up transformer (the in-service transformer at its bus whose other end has
the highest base voltage), or at its own bus if it has none; where that bus has no line,
every other in-service branch there. Each monitor measures the active power entering the
line at that bus; its gain starts at 0.

Generators that already have feedback (a YAML case, or a PSS/E case's overlay) keep it:
explicit feedback overrides the default. ``select`` restricts the units that get the
default (``GainSelection``): by area, by voltage level of the monitored bus, or by a list
of generator names.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from pfscreen.case.model import Case, Monitor
from pfscreen.errors import InputError


@dataclass(frozen=True)
class GainSelection:
    """Units that get feedback gains: all conditions given must hold.
    ``areas``: the generator bus's area; ``kv_min``/``kv_max``: the base voltage (kV) of
    the monitored (high-voltage) bus; ``generators``: generator names."""
    areas: frozenset | None = None
    kv_min: float | None = None
    kv_max: float | None = None
    generators: frozenset | None = None

    @classmethod
    def parse(cls, specs) -> "GainSelection":
        """From ``--gains-for`` texts: ``area=1,3``, ``kv>=230``, ``kv<=345``, ``kv=230-500``,
        ``gen=30_1,31_1`` (several texts: all must hold)."""
        areas = gens = None
        lo = hi = None
        for spec in ([specs] if isinstance(specs, str) else list(specs or [])):
            s = spec.replace(" ", "")
            try:
                if s.startswith("area="):
                    areas = frozenset(int(a) for a in s[5:].split(",") if a)
                elif s.startswith("gen="):
                    gens = frozenset(g for g in s[4:].split(",") if g)
                elif s.startswith("kv>="):
                    lo = float(s[4:])
                elif s.startswith("kv<="):
                    hi = float(s[4:])
                elif s.startswith("kv="):
                    a, _, b = s[3:].partition("-")
                    lo, hi = float(a), float(b or a)
                else:
                    raise ValueError
            except ValueError:
                raise InputError(f"expected area=A[,B...], kv>=KV, kv<=KV, kv=LO-HI or gen=NAME[,NAME...], "
                                 f"got {spec!r}", None, "--gains-for") from None
        return cls(areas, lo, hi, gens)

    def admits(self, gen_name: str, area: int, kv: float) -> bool:
        return ((self.areas is None or area in self.areas) and (self.generators is None or gen_name in self.generators)
                and (self.kv_min is None or kv >= self.kv_min - 1e-9)
                and (self.kv_max is None or kv <= self.kv_max + 1e-9))


def monitored_bus(case: Case, gen) -> int:
    """The bus whose lines a generator's feedback monitors: the far end of its step-up
    transformer (the highest base voltage among its in-service transformers'), else its
    own bus."""
    kv = {b.id: b.base_kv for b in case.buses}
    best, best_kv = gen.bus, kv.get(gen.bus, 0.0)
    for br in case.branches:
        if not br.in_service or br.kind == "line" or gen.bus not in (br.from_bus, br.to_bus):
            continue
        other = br.to_bus if br.from_bus == gen.bus else br.from_bus
        if kv.get(other, 0.0) > best_kv:
            best, best_kv = other, kv[other]
    return best


def default_feedback(case: Case, select: GainSelection | None = None) -> Case:
    """``case`` with the default feedback monitors (gains 0) added to every selected unit
    with a governor that has none (module doc)."""
    at_bus: dict[int, list] = {}
    for br in case.branches:
        if br.in_service:
            at_bus.setdefault(br.from_bus, []).append(br)
            at_bus.setdefault(br.to_bus, []).append(br)
    bus = {b.id: b for b in case.buses}
    gens = []
    for g in case.generators:
        if g.feedback or not g.in_service or g.machine is None or g.governor is None:
            gens.append(g)
            continue
        hv = monitored_bus(case, g)
        if select is not None and not select.admits(g.name, bus[g.bus].area, bus[hv].base_kv):
            gens.append(g)
            continue
        brs = at_bus.get(hv, [])
        lines = [b for b in brs if b.kind == "line"]
        if not lines:   # no line there: every other branch (not the unit's own step-up)
            lines = [b for b in brs if g.bus not in (b.from_bus, b.to_bus) or hv == g.bus]
        mons = tuple(Monitor(b.name, hv, 0.0) for b in lines)
        gens.append(dataclasses.replace(g, feedback=mons) if mons else g)
    return dataclasses.replace(case, generators=tuple(gens))
