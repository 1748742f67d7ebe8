"""``pfscreen info`` and ``pfscreen convert``: what a case holds, and the same case as
a pfscreen YAML file. Both take any CASE (YAML, built-in name, RAW + DYR, overlay) with
the case options of ``cli.case_source``."""

from __future__ import annotations

import sys

import click

from pfscreen.cli import render
from pfscreen.cli.case_source import case_source_options, dropped_lines, note_lines, report_reading
from pfscreen.cli.common import EXIT_INPUT, EXIT_OK, emit_json, guarded, install_signals
from pfscreen.errors import InputError, PowerFlowError


def _stored(case) -> bool:
    """Whether the case carries a solved operating point to compare with (a RAW file
    always does; a YAML case when some bus has vm or va_deg)."""
    return bool(case.sources) or any(b.vm != 1.0 or b.va_deg != 0.0 for b in case.buses)


def gather_info(case, warnings) -> dict:
    """``case_info`` plus the initial point: whether the case is usable and why not,
    the limits widened at t = 0, the supported and unsupported models by name."""
    from pfscreen.engine.powerflow import solve_power_flow
    from pfscreen.engine.system import System
    from pfscreen.models import registry
    from pfscreen.studies.info import case_info
    pf, reason = None, None
    try:
        pf = solve_power_flow(case)
        if not pf.converged:
            reason = f"no power-flow solution (largest mismatch {pf.mismatch:.3g} pu)"
    except PowerFlowError as exc:
        reason = f"no power-flow solution: {exc}"
    info = case_info(case, pf, warnings)
    if pf is None:                     # Newton failed: the same keys, the figures unknown
        info.update(pf_converged=False, pf_iterations=None, pf_mismatch=None, pv_to_pq=[], dead_buses=None,
                    max_dv_bus=None, max_dtheta_bus=None, pf_notes=[])
    if not _stored(case):
        info.update(max_dv_vs_stored=None, max_dtheta_deg_vs_stored=None, max_dv_bus=None, max_dtheta_bus=None)
    info["stored_solution"] = _stored(case)
    dynamic = any(g.machine is not None for g in case.generators if g.in_service)
    info["dynamics"] = dynamic
    notes: list = []
    if reason is None and dynamic:
        try:
            notes = System(case, pf).init_notes
        except InputError as exc:
            reason = f"no valid initial point: {exc}"
    info["init_notes"] = notes
    info["init_limits"] = case.init_limits
    roles = {}
    for name in info["models"]:
        roles[name] = registry.role_of(name)
    info["model_roles"] = roles
    unsup: dict[str, int] = {}
    for u in info["unsupported"]:
        unsup[u["model"]] = unsup.get(u["model"], 0) + 1
    info["models_unsupported"] = dict(sorted(unsup.items()))
    info["usable"] = reason is None
    info["reason"] = reason
    if reason is None and not dynamic:
        info["note"] = "no dynamic models: the power flow can be solved, simulating commands need " + \
                       ("--dyr FILE" if case.sources else "machine models")
    return info


@click.command()
@click.argument("case_name", metavar="CASE")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON object on stdout instead of the tables.")
@case_source_options
@guarded
def info(case_name, as_json, case_opts):
    """What CASE holds and whether it can be used: element counts, dynamic models by
    name (and every unsupported, dropped, netted or substituted record), the limits
    widened at t = 0, the power flow and its distance to the solution stored in the
    file (exit 0 usable, 2 not, with the reason)."""
    from pfscreen.io.cases import open_case
    install_signals()
    try:
        case, warnings = open_case(case_name, case_opts)
    except InputError as exc:
        if as_json:          # the reason as JSON too, then the usual error line and exit 2
            emit_json({"case": str(case_name), "usable": False, "reason": str(exc)})
        raise
    data = gather_info(case, warnings)
    data["case"] = str(case_name)
    if as_json:
        emit_json(data)
    else:
        for w in warnings:
            click.echo(f"pfscreen: warning: {w}", err=True)
        render.print_info(data, dropped_lines(case), note_lines(data["init_notes"]))
    if not data["usable"]:
        click.echo(f"pfscreen: error: {case_name}: the case cannot be used: {data['reason']}", err=True)
    sys.exit(EXIT_OK if data["usable"] else EXIT_INPUT)


def _header(case_name, case, case_opts) -> str:
    import datetime as dt
    from pfscreen import __version__
    lines = [f"pfscreen {__version__} case, written by: pfscreen convert {' '.join(sys.argv[2:]) or case_name}",
             f"on {dt.datetime.now(dt.timezone.utc).isoformat(timespec='seconds')}, from:"]
    lines += [f"  {f} (sha256 {h})" for f, h in case.sources] or [f"  {case.file}"]
    given = case_opts.given()
    given.pop("dyr", None)
    if given:
        lines.append("with " + ", ".join(f"--{k.replace('_', '-')} {v}" for k, v in given.items()))
    lines.append("Reading this file gives the same case, field for field; the comment after each model")
    lines.append("names the record it was read from.")
    return "\n".join(lines)


@click.command()
@click.argument("case_name", metavar="CASE")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="The YAML case to write.")
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary on stdout.")
@case_source_options
@guarded
def convert(case_name, output, overwrite, as_json, case_opts):
    """Write CASE (a RAW file with --dyr, an overlay, any case) as a pfscreen YAML case
    that reads back to the same case and simulates identically. Every DYR record
    dropped, netted or substituted is listed in its `dropped` section."""
    from pfscreen.io.cases import open_case
    from pfscreen.io.yaml_write import checked_yaml
    from pfscreen.store.files import check_side_output, write_text_atomic
    from pfscreen.store.results import source_rows
    install_signals()
    inputs = [case_name, *case_opts.dyr]
    check_side_output(output, overwrite=overwrite, inputs=inputs, what="YAML case")
    case, warnings = open_case(case_name, case_opts)
    check_side_output(output, overwrite=overwrite, inputs=inputs + [f for f, _ in case.sources], what="YAML case")
    report_reading(case, warnings)
    text = checked_yaml(case, _header(case_name, case, case_opts), file=str(output))
    write_text_atomic(output, text, overwrite=overwrite, what="YAML case")
    summary = {"case": str(case_name), "output": str(output), "bytes": len(text.encode()),
               "buses": len(case.buses), "branches": len(case.branches), "generators": len(case.generators),
               "loads": len(case.loads), "shunts": len(case.shunts), "dropped": len(case.dropped),
               "load_model": case.load_model.spec, "init_limits": case.init_limits,
               "sources": source_rows(case)}
    if as_json:
        emit_json(summary)
    else:
        click.echo(f"wrote {output}: {summary['buses']} buses, {summary['branches']} branches, "
                   f"{summary['generators']} generators, {summary['loads']} loads, {summary['shunts']} shunts"
                   + (f", {summary['dropped']} dropped/netted/substituted record(s) listed" if case.dropped else "")
                   + f"; load model {case.load_model.spec}; read back and checked: the same case")
