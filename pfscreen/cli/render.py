"""Tables and summaries printed by the commands (rich; stdout)."""

from __future__ import annotations

import sys


def _f(v, fmt):
    """A number for a table: NaN and None as "-"."""
    if v is None or v != v:
        return "-"
    return format(v, fmt)


def print_simulation(s: dict) -> None:
    from rich.console import Console
    from rich.table import Table
    what = (f": {s['contingency']}" if s.get("contingency") else
            f": fault at bus {s['fault_bus']}, {s['fault_duration']:g} s" if s["fault_bus"] else
            ": events" if s.get("events") else ": undisturbed")
    t = Table(title=f"pfscreen simulate {s['case']}{what}", show_header=False)
    t.add_column("quantity")
    t.add_column("value", justify="right")
    t.add_row("status", s["status"] + (f" ({s['message']})" if s["message"] else ""))
    for e in s.get("events") or []:
        t.add_row("  event", e)
    if s.get("stability_rule"):
        t.add_row("stability rule", s["stability_rule"])
    t.add_row("metric M", _f(s['metric'], ".6g"))
    t.add_row("  frequency part", _f(s['metric_frequency'], ".6g"))
    t.add_row("  voltage part", _f(s['metric_voltage'], ".6g"))
    t.add_row("penalty P = min(M, M̄)", _f(s['penalty'], ".6g"))
    t.add_row("max angle spread", f"{s['max_angle_spread_deg']:.2f} deg")
    for name, c in (s.get("criteria") or {}).items():
        t.add_row(f"{name} criterion", f"{c['status']}: {c['message']}" if c.get("message") else c["status"])
    if s.get("severity") is not None:
        t.add_row("severity (class, index)", f"{s['severity_class']}, {_f(s['severity'], '.3f')}")
    t.add_row("steps / Newton its / Jacobians", f"{s['steps']} / {s['newton_iterations']} / {s['jacobians']}")
    t.add_row("wall time", f"{s['wall_s'] * 1000:.1f} ms")
    if s.get("output"):
        t.add_row("output", s["output"])
    Console().print(t)


def print_screen(s: dict, with_cct: bool) -> None:
    from rich.console import Console
    from rich.table import Table
    t = Table(title=f"pfscreen screen {s['case']} {s['faults']} (scale {s['scale']:g})")
    cols = ["name", "bus", "duration s", "M", "M freq", "M volt", "P", "P̄", "P − P̄", "status", "spread °"]
    if with_cct:
        cols.append("CCT s")
    for c in cols:
        t.add_column(c, justify="left" if c in ("name", "status") else "right")
    for c in s["contingencies"]:
        st = c["status"] + (f": {c['message']}" if c["status"] in ("failed", "incomplete") and c["message"] else "")
        row = [c["name"], str(c["bus"]), f"{c['duration']:g}", _f(c['metric'], ".5f"), _f(c['metric_frequency'], ".5f"),
               _f(c['metric_voltage'], ".5f"), _f(c['penalty'], ".5f"), _f(c['threshold'], ".5f"),
               _f(c['margin'], "+.5f"), st, _f(c['max_angle_spread_deg'], ".1f")]
        if with_cct:
            row.append(_f(c['cct'], ".3f"))
        t.add_row(*row)
    con = Console(width=None if sys.stdout.isatty() else 160)
    con.print(t)
    con.print(f"P_sys = {s['p_sys']:.6g}   S (within margin): {', '.join(s['S']) or '-'}   "
              f"U (approaching instability): {', '.join(s['U']) or '-'}"
              + (f"   failed: {', '.join(s['failed'])}" if s["failed"] else ""))
    print_ranking(s, con)


CRITERIA = ("stability", "voltage", "frequency", "damping")
_MARK = {"pass": "ok", "fail": "FAIL", "undetermined": "?", "not_assessed": "-"}


def print_ranking(s: dict, con=None, top: int | None = None) -> None:
    """The contingencies most severe first: class, severity index, each criterion's
    status with the worst element and time of the binding one."""
    from rich.console import Console
    from rich.table import Table
    con = con or Console(width=None if sys.stdout.isatty() else 160)
    by_name = {c["name"]: c for c in s["contingencies"]}
    rows = s.get("ranking") or []
    t = Table(title="ranking by severity (most severe first)" + (f", top {top}" if top and top < len(rows) else ""))
    for c in ["#", "name", "class", "SI", "rule"] + list(CRITERIA) + ["worst"]:
        t.add_column(c, justify="right" if c in ("#", "class", "SI") else "left")
    for r in rows[:top] if top else rows:
        c = by_name[r["name"]]
        crit = c.get("criteria") or {}
        worst = ""
        fails = [(k, v) for k, v in crit.items() if v.get("status") == "fail"] or \
            sorted(((k, v) for k, v in crit.items() if v.get("stress") == v.get("stress") and v.get("stress")),
                   key=lambda kv: -kv[1]["stress"])[:1]
        if fails:
            k, v = fails[0]
            worst = (f"{k}: {v.get('worst_kind') or ''} {v.get('worst') or '-'}"
                     + (f" at {v['t']:.3f} s" if v.get("t") is not None else ""))
        if c["status"] in ("failed", "incomplete"):
            worst = c["status"] + (f": {c['message'][:60]}" if c.get("message") else "")
        t.add_row(str(r["rank"]), r["name"], str(r["severity_class"]), _f(r["severity"], ".3f"),
                  c.get("stability_rule", ""), *[_MARK.get(crit.get(k, {}).get("status"), "-") for k in CRITERIA],
                  worst)
    con.print(t)
    if rows:
        con.print("class: 3 loss of synchronism, 2 no verdict (failed, fault never cleared, window cut short), "
                  "1 a criterion violated, 0 all met; SI = sum of the criteria's normalized stresses (1 = at a limit)")


def print_optimize(s):
    from rich.console import Console
    from rich.table import Table
    con = Console(width=None if sys.stdout.isatty() else 160)
    t = Table(title=f"pfscreen optimize {s['case']} (scale {s['scale']:g}): "
                    f"{'P_sys = 0 reached' if s['converged'] else 'not converged: ' + s['stop_reason']}")
    t.add_column("gain")
    t.add_column("initial", justify="right")
    t.add_column("final", justify="right")
    for k, v in s["gains"].items():
        t.add_row(k, f"{s['initial_gains'][k]:.4f}", f"{v:.4f}")
    con.print(t)
    con.print(f"P_sys = {s['p_sys']:.6g}; {s['iterations']} evaluations, {s['gradient_evaluations']} gradients, "
              f"{s['simulations']} simulations, {s['wall_s']:.1f} s"
              + (f"; gains written to {s['gains_file']}" if s.get("gains_file") else ""))
    for r in s["rounds"]:
        con.print(f"round {r['round']}: active {', '.join(r['active'])}; stages: "
                  + "; ".join(", ".join(f"{k} {v:.3f} s" for k, v in st["durations"].items())
                              + (" ok" if st["feasible"] else f" failed ({st['reason']})") for st in r["continuation"]))


def print_sweep(s):
    from rich.console import Console
    from rich.table import Table
    con = Console(width=None if sys.stdout.isatty() else 160)
    t = Table(title=f"pfscreen sweep-load {s['case']}")
    t.add_column("scale", justify="right")
    t.add_column("P_sys λ⁰", justify="right")
    t.add_column("gain set", justify="right")
    t.add_column("P_sys adaptive", justify="right")
    t.add_column("note")
    for r in s["scales"]:
        t.add_row(f"{r['scale']:.3g}", _f(r['p_sys_fixed'], ".5f"), f"λ{r['active_set']}", _f(r['p_sys'], ".5f"),
                  ("re-optimized " if r["optimized"] else "") + (r["message"] or ""))
    con.print(t)
    f, a = s["max_scale_fixed"], s["max_scale_adaptive"]
    con.print(f"largest scale with every margin held: λ = 0: {f if f is not None else 'none'}; adaptive: "
              f"{a if a is not None else 'none'}"
              + (f"; loadability gain {100 * s['loadability_gain']:.1f} %" if s["loadability_gain"] is not None else "")
              + f"; {len(s['gain_sets']) - 1} re-optimizations, {s['simulations']} simulations, {s['wall_s']:.1f} s"
              + (f"; stopped: {s['stopped']}" if s["stopped"] else ""))


def print_info(s: dict, dropped: list[str], notes: list[str]) -> None:
    """``pfscreen info``: counts, models, dropped records, widened limits, power flow."""
    from rich.console import Console
    from rich.table import Table
    con = Console(width=None if sys.stdout.isatty() else 160)
    src = ", ".join(f"{x['file']}" for x in s["sources"]) or s["case"]
    con.print(f"[bold]{s['name']}[/bold] ({src}): {s['base_mva']:g} MVA base, {s['freq_hz']:g} Hz, "
              f"load model {s['load_model']}, init limits {s['init_limits']}")
    t = Table(title="what was read", show_header=False)
    t.add_column("element")
    t.add_column("count", justify="right")
    t.add_column("of which")
    t.add_row("buses", str(s["buses"]), f"{s['star_buses']} star buses of 3-winding transformers, "
                                       f"{s['isolated_buses']} isolated")
    t.add_row("areas / zones", f"{s['areas']} / {s['zones']}", "")
    t.add_row("loads", str(s["loads"]), f"{s['loads_in_service']} in service")
    t.add_row("shunts", str(s["shunts"]), f"{s['switched_shunts']} switched (frozen at their solved value)")
    t.add_row("generators", str(s["generators"]), f"{s['generators_in_service']} in service, "
                                                 f"{s['machines']} with a machine model")
    t.add_row("branches", str(s["branches"]), f"{s['branches_in_service']} in service: {s['lines']} lines, "
                                             f"{s['transformers']} 2-winding, {s['transformers_3w']} 3-winding "
                                             "transformers")
    con.print(t)
    if s["models"] or s["unsupported"]:
        m = Table(title="dynamic models")
        m.add_column("model")
        m.add_column("role")
        m.add_column("records", justify="right")
        m.add_column("")
        for name, n in s["models"].items():
            m.add_row(name, s["model_roles"].get(name) or "", str(n), "supported")
        for name, n in s["models_unsupported"].items():
            m.add_row(name, "", str(n), "not used (see below)")
        con.print(m)
    if dropped:
        con.print(f"{len(dropped)} record(s) dropped, netted or substituted:")
        for line in dropped:
            con.print(f"  {line}", markup=False, highlight=False)
    if notes:
        con.print(f"{len(notes)} limit(s) widened at t = 0 (init_limits = extend):")
        for line in notes:
            con.print(f"  {line}", markup=False, highlight=False)
    if s["pf_iterations"] is None:
        con.print("power flow: no solution")
    else:
        line = (f"power flow: {'converged' if s['pf_converged'] else 'NOT converged'} in {s['pf_iterations']} "
                f"iterations, largest mismatch {s['pf_mismatch']:.2e} pu; "
                f"{len(s['pv_to_pq'])} unit(s) switched PV→PQ"
                + (f" ({', '.join(s['pv_to_pq'][:8])}{' ...' if len(s['pv_to_pq']) > 8 else ''})"
                   if s["pv_to_pq"] else "")
                + (f"; {s['dead_buses']} dead bus(es)" if s["dead_buses"] else ""))
        con.print(line, markup=False, highlight=False)
        if s["max_dv_vs_stored"] is not None:
            con.print(f"against the solution stored in the file: largest |ΔV| {s['max_dv_vs_stored']:.2e} pu "
                      f"(bus {s['max_dv_bus']}), largest |Δθ| {s['max_dtheta_deg_vs_stored']:.4f}° "
                      f"(bus {s['max_dtheta_bus']})", markup=False, highlight=False)
        else:
            con.print("no stored solution to compare with")
        for n in s.get("pf_notes", []):
            con.print(f"  note: {n}", markup=False, highlight=False)
    con.print(("usable" if s["usable"] else f"NOT usable: {s['reason']}")
              + (f" ({s['note']})" if s.get("note") else ""), markup=False, highlight=False)
