"""What a case holds and how its power flow went: the data behind ``pfscreen info``."""

from __future__ import annotations

import numpy as np

from pfscreen.case.model import Case
from pfscreen.engine.powerflow import deviation_from_stored


def _source_line(source: str):
    """The line number of ``file:line`` (None when absent)."""
    _, sep, tail = source.rpartition(":")
    return int(tail) if sep and tail.isdigit() else None


def case_info(case: Case, pf=None, warnings: list[str] | None = None) -> dict:
    """A JSON-able summary: element counts, dynamic models by name, what was dropped
    or netted, and the power flow (``pf``, a PowerFlowResult, optional) against the
    solution stored with the case (largest |ΔV| in pu and |Δθ| in degrees over the
    energized buses)."""
    is_star = [b.label.endswith("/star") for b in case.buses]
    star = [b for b, s in zip(case.buses, is_star) if s]
    windings = [br for br in case.branches if br.kind == "winding"]
    models: dict[str, int] = {}
    for g in case.generators:
        for dev in (g.machine, g.exciter, g.governor, g.stabilizer):
            if dev is not None:
                models[dev.model] = models.get(dev.model, 0) + 1
    network = {"two-terminal dc", "vsc dc", "multi-terminal dc", "facts device", "gne device", "induction machine"}
    records = [{"model": d.model, "bus": d.bus, "id": d.id, "line": _source_line(d.source),
                "source": d.source, "treatment": d.treatment}
               for d in case.dropped if d.model not in network]
    unsupported = [r for r in records if not r["treatment"].startswith("substituted")]
    substituted = [r for r in records if r["treatment"].startswith("substituted")]
    out = {
        "name": case.name,
        "description": case.description,
        "sources": [{"file": f, "sha256": h} for f, h in case.sources],
        "base_mva": case.base_mva,
        "freq_hz": case.freq_hz,
        "buses": len(case.buses),
        "star_buses": len(star),
        "isolated_buses": sum(1 for b in case.buses if b.kind == "isolated"),
        "areas": len({b.area for b, s in zip(case.buses, is_star) if not s}),
        "zones": len({b.zone for b, s in zip(case.buses, is_star) if not s}),
        "loads": len(case.loads),
        "loads_in_service": sum(1 for ld in case.loads if ld.in_service),
        "shunts": len(case.shunts),
        "switched_shunts": sum(1 for s in case.shunts if s.kind == "switched"),
        "generators": len(case.generators),
        "generators_in_service": sum(1 for g in case.generators if g.in_service),
        "machines": sum(1 for g in case.generators if g.machine is not None),
        "branches": len(case.branches),
        "branches_in_service": sum(1 for br in case.branches if br.in_service),
        "lines": sum(1 for br in case.branches if br.kind == "line"),
        "transformers": sum(1 for br in case.branches if br.kind == "transformer"),
        "transformers_3w": len(star) if star else len(windings) // 3,
        "models": dict(sorted(models.items())),
        "unsupported": unsupported,
        "substituted": substituted,
        "dropped_network": [{"device": d.model, "bus": d.bus, "name": d.id, "line": _source_line(d.source)}
                            for d in case.dropped if d.model in network],
        "load_model": case.load_model.spec,
        "warnings": list(warnings or []),
    }
    if pf is None:
        out.update(pf_converged=None, max_dv_vs_stored=None, max_dtheta_deg_vs_stored=None)
        return out
    dv, dth, live = deviation_from_stored(case, pf)
    worst_v = int(np.argmax(np.where(live, dv, -1))) if live.any() else None
    worst_t = int(np.argmax(np.where(live, dth, -1))) if live.any() else None
    out.update({
        "pf_converged": bool(pf.converged),
        "pf_iterations": int(pf.iterations),
        "pf_mismatch": float(pf.mismatch),
        "pv_to_pq": list(pf.pv_to_pq),
        "dead_buses": len(pf.dead_buses),
        "max_dv_vs_stored": float(dv[worst_v]) if worst_v is not None else 0.0,
        "max_dv_bus": case.buses[worst_v].key if worst_v is not None else None,
        "max_dtheta_deg_vs_stored": float(dth[worst_t]) if worst_t is not None else 0.0,
        "max_dtheta_bus": case.buses[worst_t].key if worst_t is not None else None,
        "pf_notes": list(pf.notes),
    })
    return out
