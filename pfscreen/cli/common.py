"""What every command shares: exit codes, error handling, signals, option checks.

Exit codes: 0 success (stable / every margin kept), 3 completed but a contingency is
unstable, incomplete or violates its margin, 2 bad input (or an output file that cannot
be written), 1 internal error, 130 interrupted (Ctrl-C or SIGTERM; finished results are
kept).
"""

from __future__ import annotations

import functools
import json
import math
import os
import signal
import sys

import click

from pfscreen import limits
from pfscreen.errors import ClusterError, InputError, OutputError, PowerFlowError

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_VIOLATION, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
INTERRUPTED_MSG = "pfscreen: interrupted; finished results are in the output file"


def _fail(msg: str, code: int):
    click.echo(f"pfscreen: error: {msg}", err=True)
    sys.exit(code)


def _debug_env() -> bool:
    return os.environ.get("PFSCREEN_DEBUG", "") not in ("", "0")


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
        except ClusterError as exc:
            _fail(f"Dask cluster: {exc}", EXIT_INTERNAL)
        except KeyboardInterrupt:
            click.echo(INTERRUPTED_MSG, err=True)
            sys.exit(EXIT_INTERRUPTED)
        except click.exceptions.Exit:
            raise
        except MemoryError:
            _fail("out of memory (see docs/limits.md for the bounds on run sizes)", EXIT_INTERNAL)
        except Exception as exc:  # noqa: BLE001 - last line of defence, see --debug
            if "--debug" in sys.argv or _debug_env():
                raise
            _fail(f"internal error: {type(exc).__name__}: {exc} (run with PFSCREEN_DEBUG=1 for a traceback)",
                  EXIT_INTERNAL)
    return wrapper


# ---------------------------------------------------------------------------------
# signals and the end of the process

def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def install_signals() -> None:
    """SIGTERM (a cron timeout, kill) ends the run like Ctrl-C: results so far are kept."""
    if signal.getsignal(signal.SIGTERM) is not _raise_interrupt:
        signal.signal(signal.SIGTERM, _raise_interrupt)
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        pass                          # started in the background with SIGINT ignored: keep it so
    else:
        signal.signal(signal.SIGINT, _raise_interrupt)


class Group(click.Group):
    """The ``pfscreen`` group: Ctrl-C or SIGTERM anywhere, even while click parses the
    command line, is exit 130 with one line; run as a program (``__call__``), the process
    ends with ``os._exit`` after flushing its output, so nothing runs at interpreter
    shutdown (no pool joins, no "Exception ignored" messages, no late interrupts)."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
            code = rv if isinstance(rv, int) else EXIT_OK
        except click.exceptions.Exit as e:
            code = e.exit_code
        except click.ClickException as e:
            e.show()
            code = e.exit_code
        except (click.exceptions.Abort, KeyboardInterrupt):
            click.echo(INTERRUPTED_MSG, err=True)
            code = EXIT_INTERRUPTED
        if standalone_mode:
            sys.exit(code)
        return code

    def __call__(self, *args, **kwargs):
        install_signals()
        code = EXIT_INTERNAL
        try:
            try:
                self.main(*args, **kwargs)
                code = EXIT_OK
            except SystemExit as e:
                code = e.code if isinstance(e.code, int) else (EXIT_OK if e.code is None else EXIT_INTERNAL)
                if not isinstance(e.code, (int, type(None))):
                    click.echo(str(e.code), err=True)
            except KeyboardInterrupt:
                click.echo(INTERRUPTED_MSG, err=True)
                code = EXIT_INTERRUPTED
        except KeyboardInterrupt:         # while reporting the end
            code = EXIT_INTERRUPTED
        finally:
            code = _finish(code)
        os._exit(code)


def _finish(code: int) -> int:
    """Block the interrupt signals, flush stdout and stderr, and report an interrupt
    that arrived meanwhile as 130."""
    try:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    except (AttributeError, OSError, ValueError):
        pass
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass                   # a closed pipe (pfscreen ... | head): nothing more to say
    try:
        pending = signal.sigpending()
        if signal.SIGINT in pending or signal.SIGTERM in pending:
            code = EXIT_INTERRUPTED
    except (AttributeError, OSError):
        pass
    return code


# ---------------------------------------------------------------------------------
# JSON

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


# ---------------------------------------------------------------------------------
# options shared by the simulating commands, and their checks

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


def step_growth_options(fn):
    """``--h-max``, ``--lte-tol`` (steps that grow where the local error allows) and
    ``--newton-tol``, for a command that only simulates (a gradient needs the fixed step
    and the tight Newton tolerance its central-difference checks were made at)."""
    fn = click.option("--newton-tol", type=float, default=1e-8, show_default=True,
                      help="Newton's convergence tolerance on the largest update of a bus voltage or machine state "
                           "(pu, rad); the states of exciters, governors and stabilizers to 100 times it.")(fn)
    fn = click.option("--lte-tol", type=float, default=1e-5, show_default=True,
                      help="With --h-max: the local error a longer step may make, on the bus voltages (pu) and "
                           "rotor angles (rad).")(fn)
    return click.option("--h-max", type=float, default=None,
                        help="Let a step grow, doubling, up to this many s where its estimated local error leaves "
                             "room (quiet stretches: before the event, a decaying tail); events and crossings, "
                             "located or stepped over, bring it back to --step. Default: a fixed --step. "
                             "docs/validation.md gives the cost in accuracy.")(fn)


def integrator_options(step, kinks, h_max, lte_tol, newton_tol):
    """The integrator's Options from the command line, the growth checked against --step."""
    from pfscreen.engine.integrator import Options
    limits.number("--h-max", h_max, lo=step, hi=limits.MAX_STEP)
    limits.positive("--lte-tol", lte_tol, hi=1.0)
    limits.number("--newton-tol", newton_tol, lo=1e-14, hi=1e-3)
    return Options(h=step, locate_kinks=kinks == "locate", locate_limits=kinks != "step-limits", h_max=h_max or 0.0,
                   lte_tol=lte_tol, tol=newton_tol)


def executor_options(fn):
    """``--executor local|dask`` and ``--scheduler ADDRESS`` for a command that runs many
    simulations; the command receives ``executor`` (an ExecutorSpec), checked against
    its ``jobs``. Apply below ``@guarded``."""
    @functools.wraps(fn)
    def wrapper(*a, executor=None, scheduler=None, **kw):
        kw["executor"] = executor_spec(executor, scheduler, kw.get("jobs"))
        return fn(*a, **kw)
    wrapper = click.option("--scheduler", metavar="ADDRESS", default=None,
                           help="Address of a running Dask scheduler (tcp://HOST:8786); implies --executor dask. "
                                "Without it, --executor dask starts a local cluster of -j workers.")(wrapper)
    return click.option("--executor", type=click.Choice(["local", "dask"]), default=None,
                        help="Run the simulations in the local process pool (default) or on a Dask cluster "
                             "(pip install 'pfscreen[dask]'; docs/cluster.md).")(wrapper)


def executor_spec(executor, scheduler, jobs):
    """The ExecutorSpec of ``--executor``/``--scheduler``; ``-j`` sizes the local pool or a
    LocalCluster, not a cluster given by its address."""
    from pfscreen.run.executor import ExecutorSpec
    if executor is None:
        executor = "dask" if scheduler is not None else "local"
    if scheduler is not None and jobs is not None:
        raise InputError("the workers of a running cluster are set where it is started; drop -j", None,
                         "--scheduler")
    return ExecutorSpec(executor, scheduler)


def check_common(step, alpha, T, tau, m_bar, scale=None) -> None:
    """Finite, sign and range of the shared numeric options (docs/limits.md)."""
    limits.number("--step", step, lo=limits.MIN_STEP, hi=limits.MAX_STEP)
    limits.number("--alpha", alpha, lo=0.0)
    limits.positive("--window", T, hi=limits.MAX_TIME)
    limits.positive("--tau", tau, hi=limits.MAX_TIME)
    limits.positive("--m-bar", m_bar, hi=limits.MAX_NUMBER)
    limits.positive("--scale", scale, hi=limits.MAX_SCALE)


def check_optimizer(max_iterations, max_simulations, fd_step=None) -> None:
    limits.integer("--max-iterations", max_iterations, lo=1, hi=limits.MAX_ITERATIONS)
    limits.integer("--max-simulations", max_simulations, lo=1, hi=limits.MAX_SIMULATIONS)
    limits.positive("--fd-step", fd_step, hi=1.0)


def metric_options(case, alpha, T, tau, m_bar):
    from dataclasses import replace
    m = case.metric
    return replace(m, alpha=m.alpha if alpha is None else alpha, T=m.T if T is None else T,
                   tau=m.tau if tau is None else tau, m_bar=m.m_bar if m_bar is None else m_bar)


def prepare_case(case_name, gains_file, scale, case_opts=None, gains_for=None):
    """Load a case (with the case options of ``cli.case_source``: a RAW file and its DYR
    files, the load model, ...; what reading it dropped is printed), apply --gains-for
    (the default feedback on the units selected, ``case/feedback.py``), --scale and
    --gains; returns (case, gains dict or None)."""
    from pfscreen.cli.case_source import read_case
    from pfscreen.io.gains import load_gains
    case = read_case(case_name, case_opts)
    if gains_for:
        from pfscreen.case.feedback import GainSelection, default_feedback
        case = default_feedback(case, GainSelection.parse(gains_for))
    if scale is not None:
        limits.positive("--scale", scale, hi=limits.MAX_SCALE)
        case = case.scaled(scale)
    gains = None
    if gains_file:
        gains = load_gains(gains_file)
        case = case.with_gains(gains, source=str(gains_file))
    return case, gains


def parse_bounds(text):
    try:
        lo, hi = (float(v) for v in text.split(":"))
    except ValueError:
        raise InputError(f"expected LO:HI, got {text!r}", None, "--bounds") from None
    for v in (lo, hi):
        limits.number("--bounds", v, lo=-limits.MAX_ABS_GAIN, hi=limits.MAX_ABS_GAIN)
    if not lo < hi:
        raise InputError("LO must be below HI", None, "--bounds")
    return lo, hi


def check_output(output) -> None:
    if output is not None:
        from pfscreen.store.results import check_output_path
        check_output_path(output)


class Progress:
    """A rich progress bar on stderr; silent when stderr is not a terminal or --quiet."""

    def __init__(self, total: int, label: str, quiet: bool):
        self.bar = None
        if not quiet and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress as P, TimeElapsedColumn, TextColumn
            self.bar = P(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                         TimeElapsedColumn(), console=Console(stderr=True), transient=True)
            self.bar.start()
            self.task = self.bar.add_task(label, total=total)

    def advance(self, n: int = 1, label: str | None = None):
        if self.bar is not None:
            self.bar.update(self.task, advance=n, **({"description": label} if label else {}))

    def close(self):
        if self.bar is not None:
            self.bar.stop()
