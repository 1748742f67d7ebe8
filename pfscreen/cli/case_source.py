"""Where a command's CASE comes from: the options that say how to read it (a RAW file
with its DYR files, the load model, what to do with unsupported models and limits
violated at t = 0), and what reading it printed.

``case_source_options`` adds ``--dyr`` (repeatable), ``--loads``, ``--unsupported``,
``--unsupported-network``, ``--net-as`` and ``--init-limits`` to a command and hands
them to it as one ``case_opts`` (a ``pfscreen.io.cases.CaseOptions``). Put it between
the command's other options and ``@guarded``.
"""

from __future__ import annotations

import functools

import click

from pfscreen.errors import InputError


def _loads(ctx, param, value):
    if value is None:
        return None
    from pfscreen.case.model import LoadModel
    try:
        LoadModel.parse(value)
    except InputError as exc:
        raise click.BadParameter(exc.message) from None
    return value


def case_source_options(fn):
    """The case-reading options, collected into ``case_opts``."""
    opts = [
        click.option("--dyr", "dyr", multiple=True, type=click.Path(dir_okay=False), metavar="FILE",
                     help="DYR dynamic data of a RAW case (repeatable: the records of all files are read)."),
        click.option("--loads", "loads", default=None, metavar="MODEL", callback=_loads,
                     help="Load model in the time domain: z, i, p, raw or P/Q such as i/z "
                          "(default: i/z for RAW cases, the YAML case's load_model, else z)."),
        click.option("--unsupported", type=click.Choice(["error", "drop"]), default=None,
                     help="DYR models pfscreen does not have: refuse (default) or drop the controller / net "
                          "the unit as a negative load (each listed)."),
        click.option("--unsupported-network", "unsupported_network", type=click.Choice(["error", "drop"]),
                     default=None, help="In-service dc lines, FACTS, GNE devices, induction machines in the "
                                        "RAW: refuse (default) or leave them out (each listed)."),
        click.option("--net-as", "net_as", type=click.Choice(["p", "i"]), default=None,
                     help="A netted unit's load: constant power (p, default) or constant current (i)."),
        click.option("--init-limits", "init_limits", type=click.Choice(["error", "extend"]), default=None,
                     help="A controller limit violated at t = 0: refuse (default) or widen it to 105 % of "
                          "what the point needs (each widened limit printed and stored)."),
    ]

    @functools.wraps(fn)
    def wrapper(*a, dyr=(), loads=None, unsupported=None, unsupported_network=None, net_as=None,
                init_limits=None, **kw):
        from pfscreen.io.cases import CaseOptions
        kw["case_opts"] = CaseOptions(tuple(dyr), loads, unsupported, unsupported_network, net_as, init_limits)
        return fn(*a, **kw)

    for o in reversed(opts):
        wrapper = o(wrapper)
    return wrapper


def read_case(case_name, case_opts, *, dynamics: bool = True):
    """Read CASE with the case options, print its warnings and what was dropped, netted
    or substituted (stderr); with ``dynamics``, refuse a case without dynamic models."""
    from pfscreen.io.cases import is_raw, open_case
    case, warnings = open_case(case_name, case_opts)
    report_reading(case, warnings)
    if dynamics and not any(g.machine is not None for g in case.generators if g.in_service):
        hint = (" (a RAW file holds only the power flow: give its dynamics with --dyr FILE; `pfscreen info` "
                "reads a RAW file alone)" if is_raw(case_name) else "")
        raise InputError(f"the case has no dynamic models: no in-service generator has a machine{hint}",
                         str(case_name))
    return case


def report_reading(case, warnings) -> None:
    for w in warnings:
        click.echo(f"pfscreen: warning: {w}", err=True)
    if case.dropped:
        click.echo(f"pfscreen: note: {len(case.dropped)} record(s) dropped, netted or substituted when reading "
                   f"{case.name}:", err=True)
        for line in dropped_lines(case):
            click.echo(f"  {line}", err=True)


def dropped_lines(case) -> list[str]:
    return [f"{d.model}" + (f" bus {d.bus}" if d.bus else "") + f" id {d.id!r}"
            + (f" ({d.source})" if d.source else "") + f": {d.treatment}" for d in case.dropped]


def note_lines(notes) -> list[str]:
    return [f"{n['generator']} {n['model']} {n['param']}: {n['old']:.6g} -> {n['new']:.6g}"
            + (f" ({n['source']})" if n.get("source") else "") + f": {n['reason']}" for n in notes]


def report_init_notes(notes) -> None:
    """The limits widened at t = 0 under --init-limits extend (stderr)."""
    if notes:
        click.echo(f"pfscreen: note: init_limits = extend widened {len(notes)} limit(s) so that every unit "
                   "starts at an equilibrium:", err=True)
        for line in note_lines(notes):
            click.echo(f"  {line}", err=True)


def initial_point(case) -> list[dict]:
    """Build the case's initial point (power flow and every device's initial state; an
    InputError or PowerFlowError when there is none) and report the widened limits;
    returns them (``System.init_notes``)."""
    from pfscreen.engine.system import System
    notes = System(case).init_notes
    report_init_notes(notes)
    return notes


def provenance(case, notes) -> dict:
    """What the JSON summaries add about how the case was read."""
    from pfscreen.store.results import dropped_rows, source_rows
    return {"case_sources": source_rows(case), "dropped": dropped_rows(case), "load_model": case.load_model.spec,
            "init_limits": case.init_limits, "init_notes": notes}
