"""Command line: a thin layer over the Python API.

Exit codes: 0 success (stable / every margin kept), 3 completed but a contingency is
unstable, incomplete or violates its margin, 2 bad input (or an output file that cannot
be written), 1 internal error, 130 interrupted. Tables go to stdout, progress to
stderr; ``--json`` prints one JSON object on stdout instead of the table. Every numeric
option is checked against ``pfscreen.limits`` (docs/limits.md) before anything runs.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click
import numpy as np

from pfscreen import __version__, limits
from pfscreen.cli import render
from pfscreen.cli.case_source import case_source_options, initial_point, provenance, report_init_notes
from pfscreen.cli.common import (EXIT_OK, EXIT_VIOLATION, Group, Progress, check_common, check_optimizer,
                                 check_output, common_case_options, emit_json, executor_options, guarded,
                                 install_signals, integrator_options, metric_options, parse_bounds, prepare_case,
                                 step_growth_options)
from pfscreen.errors import InputError


@click.group(cls=Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="pfscreen")
def main():
    """pfscreen: transient-stability screening and power-flow feedback gain optimization.

    CASE and FAULTS are YAML files or the names of built-in ones (ieee11, ieee9, smib,
    smoke; ieee11-faults, smoke-faults). CASE may also be a PSS/E RAW file with its
    dynamics from --dyr FILE, or a YAML overlay pointing at PSS/E files.
    """
    from pfscreen.run.threads import single_blas_thread
    single_blas_thread()


def _parse_fault(text: str, case):
    from pfscreen.studies.simulate import Fault
    try:
        b, d = text.split(":")
        bus, duration = int(b), float(d)
    except ValueError:
        raise InputError(f"expected BUS:DURATION (for example 4:0.10), got {text!r}", None, "--fault") from None
    if bus not in case.bus_index():
        raise InputError(f"unknown bus {bus} (the case has buses {case.bus_ids})", None, "--fault")
    if not duration > 0:
        raise InputError(f"duration must be positive, got {duration}", None, "--fault")
    limits.positive("--fault", duration, hi=limits.MAX_TIME)
    return Fault(bus, duration)


def _parse_trip(text: str, case, t_clear: float | None):
    """``--trip KIND:NAME@T`` (KIND branch, generator or load; T in s or ``clear``)."""
    from pfscreen.engine.events import Event
    kind, sep, rest = text.partition(":")
    name, at, when = rest.rpartition("@")
    if not sep or not at or kind not in ("branch", "generator", "load") or not name:
        raise InputError(f"expected branch:NAME@T, generator:NAME@T or load:NAME@T (T in s, or clear), got "
                         f"{text!r}", None, "--trip")
    if when == "clear":
        if t_clear is None:
            raise InputError(f"{text}: @clear needs --fault (the trip happens when the fault is cleared)", None,
                             "--trip")
        t = t_clear
    else:
        try:
            t = float(when)
        except ValueError:
            raise InputError(f"{text}: the time after @ must be a number of seconds or 'clear'", None,
                             "--trip") from None
        limits.number("--trip", t, lo=0.0, hi=limits.MAX_TIME)
    known = {"branch": case.branch_index(), "generator": case.generator_index(),
             "load": {ld.name: i for i, ld in enumerate(case.loads)}}[kind]
    if name not in known:
        some = ", ".join(list(known)[:8]) + (", ..." if len(known) > 8 else "")
        raise InputError(f"{text}: unknown {kind} {name!r} (the case has: {some or 'none'})", None, "--trip")
    action = {"branch": "open", "generator": "trip_generator", "load": "trip_load"}[kind]
    return Event(t, action, name)


def _contingency(path: str, name: str | None, case):
    """The contingency ``name`` of the contingency file ``path`` (the only one if the
    file holds one)."""
    from pfscreen.io.contingencies import load_contingencies
    cset = load_contingencies(path)
    names = [c.name for c in cset]
    if name is None:
        if len(cset) > 1:
            raise InputError(f"the file holds {len(cset)} contingencies: choose one with --name (e.g. "
                             f"{', '.join(names[:3])})", cset.file, "--name")
        c = cset.items[0]
    elif name not in names:
        close = [n for n in names if name.lower() in n.lower()][:5]
        raise InputError(f"no contingency named {name!r}" + (f" (did you mean {', '.join(close)}?)" if close else ""),
                         cset.file, "--name")
    else:
        c = cset.items[names.index(name)]
    for w in cset.check_against(case):
        click.echo(f"pfscreen: warning: {w}", err=True)
    return c


@main.command()
@click.argument("case_name", metavar="CASE")
@click.option("--fault", "fault_spec", metavar="BUS:DURATION", help="Three-phase fault, e.g. 4:0.10 (none: undisturbed run).")
@click.option("--fault-x", type=float, default=None, help="Fault shunt reactance, pu (default the case's, 1e-4).")
@click.option("--contingency", "cont_file", type=click.Path(dir_okay=False),
              help="Run a contingency of this contingency file (events and criteria as it gives them).")
@click.option("--name", "cont_name", default=None, help="Which contingency of --contingency (needed if it holds several).")
@click.option("--trip", "trips", multiple=True, metavar="KIND:NAME@T",
              help="Also open a branch or trip a generator or load at T s (or @clear: when --fault is cleared); "
                   "repeatable, e.g. --trip branch:7-5@clear.")
@click.option("--stability-rule", type=click.Choice(["spread", "coi"]), default=None,
              help="Loss of synchronism: the 180° spread at the first swing (default) or a pole slipped against the "
                   "centre of inertia, over the whole window.")
@click.option("--t-end", type=float, default=None,
              help="End time, s (default: clearing + metric window, or the end of the damping window if later).")
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Write trajectories to this HDF5 file.")
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
@click.option("--kinks", type=click.Choice(["locate", "step", "step-limits"]), default="locate", show_default=True,
              help="Windup clips and min/max selectors crossed inside a step: end the step there (locate) or step "
                   "over them (step: second order still, fewer factorizations); step-limits also steps over the "
                   "non-windup limits (the state is put on its limit at the step's end). docs/validation.md gives "
                   "the cost in accuracy.")
@step_growth_options
@common_case_options
@case_source_options
@guarded
def simulate(case_name, fault_spec, fault_x, cont_file, cont_name, trips, stability_rule, t_end, output, overwrite,
             kinks, h_max, lte_tol, newton_tol, gains_file, scale, step, alpha, T, tau, m_bar, as_json, case_opts):
    """Simulate one fault, a contingency of a contingency file or an undisturbed run, and
    report the stability metric and the security criteria (exit 3 if unstable, failed,
    incomplete - a fault never cleared or a run that ends before the metric window
    does - or, for a file that states criteria, a criterion violated)."""
    from dataclasses import replace

    from pfscreen.studies.criteria import Criteria
    from pfscreen.studies.simulate import Simulator, run_end
    from pfscreen.studies.metrics import normalize_summary
    install_signals()
    check_common(step, alpha, T, tau, m_bar, scale)
    limits.positive("--t-end", t_end, hi=limits.MAX_TIME)
    limits.positive("--fault-x", fault_x, hi=limits.MAX_NUMBER)
    check_output(output)
    if cont_file and fault_spec:
        raise InputError("give --fault or --contingency, not both", None, "--contingency")
    if cont_name and not cont_file:
        raise InputError("--name chooses a contingency of --contingency FILE", None, "--name")
    case, gains = prepare_case(case_name, gains_file, scale, case_opts)
    fault = _parse_fault(fault_spec, case) if fault_spec else None
    if fault is not None and fault_x is not None:
        fault = replace(fault, x=fault_x)
    cont = _contingency(cont_file, cont_name, case) if cont_file else None
    events = cont.sequence(case) if cont is not None else []
    t_fault_clear = case.fault_time + fault.duration if fault is not None else None
    events += [_parse_trip(t, case, t_fault_clear) for t in trips]
    criteria = (cont.criteria if cont is not None else Criteria()).with_rule(stability_rule)
    judge = cont is not None and cont.judge
    mopts = metric_options(case, alpha, T, tau, m_bar)
    limits.check_case(case, mopts)
    t_clear = max([case.fault_time + (fault.duration if fault else 0.0)] + [e.t for e in events])
    limits.run_length(t_end if t_end is not None else run_end(t_clear, t_clear, mopts.T, criteria), step,
                      states=limits.case_variables(case), name="--t-end" if t_end is not None else "run length")
    opts = integrator_options(step, kinks, h_max, lte_tol, newton_tol)
    options = {"fault": fault_spec, "fault_x": fault_x, "t_end": t_end, "step": step, "kinks": kinks,
               "h_max": h_max, "lte_tol": lte_tol if h_max else None, "newton_tol": newton_tol,
               "scale": scale or 1.0,
               "metric": mopts.__dict__, "gains": case.gains(), "contingency": cont_file, "name": cont_name,
               "trips": list(trips), "stability_rule": criteria.stability.rule, **case_opts.given()}
    sim = Simulator(case, opts, mopts)
    notes = sim.system.init_notes
    report_init_notes(notes)
    out = None
    if output:
        from pfscreen.store.results import ResultFile, case_inputs, inputs_digest
        out = ResultFile(output, "simulate", overwrite=overwrite, options=options, case=case, init_notes=notes,
                         digest=inputs_digest(case_inputs(case, notes), case.scale, case.gains(),
                                              options)).__enter__()
    try:
        res = sim.run(fault, t_end=t_end, events=events, criteria=criteria)
        summary = normalize_summary(res.summary(), res.t_clear, float(res.t[-1]), res.t_clear + mopts.T)
        summary.update({"case": case.name, "scale": case.scale, "gains": case.gains(),
                        "t_end": float(res.t[-1]), "output": output,
                        "contingency": cont.name if cont is not None else None,
                        "events": [f"{e.t:g} s {e.action} {e.target}" + (f" (end {e.end})" if e.end else "")
                                   for e in sorted(res_events(fault, events, case), key=lambda e: e.t)],
                        "criteria_judged": judge, **provenance(case, notes)})
        if out is not None:
            from pfscreen.store.results import trajectory_bytes, write_trajectory
            name = (cont.name if cont is not None else f"fault_bus{fault.bus}_{fault.duration:g}s" if fault
                    else "events" if events else "undisturbed")
            with out.guard(trajectory_bytes(res)):
                write_trajectory(out.h5.create_group("runs").create_group(name), res, summary=summary)
            out.finish()
    finally:
        if out is not None:
            out.__exit__(*sys.exc_info())
    if as_json:
        emit_json(summary)
    else:
        render.print_simulation(summary)
    failed = judge and any(v["status"] == "fail" for v in (summary.get("criteria") or {}).values())
    sys.exit(EXIT_OK if summary["status"] == "ok" and not failed else EXIT_VIOLATION)


def res_events(fault, events, case):
    """Every event of a simulate run (the fault's two and the others)."""
    return (fault.events(case) if fault is not None else []) + list(events)


def _faults_and_case(case_name, faults_name, gains_file, scale, need_thresholds: str | None = None,
                     case_opts=None):
    from pfscreen.io.contingencies import load_contingencies
    case, _ = prepare_case(case_name, gains_file, scale, case_opts)
    cset = load_contingencies(faults_name)
    for w in cset.check_against(case):
        click.echo(f"pfscreen: warning: {w}", err=True)
    if need_thresholds is not None:
        missing = [c.name for c in cset if c.threshold is None and not c.judge]
        if missing:
            raise InputError(f"no threshold for {', '.join(missing)}{need_thresholds}", cset.file, "contingencies")
    return case, cset


@main.command()
@click.argument("case_name", metavar="CASE")
@click.argument("faults_name", metavar="FAULTS")
@click.option("-j", "--jobs", type=int, default=None, help="Worker processes (default min(2, CPUs)).")
@click.option("--cct", "do_cct", is_flag=True, help="Find each contingency's critical clearing time by bisection.")
@click.option("--cct-tol", type=float, default=1e-3, show_default=True, help="CCT tolerance, s.")
@click.option("--scan", metavar="START:STOP:STEP",
              help="Penalty against fault duration for each contingency (with its CCT).")
@click.option("--calibrate-thresholds", is_flag=True,
              help="Set each P̄ to the penalty at --calibrate-fraction × its CCT; write them to --write-faults.")
@click.option("--calibrate-fraction", type=float, default=0.9, show_default=True)
@click.option("--write-faults", type=click.Path(dir_okay=False),
              help="Fault file to write with the calibrated thresholds (default FAULTS-calibrated.yaml here).")
@click.option("--save-trajectories", type=click.Choice(["none", "violations", "all"]), default="none",
              show_default=True)
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="HDF5 result file.")
@click.option("--overwrite", is_flag=True, help="Replace existing output files (the result and --write-faults).")
@click.option("--resume", is_flag=True, help="Finish an interrupted run in -o without redoing finished work.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar.")
@click.option("--stability-rule", type=click.Choice(["spread", "coi"]), default=None,
              help="Override the file's stability rule (default spread: 180° at the first swing; coi: a pole "
                   "slipped against the centre of inertia); the CCTs use it too.")
@click.option("--kinks", type=click.Choice(["locate", "step", "step-limits"]), default="locate", show_default=True,
              help="Windup clips and min/max selectors crossed inside a step: end the step there (locate) or step "
                   "over them (step: second order still, fewer factorizations); step-limits also steps over the "
                   "non-windup limits (the state is put on its limit at the step's end). docs/validation.md gives "
                   "the cost in accuracy.")
@step_growth_options
@common_case_options
@case_source_options
@guarded
@executor_options
def screen(case_name, faults_name, jobs, do_cct, cct_tol, scan, calibrate_thresholds, calibrate_fraction,
           write_faults, save_trajectories, output, overwrite, resume, quiet, stability_rule, kinks, h_max, lte_tol,
           newton_tol, gains_file, scale, step,
           alpha, T, tau, m_bar, as_json, case_opts, executor):
    """Screen every contingency of FAULTS: penalties, margins, P_sys, the security criteria
    and the ranking by severity (exit 3 if a margin is violated, a run is unstable,
    failed or incomplete, or - where the file states criteria - a criterion is violated)."""
    from pfscreen.io.contingencies import write_contingencies
    from pfscreen.store.files import check_side_output
    from pfscreen.studies.screening import check_screen_options, parse_scan
    from pfscreen.studies.screening import screen as run_screen
    install_signals()
    check_common(step, alpha, T, tau, m_bar, scale)
    limits.jobs(jobs)
    if resume and not output:
        raise InputError("--resume needs the output file (-o) of the run to finish", None, "--resume")
    check_output(output)
    case, cset = _faults_and_case(case_name, faults_name, gains_file, scale,
                                  None if calibrate_thresholds else ": set 'threshold' per contingency or in "
                                  "'defaults', or use --calibrate-thresholds", case_opts)
    scan_d = parse_scan(scan) if scan else None
    do_cct = do_cct or scan_d is not None      # a scan marks each contingency's CCT
    mopts = metric_options(case, alpha, T, tau, m_bar)
    opts = integrator_options(step, kinks, h_max, lte_tol, newton_tol)
    check_screen_options(case, cset, mopts, opts, cct_tol=cct_tol, calibrate_fraction=calibrate_fraction,
                         scan=scan_d)
    wf = None
    if calibrate_thresholds:
        wf = write_faults or f"{Path(cset.file).stem}-calibrated.yaml"
        check_side_output(wf, overwrite=overwrite, inputs=(cset.file, case.file, gains_file, output,
                                                           *(f for f, _ in case.sources)),
                          what="calibrated fault file")
    notes = initial_point(case)
    gains = list(case.gains().values())
    options = {"step": step, "kinks": kinks, "h_max": h_max, "lte_tol": lte_tol if h_max else None,
               "newton_tol": newton_tol,
               "scale": case.scale, "metric": mopts.__dict__, "gains": case.gains(),
               "cct": do_cct, "cct_tol": cct_tol, "scan": scan, "calibrate": calibrate_thresholds,
               "calibrate_fraction": calibrate_fraction, "save_trajectories": save_trajectories,
               **({"stability_rule": stability_rule} if stability_rule else {}), **case_opts.given()}
    n_work = len(cset) * (1 + (do_cct or calibrate_thresholds) + calibrate_thresholds
                          + (len(scan_d) if scan_d is not None else 0))
    prog = Progress(n_work, "screening", quiet)
    rf = None
    try:
        if output:
            from pfscreen.store.studies import screen_file
            rf = screen_file(output, case, cset, options, m_bar=mopts.m_bar,
                             n_scan=len(scan_d) if scan_d is not None else 0, overwrite=overwrite,
                             resume=resume, init_notes=notes).__enter__()
        from pfscreen.store.studies import ScreenRecorder, write_screen
        done = (rf.done or {}) if rf is not None else {}
        prog.advance(len(done))
        res = run_screen(case, cset, gains=gains, jobs=jobs, cct=do_cct, cct_tol=cct_tol, scan=scan_d,
                         calibrate=calibrate_thresholds, calibrate_fraction=calibrate_fraction,
                         keep_trajectories=save_trajectories, done=done,
                         on_result=ScreenRecorder(rf, cset, save_trajectories, prog.advance),
                         options=opts, metric=mopts, rule=stability_rule, executor=executor)
        if rf is not None:
            write_screen(rf, res)
            rf.finish()
    finally:
        prog.close()
        if rf is not None:
            rf.__exit__(*sys.exc_info())
    summary = res.summary()
    summary.update({"case": case.name, "faults": str(cset.file), "scale": case.scale, "gains": case.gains(),
                    "output": output, **provenance(case, notes)})
    if calibrate_thresholds:
        cmd = " ".join(["pfscreen"] + sys.argv[1:])
        write_contingencies(wf, cset, [c.threshold for c in res.contingencies],
                            comment=f"Thresholds calibrated by: {cmd}\n"
                                    f"Rule: P̄ = penalty of the fault cleared at {calibrate_fraction:g} × its CCT "
                                    f"(case {case.name}, scale {case.scale:g}).\n"
                                    + "CCTs (s): " + ", ".join(f"{c.name} {c.cct:.3f}" for c in res.contingencies),
                            overwrite=True)
        summary["calibrated_faults_file"] = wf
    if as_json:
        emit_json(summary)
    else:
        render.print_screen(summary, do_cct or calibrate_thresholds)
    sys.exit(EXIT_OK if res.all_within and res.all_secure else EXIT_VIOLATION)


@main.command()
@click.argument("case_name", metavar="CASE")
@click.argument("faults_name", metavar="FAULTS")
@click.option("-j", "--jobs", type=int, default=None, help="Worker processes (default min(2, CPUs)).")
@click.option("--warm-start", type=click.Path(dir_okay=False),
              help="Start from these gains (gains YAML or an optimize/sweep result .h5).")
@click.option("--bounds", default=None, metavar="LO:HI", help="Bounds on every gain (default -5:5).")
@click.option("--max-iterations", type=int, default=60, show_default=True,
              help="Objective evaluations per optimization stage.")
@click.option("--max-simulations", type=int, default=20000, show_default=True, help="Simulation budget.")
@click.option("--fd-step", type=float, default=5e-3, show_default=True, help="Finite-difference step on λ.")
@click.option("--gradient", type=click.Choice(["adjoint", "fd"]), default="adjoint", show_default=True,
              help="Gradients: exact (adjoint, one run per contingency) or forward differences (one run per gain).")
@click.option("--gains-for", "gains_for", multiple=True, metavar="SEL",
              help="Add the default feedback (docs/gradients.md) to the units selected: area=A[,B], kv>=KV, "
                   "kv<=KV, kv=LO-HI, gen=NAME[,NAME] (repeatable: all must hold); units with feedback keep it.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="HDF5 result file (gains YAML beside it).")
@click.option("--gains-out", type=click.Path(dir_okay=False), help="Gains YAML to write (default OUT.gains.yaml).")
@click.option("--overwrite", is_flag=True, help="Replace existing output files (the result and the gains YAML).")
@click.option("-q", "--quiet", is_flag=True, help="No progress display.")
@common_case_options
@case_source_options
@guarded
@executor_options
def optimize(case_name, faults_name, jobs, warm_start, bounds, max_iterations, max_simulations, fd_step,
             gradient, gains_for, output, gains_out, overwrite, quiet, gains_file, scale, step, alpha, T, tau, m_bar,
             as_json, case_opts, executor):
    """Optimize the power-flow feedback gains until P_sys = 0 (exit 3 if not reached)."""
    from pfscreen.io.gains import write_gains
    from pfscreen.engine.integrator import Options
    from pfscreen.store.files import check_side_output
    from pfscreen.studies.optimization import CCT_MAX, DEFAULT_BOUND, OptimizeOptions
    from pfscreen.studies.optimization import optimize as run_opt
    install_signals()
    check_common(step, alpha, T, tau, m_bar, scale)
    check_optimizer(max_iterations, max_simulations, fd_step)
    limits.jobs(jobs)
    if gains_file and warm_start:
        raise InputError("give --gains or --warm-start, not both", None, "--warm-start")
    check_output(output)
    case, _ = prepare_case(case_name, gains_file or warm_start, scale, case_opts, gains_for)
    _need_gains(case)
    cset = _load_faults(faults_name, case)
    lo, hi = parse_bounds(bounds) if bounds else (-DEFAULT_BOUND, DEFAULT_BOUND)
    mopts = metric_options(case, alpha, T, tau, m_bar)
    limits.check_case(case, mopts, step, max(cset.span(case), CCT_MAX))
    gpath = gains_out or (str(output)[:-3] + ".gains.yaml" if output and str(output).endswith(".h5")
                          else (f"{output}.gains.yaml" if output else None))
    if gpath:
        check_side_output(gpath, overwrite=overwrite, inputs=(case.file, cset.file, warm_start, gains_file, output,
                                                              *(f for f, _ in case.sources)),
                          what="gains file")
    notes = initial_point(case)     # the operating point must exist (power flow, governor limits)
    lam0 = np.array(list(case.gains().values()))
    if np.any(lam0 < lo) or np.any(lam0 > hi):
        raise InputError(f"the starting gains lie outside the bounds {lo:g}:{hi:g}", None, "--bounds")
    oo = OptimizeOptions(bounds=(lo, hi), fd_step=fd_step, max_iterations=max_iterations,
                         max_simulations=max_simulations, gradient=gradient)
    options = {"step": step, "scale": case.scale, "metric": mopts.__dict__, "initial_gains": case.gains(),
               "warm_start": warm_start, "bounds": [lo, hi], "fd_step": fd_step, "gradient": gradient,
               "gains_for": list(gains_for), "max_iterations": max_iterations, "max_simulations": max_simulations,
               **case_opts.given()}
    quiet = quiet or not sys.stderr.isatty()
    names = case.gain_names()
    rf = rec = None
    if output:
        from pfscreen.store.studies import OptimizeRecorder, optimize_file
        rf = optimize_file(output, case, cset, options, overwrite=overwrite, init_notes=notes).__enter__()
        rec = OptimizeRecorder(rf, cset)

    def on_iter(r):
        if not quiet:
            click.echo(f"  eval {r['iteration']:3d}  P_sys {r['p_sys']:.6f}  sims {r['simulations']:5d}  "
                       f"{r['wall_s']:6.1f} s", err=True)
        if rec is not None:
            rec.iteration(r)

    def on_event(ev):
        if not quiet:
            click.echo("  " + ", ".join(f"{k}: {v}" for k, v in ev.items() if k != "continuation"), err=True)
        if rec is not None:
            rec.event(ev)

    try:
        if rf is not None:
            from pfscreen.store.results import write_gains_group
            with rf.guard():
                write_gains_group(rf.h5, names, lam0)
        res = run_opt(case, cset, gains=lam0, jobs=jobs, opts=oo, on_iteration=on_iter, on_event=on_event,
                      options=Options(h=step), metric=mopts, executor=executor)
        if rf is not None:
            from pfscreen.store.studies import write_optimize
            write_optimize(rf, res, cset, names, lam0)
            rf.finish()
        if gpath:
            write_gains(gpath, res.gains, comment=f"pfscreen optimize {case.name} {cset.file} (scale {case.scale:g}); "
                                                  f"P_sys = {res.p_sys:.6g}, {res.stop_reason}", overwrite=True)
    finally:
        if rf is not None:
            rf.__exit__(*sys.exc_info())
    summary = res.summary()
    summary.update({"case": case.name, "faults": str(cset.file), "scale": case.scale, "output": output,
                    "gains_file": gpath, "initial_gains": dict(zip(names, lam0.tolist())),
                    **provenance(case, notes)})
    if as_json:
        emit_json(summary)
    else:
        render.print_optimize(summary)
    sys.exit(EXIT_OK if res.converged else EXIT_VIOLATION)


def _need_gains(case) -> None:
    if not case.gain_names():
        raise InputError("the case has no monitored branches, so there are no gains to optimize"
                         + (" (a PSS/E case gets them from a YAML overlay, `feedback:` in docs/case-format.md, "
                               "or from --gains-for, docs/gradients.md)"
                            if case.sources else ""), case.file, "generators[].feedback")


def _load_faults(faults_name, case):
    from pfscreen.io.contingencies import load_contingencies
    cset = load_contingencies(faults_name)
    cset.check_against(case)
    cset.require_thresholds()
    return cset


@main.command("sweep-load")
@click.argument("case_name", metavar="CASE")
@click.argument("faults_name", metavar="FAULTS")
@click.option("--scales", required=True, metavar="START:STOP:STEP", help="Load scales, e.g. 0.5:1.35:0.05.")
@click.option("-j", "--jobs", type=int, default=None, help="Worker processes (default min(2, CPUs)).")
@click.option("--warm-start", type=click.Path(dir_okay=False), help="Initial gains (YAML or result .h5).")
@click.option("--bounds", default=None, metavar="LO:HI", help="Bounds on every gain (default -5:5).")
@click.option("--max-iterations", type=int, default=60, show_default=True)
@click.option("--max-simulations", type=int, default=20000, show_default=True, help="Budget per re-optimization.")
@click.option("--gradient", type=click.Choice(["adjoint", "fd"]), default="adjoint", show_default=True,
              help="Gradients: exact (adjoint, one run per contingency) or forward differences (one run per gain).")
@click.option("--gains-for", "gains_for", multiple=True, metavar="SEL",
              help="Add the default feedback (docs/gradients.md) to the units selected: area=A[,B], kv>=KV, "
                   "kv<=KV, kv=LO-HI, gen=NAME[,NAME] (repeatable: all must hold); units with feedback keep it.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="HDF5 result file.")
@click.option("--overwrite", is_flag=True)
@click.option("--resume", is_flag=True, help="Continue an interrupted sweep in -o.")
@click.option("-q", "--quiet", is_flag=True)
@common_case_options
@case_source_options
@guarded
@executor_options
def sweep_load(case_name, faults_name, scales, jobs, warm_start, bounds, max_iterations, max_simulations, gradient,
               gains_for, output, overwrite, resume, quiet, gains_file, scale, step, alpha, T, tau, m_bar, as_json,
               case_opts, executor):
    """Grow the load and re-optimize the gains whenever a margin is hit (the paper's Fig. 7)."""
    from pfscreen.engine.integrator import Options
    from pfscreen.store.studies import SweepRecorder, sweep_file, write_sweep
    from pfscreen.studies.optimization import CCT_MAX, DEFAULT_BOUND, OptimizeOptions
    from pfscreen.studies.sweep import parse_scales, sweep
    install_signals()
    if scale is not None:
        raise InputError("sweep-load sets the scale itself; use --scales", None, "--scale")
    if gains_file and warm_start:
        raise InputError("give --gains or --warm-start, not both", None, "--warm-start")
    check_common(step, alpha, T, tau, m_bar)
    check_optimizer(max_iterations, max_simulations)
    limits.jobs(jobs)
    if resume and not output:
        raise InputError("--resume needs the output file (-o) of the run to finish", None, "--resume")
    check_output(output)
    svals = parse_scales(scales)
    case, _ = prepare_case(case_name, gains_file or warm_start, None, case_opts, gains_for)
    _need_gains(case)
    cset = _load_faults(faults_name, case)
    lo, hi = parse_bounds(bounds) if bounds else (-DEFAULT_BOUND, DEFAULT_BOUND)
    oo = OptimizeOptions(bounds=(lo, hi), max_iterations=max_iterations, max_simulations=max_simulations,
                         gradient=gradient)
    mopts = metric_options(case, alpha, T, tau, m_bar)
    limits.check_case(case, mopts, step, max(cset.span(case), CCT_MAX))
    lam0 = list(case.gains().values())
    options = {"scales": scales, "step": step, "metric": mopts.__dict__, "initial_gains": case.gains(),
               "bounds": [lo, hi], "max_iterations": max_iterations, "max_simulations": max_simulations,
               "gradient": gradient, "gains_for": list(gains_for), **case_opts.given()}
    notes: list = []         # limits widened at t = 0 depend on the scale: each scale's are in its record
    quiet = quiet or not sys.stderr.isatty()
    prog = Progress(len(svals), "load sweep", quiet)
    rf = None
    names = case.gain_names()
    try:
        if output:
            rf = sweep_file(output, case, cset, options, svals, m_bar=mopts.m_bar, overwrite=overwrite,
                            resume=resume, init_notes=notes).__enter__()
        done = rf.done if rf is not None else None
        if done:
            prog.advance(len(done["scales"]))
        shown: list = []

        def progress(rec):
            if rec.init_notes and rec.init_notes != shown:
                click.echo(f"pfscreen: note: at scale {rec.scale:g}:", err=True)
                report_init_notes(rec.init_notes)
                shown[:] = rec.init_notes
            prog.advance(label=f"scale {rec.scale:g}: set {rec.active_set}" + (" (re-optimized)" if rec.optimized
                                                                                  else ""))
        on_scale = SweepRecorder(rf, progress)
        res = sweep(case, cset, svals, gains=lam0, jobs=jobs, opts=oo, done=done, on_scale=on_scale,
                    options=Options(h=step), metric=mopts, executor=executor)
        if rf is not None:
            write_sweep(rf, res, names)
            rf.finish()
    finally:
        prog.close()
        if rf is not None:
            rf.__exit__(*sys.exc_info())
    summary = res.summary()
    summary.update({"case": case.name, "faults": str(cset.file), "output": output, **provenance(case, notes)})
    if as_json:
        emit_json(summary)
    else:
        render.print_sweep(summary)
    sys.exit(EXIT_OK if res.all_held else EXIT_VIOLATION)


@main.command()
@click.argument("case_name", metavar="CASE")
@click.option("--kind", required=True, type=click.Choice(["lines", "buses", "generators"]),
              help="Lines: a fault at each end (or the middle) cleared by opening the line; buses: a bus fault "
                   "cleared without opening; generators: each unit tripped.")
@click.option("--kv-min", type=float, default=None, help="Only elements whose buses are at or above this base kV.")
@click.option("--clearing", type=float, default=5.0, show_default=True, help="Clearing time (near end), cycles.")
@click.option("--remote-clearing", type=float, default=None,
              help="Remote-end clearing time of a line fault at an end, cycles (default: --clearing).")
@click.option("--faults-at", type=click.Choice(["ends", "mid"]), default="ends", show_default=True,
              help="Line faults at both ends (two contingencies per line) or at the middle (one).")
@click.option("--stability-rule", type=click.Choice(["spread", "coi"]), default="spread", show_default=True,
              help="The stability rule written into the list's criteria.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Contingency file to write.")
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary on stdout.")
@case_source_options
@guarded
def contingencies(case_name, kind, kv_min, clearing, remote_clearing, faults_at, stability_rule,
                  output, overwrite, as_json, case_opts):
    """Write the N-1 contingency list of CASE (a YAML case or a PSS/E RAW file) as a
    contingency file, with the security criteria it is to be judged by. Elements whose
    loss islands part of the grid are kept and marked islanding."""
    from pfscreen.store.files import check_side_output, write_text_atomic
    from pfscreen.studies.criteria import Criteria
    from pfscreen.studies.nminus1 import generate, to_yaml
    install_signals()
    limits.number("--kv-min", kv_min, lo=0.0, hi=limits.MAX_NUMBER)
    for name, v in (("--clearing", clearing), ("--remote-clearing", remote_clearing)):
        limits.positive(name, v, hi=limits.MAX_TIME * 60)
    check_side_output(output, overwrite=overwrite, inputs=(case_name, *case_opts.dyr), what="contingency file")
    from pfscreen.cli.case_source import read_case
    case = read_case(case_name, case_opts, dynamics=False)
    n1 = generate(case, kind, kv_min=kv_min, clearing=clearing, remote_clearing=remote_clearing, faults_at=faults_at)
    if not len(n1):
        why = "; ".join(f"{n} {k}" for k, n in n1.skipped.items()) or "none in the case"
        raise InputError(f"no {kind} to list ({why})", None, "--kind")
    f = case.freq_hz
    crit = Criteria().with_rule(stability_rule)
    from dataclasses import replace
    crit = replace(crit, frequency=replace(crit.frequency, floor_hz=round(59.6 * f / 60.0, 4)))
    cmd = " ".join(["pfscreen"] + sys.argv[1:])
    comment = (f"N-1 {kind} of {case.name} ({len(n1)} contingencies) written by: {cmd}\n"
               + (f"Fault at t = {case.fault_time:g} s, cleared after {clearing:g} cycles"
                  + (f" (remote end {remote_clearing:g} cycles)" if kind == "lines" and remote_clearing else "")
                  if kind != "generators" else f"Units tripped at t = {case.fault_time:g} s")
               + ".\n" + (f"Left out: " + ", ".join(f"{n} {k}" for k, n in n1.skipped.items()) + ".\n"
                          if n1.skipped else "")
               + (f"{n1.islanding} contingencies island part of the grid (marked islanding).\n" if n1.islanding
                  else ""))
    write_text_atomic(output, to_yaml(n1, crit, comment), overwrite=True, what="contingency file")
    summary = {"case": case.name, "kind": kind, "contingencies": len(n1), "islanding": n1.islanding,
               "skipped": n1.skipped, "output": output}
    if as_json:
        emit_json(summary)
    else:
        click.echo(f"{output}: {len(n1)} contingencies ({kind}"
                   + (f", {n1.islanding} islanding" if n1.islanding else "")
                   + (f"; left out: " + ", ".join(f"{n} {k}" for k, n in n1.skipped.items()) if n1.skipped else "")
                   + ")")


@main.command()
@click.argument("result", metavar="RESULT.h5", type=click.Path(dir_okay=False))
@click.option("-o", "--output-dir", "outdir", type=click.Path(file_okay=False),
              help="Directory for the PNG files (default: the result file's directory).")
@click.option("--bus", type=int, default=1, show_default=True, help="Bus whose voltage is drawn with trajectories.")
@click.option("--prefix", default="", help="Prepended to every file name (e.g. fig4_).")
@click.option("--dpi", type=int, default=120, show_default=True, help="Resolution of the PNG files.")
@click.option("--json", "as_json", is_flag=True, help="Print the list of files written as JSON.")
@guarded
def plot(result, outdir, bus, prefix, dpi, as_json):
    """Draw the figures that fit RESULT.h5 (any pfscreen result file) as PNG files.

    simulate/screen trajectories: speeds and a bus voltage (Figs. 4-5); screen scans:
    penalty against fault duration (Fig. 3); fig6: the same per gain set (Fig. 6); sweep:
    penalties against load scale (Fig. 7) and gains against load scale (Fig. 8b);
    optimize: P_sys and gains per evaluation. Needs matplotlib: pip install 'pfscreen[plot]'.
    """
    from pfscreen.plotting import plot_file
    install_signals()
    if dpi < 10:
        raise InputError(f"must be at least 10, got {dpi}", None, "--dpi")
    limits.integer("--dpi", dpi, lo=10, hi=2400)
    files = plot_file(result, outdir, bus=bus, prefix=prefix, dpi=dpi)
    if as_json:
        emit_json({"result": str(result), "files": [str(f) for f in files]})
    else:
        for f in files:
            click.echo(str(f))


from pfscreen.cli.case_commands import convert, info  # noqa: E402

main.add_command(info)
main.add_command(convert)


if __name__ == "__main__":  # pragma: no cover
    main()
