"""Command line: a thin layer over the Python API.

Exit codes: 0 success (stable / every margin kept), 3 completed but a contingency is
unstable or violates its margin, 2 bad input (or an output file that cannot be
written), 1 internal error. Tables go to stdout, progress to stderr; ``--json``
prints one JSON object on stdout instead of the table.
"""

from __future__ import annotations

import functools
import json
import math
import sys

import click

from . import __version__
from .errors import InputError, OutputError, PowerFlowError

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_VIOLATION = 0, 1, 2, 3


def _fail(msg: str, code: int):
    click.echo(f"pfscreen: error: {msg}", err=True)
    sys.exit(code)


def guarded(fn):
    """Turn known errors into one-line messages and exit codes (no tracebacks)."""
    @functools.wraps(fn)
    def wrapper(*a, **kw):
        try:
            return fn(*a, **kw)
        except (InputError, OutputError) as exc:
            _fail(str(exc), EXIT_INPUT)
        except PowerFlowError as exc:
            _fail(f"no power-flow solution: {exc}", EXIT_INPUT)
        except KeyboardInterrupt:
            click.echo("pfscreen: interrupted; finished results are in the output file", err=True)
            sys.exit(130)
        except click.exceptions.Exit:
            raise
        except Exception as exc:  # noqa: BLE001 - last line of defence, see --debug
            if "--debug" in sys.argv or _debug_env():
                raise
            _fail(f"internal error: {type(exc).__name__}: {exc} (run with PFSCREEN_DEBUG=1 for a traceback)",
                  EXIT_INTERNAL)
    return wrapper


def _debug_env() -> bool:
    import os
    return os.environ.get("PFSCREEN_DEBUG", "") not in ("", "0")


def _jsonable(o):
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {k: _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if hasattr(o, "item"):
        return _jsonable(o.item())
    return o


def emit_json(obj) -> None:
    click.echo(json.dumps(_jsonable(obj), indent=2))


def metric_options(case, alpha, T, tau, m_bar):
    from dataclasses import replace
    m = case.metric
    return replace(m, alpha=m.alpha if alpha is None else alpha, T=m.T if T is None else T,
                   tau=m.tau if tau is None else tau, m_bar=m.m_bar if m_bar is None else m_bar)


def common_case_options(fn):
    """Options shared by every command that simulates a case."""
    opts = [
        click.option("--gains", "gains_file", type=click.Path(dir_okay=False),
                     help="Gains λ (YAML gains file or optimize/sweep result .h5)."),
        click.option("--scale", type=float, default=None,
                     help="Load and generation scaling applied before the power flow (default 1)."),
        click.option("--step", type=float, default=0.01, show_default=True, help="Integration step, s."),
        click.option("--alpha", type=float, default=None, help="Metric weight α (default 1000 or the case's)."),
        click.option("--window", "T", type=float, default=None, help="Metric window T after clearing, s (default 5)."),
        click.option("--tau", type=float, default=None, help="Metric weighting time constant τ, s (default 5)."),
        click.option("--m-bar", type=float, default=None, help="Penalty cap M̄ (default 0.1)."),
        click.option("--json", "as_json", is_flag=True, help="Print a JSON summary on stdout."),
    ]
    for o in reversed(opts):
        fn = o(fn)
    return fn


def prepare_case(case_name, gains_file, scale):
    """Load a case, apply --scale and --gains; returns (case, gains dict or None)."""
    from .case import load_case
    from .gains import load_gains
    case = load_case(case_name)
    if scale is not None:
        if not (scale > 0 and math.isfinite(scale)):
            raise InputError(f"must be a positive number, got {scale}", None, "--scale")
        case = case.scaled(scale)
    gains = None
    if gains_file:
        gains = load_gains(gains_file)
        case = case.with_gains(gains, source=str(gains_file))
    return case, gains


def check_positive(name, v):
    if v is not None and not (v > 0 and math.isfinite(v)):
        raise InputError(f"must be a positive number, got {v}", None, name)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="pfscreen")
def main():
    """pfscreen: transient-stability screening and power-flow feedback gain optimization.

    CASE and FAULTS are YAML files or the names of built-in ones (ieee11, ieee9, smib,
    smoke; ieee11-faults, smoke-faults).
    """


@main.command()
@click.argument("case_name", metavar="CASE")
@click.option("--fault", "fault_spec", metavar="BUS:DURATION", help="Three-phase fault, e.g. 4:0.10 (none: undisturbed run).")
@click.option("--fault-x", type=float, default=None, help="Fault shunt reactance, pu (default the case's, 1e-4).")
@click.option("--t-end", type=float, default=None, help="End time, s (default clearing + metric window).")
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Write trajectories to this HDF5 file.")
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
@common_case_options
@guarded
def simulate(case_name, fault_spec, fault_x, t_end, output, overwrite, gains_file, scale, step,
             alpha, T, tau, m_bar, as_json):
    """Simulate one fault (or an undisturbed run) and report the stability metric."""
    from .integrator import Options
    from .simulation import Fault, Simulator
    for n, v in (("--step", step), ("--t-end", t_end), ("--fault-x", fault_x), ("--window", T), ("--tau", tau),
                 ("--m-bar", m_bar)):
        check_positive(n, v)
    case, gains = prepare_case(case_name, gains_file, scale)
    fault = None
    if fault_spec:
        fault = Fault.parse(fault_spec)
        if fault.bus not in case.bus_index():
            raise InputError(f"unknown bus {fault.bus} (the case has buses {case.bus_ids})", None, "--fault")
        if not fault.duration > 0:
            raise InputError(f"duration must be positive, got {fault.duration}", None, "--fault")
        if fault_x is not None:
            fault = Fault(fault.bus, fault.duration, x=fault_x)
    opts = Options(h=step)
    mopts = metric_options(case, alpha, T, tau, m_bar)
    options = {"fault": fault_spec, "fault_x": fault_x, "t_end": t_end, "step": step, "scale": scale or 1.0,
               "metric": mopts.__dict__, "gains": case.gains()}
    out = None
    if output:
        from .storage import ResultFile
        out = ResultFile(output, "simulate", overwrite=overwrite, options=options, case=case).__enter__()
    try:
        sim = Simulator(case, opts, mopts)
        res = sim.run(fault, t_end=t_end)
        summary = res.summary()
        summary.update({"case": case.name, "scale": case.scale, "gains": case.gains(),
                        "t_end": float(res.t[-1]), "output": output})
        if out is not None:
            from .storage import write_trajectory
            name = f"fault_bus{fault.bus}_{fault.duration:g}s" if fault else "undisturbed"
            g = out.h5.create_group("runs").create_group(name)
            write_trajectory(g, res, sim.system)
            out.finish()
    finally:
        if out is not None:
            out.__exit__(*sys.exc_info())
    if as_json:
        emit_json(summary)
    else:
        _print_simulation(summary)
    sys.exit(EXIT_OK if res.stable else EXIT_VIOLATION)


def _print_simulation(s: dict) -> None:
    from rich.console import Console
    from rich.table import Table
    t = Table(title=f"pfscreen simulate {s['case']}"
                    + (f": fault at bus {s['fault_bus']}, {s['fault_duration']:g} s" if s["fault_bus"] else ": undisturbed"),
              show_header=False)
    t.add_column("quantity")
    t.add_column("value", justify="right")
    t.add_row("status", s["status"] + (f" ({s['message']})" if s["message"] else ""))
    t.add_row("metric M", f"{s['metric']:.6g}")
    t.add_row("  frequency part", f"{s['metric_frequency']:.6g}")
    t.add_row("  voltage part", f"{s['metric_voltage']:.6g}")
    t.add_row("penalty P = min(M, M̄)", f"{s['penalty']:.6g}")
    t.add_row("max angle spread", f"{s['max_angle_spread_deg']:.2f} deg")
    t.add_row("steps / Newton its / Jacobians", f"{s['steps']} / {s['newton_iterations']} / {s['jacobians']}")
    t.add_row("wall time", f"{s['wall_s'] * 1000:.1f} ms")
    if s.get("output"):
        t.add_row("output", s["output"])
    Console().print(t)


if __name__ == "__main__":  # pragma: no cover
    main()
