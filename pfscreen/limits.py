"""Bounds on every input: what pfscreen refuses (exit 2) instead of trying.

One place for the limits that keep a run's size, memory and time finite, shared by the
readers (``pfscreen.io``), the studies, the command line and the simulation engine.
Each bound is generous for real studies (the paper's runs use a few hundred steps and a
few dozen scan points) and small enough that an absurd value is refused at once instead
of allocating terabytes or looping for hours. ``docs/limits.md`` lists them.

The checks raise :class:`pfscreen.errors.InputError` naming the option or field.
"""

from __future__ import annotations

import math

import numpy as np

from pfscreen.errors import InputError

# --- files -------------------------------------------------------------------------
MAX_FILE_BYTES = 32 * 2**20          # a YAML input file (case, faults, gains)
MAX_YAML_NODES = 1_000_000           # nodes of a YAML document with every alias expanded
MAX_YAML_DEPTH = 64                  # nesting of mappings and lists in a YAML document
MAX_INTEGER = 2**53                  # |integer| in a YAML file (exact as a float)
MAX_NUMBER = 1e15                    # |number| in a YAML file (pu, MW, s: far beyond any real value)
MAX_CONTINGENCIES = 100_000          # faults in one fault file (a range like 1-100000 counts each)
MAX_EVENTS = 1_000                   # timed actions in one contingency's event list

# --- time and steps ----------------------------------------------------------------
MAX_TIME = 3600.0                    # s: any time (end time, fault time and duration, window T, τ)
MIN_STEP = 1e-5                      # s: the integrator's smallest step
MAX_STEP = 1.0                       # s
MAX_STEPS_PER_RUN = 1_000_000        # nominal steps of one simulation (end time / step)
MAX_TRAJECTORY_BYTES = 2 * 2**30     # memory of one recorded trajectory (all variables)

# --- studies -----------------------------------------------------------------------
MAX_SCAN_POINTS = 10_000             # durations in one --scan
MAX_SWEEP_SCALES = 1_000             # load scales in one --scales
MAX_SCALE = 100.0                    # a load scale
MAX_ABS_GAIN = 1_000.0               # |λ| of a power-flow feedback gain
MAX_JOBS = 256                       # worker processes
MIN_CCT_TOL = 1e-6                   # s: a finer bisection is below the float resolution of a time
MAX_ITERATIONS = 100_000             # --max-iterations
MAX_SIMULATIONS = 100_000_000        # --max-simulations


def _err(name, msg, file=None):
    return InputError(msg, file, name)


def number(name: str, v, *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
           allow_none: bool = True, file: str | None = None) -> float | None:
    """A finite number within [lo, hi] (``lo_open``: strictly above lo), else InputError."""
    if v is None:
        if allow_none:
            return None
        raise _err(name, "a number is required", file)
    if isinstance(v, bool):
        raise _err(name, f"expected a number, got {v!r}", file)
    try:
        x = float(v)
    except (TypeError, ValueError, OverflowError):
        raise _err(name, f"expected a number, got {v!r}", file) from None
    if not math.isfinite(x):
        raise _err(name, f"must be a finite number, got {v!r}", file)
    if lo is not None and (x <= lo if lo_open else x < lo):
        raise _err(name, f"must be {'above' if lo_open else 'at least'} {lo:g}, got {x:g}", file)
    if hi is not None and x > hi:
        raise _err(name, f"must be at most {hi:g}, got {x:g}", file)
    return x


def positive(name: str, v, hi: float | None = None, **kw) -> float | None:
    return number(name, v, lo=0.0, lo_open=True, hi=hi, **kw)


def integer(name: str, v, *, lo: int | None = None, hi: int | None = None) -> int | None:
    if v is None:
        return None
    if isinstance(v, bool) or int(v) != v:
        raise _err(name, f"expected a whole number, got {v!r}")
    v = int(v)
    if lo is not None and v < lo:
        raise _err(name, f"must be at least {lo}, got {v}")
    if hi is not None and v > hi:
        raise _err(name, f"must be at most {hi}, got {v}")
    return v


def jobs(v, name: str = "--jobs") -> int | None:
    """Worker processes: None (default) or 1 ... MAX_JOBS."""
    return integer(name, v, lo=1, hi=MAX_JOBS)


def grid(name: str, text: str, *, max_points: int, unit: str = "", lo_value: float = 0.0,
         hi_value: float = math.inf) -> np.ndarray:
    """``START:STOP:STEP`` as an array of points (0 < START <= STOP, STEP > 0, all finite),
    refused when it holds more than ``max_points`` points or leaves [lo_value, hi_value]."""
    what = f"START:STOP:STEP{' in ' + unit if unit else ''}"
    try:
        a, b, s = (float(v) for v in str(text).split(":"))
    except ValueError:
        raise _err(name, f"expected {what}, got {text!r}") from None
    if not all(math.isfinite(x) for x in (a, b, s)):
        raise _err(name, f"START, STOP and STEP must be finite numbers, got {text!r}")
    if not (0 < a <= b and s > 0):
        raise _err(name, "need 0 < START <= STOP and STEP > 0")
    if b > hi_value or a < lo_value:
        raise _err(name, f"values must lie in [{lo_value:g}, {hi_value:g}], got {text!r}")
    n = (b - a) / s
    if not n < max_points:          # also catches an overflow to inf
        raise _err(name, f"{text!r} has more than {max_points} points (the limit; see docs/limits.md)")
    n = int(math.floor(n + 1e-9)) + 1
    return np.round(a + s * np.arange(n), 10)


def run_length(t_end: float, step: float, *, states: int = 0, name: str = "--t-end") -> None:
    """One simulation from 0 to ``t_end`` with nominal step ``step`` must stay within
    MAX_STEPS_PER_RUN steps and MAX_TRAJECTORY_BYTES of recorded trajectory
    (``states``: variables recorded per step, 0 if unknown)."""
    if not (math.isfinite(t_end) and t_end <= MAX_TIME):
        raise _err(name, f"the run would end at t = {t_end:g} s, beyond the limit of {MAX_TIME:g} s")
    steps = t_end / step
    if steps > MAX_STEPS_PER_RUN:
        raise _err(name, f"{t_end:g} s at a step of {step:g} s is {steps:.3g} steps, more than the limit of "
                         f"{MAX_STEPS_PER_RUN} per run (see docs/limits.md)")
    mem = steps * 1.1 * max(states, 1) * 8
    if mem > MAX_TRAJECTORY_BYTES:
        raise _err(name, f"the trajectory would take {mem / 2**30:.1f} GiB, more than the limit of "
                         f"{MAX_TRAJECTORY_BYTES / 2**30:g} GiB")


def case_variables(case) -> int:
    """A generous estimate of the variables recorded per step for ``case`` (states and
    network values), for :func:`run_length`."""
    return 12 * len(case.generators) + 2 * len(case.buses) + len(case.branches)


def check_case(case, metric=None, step: float | None = None, longest_fault: float = 0.0) -> None:
    """The time bounds of a loaded case (fault time, metric window T and τ) and of the
    longest run it implies (fault time + ``longest_fault`` + T at ``step``)."""
    m = metric or case.metric
    file = getattr(case, "file", None) or None
    number("fault.time", case.fault_time, lo=0.0, hi=MAX_TIME, file=file)
    positive("metric.T", m.T, hi=MAX_TIME, file=file)
    positive("metric.tau", m.tau, hi=MAX_TIME, file=file)
    number("metric.alpha", m.alpha, lo=0.0, file=file)
    positive("metric.m_bar", m.m_bar, file=file)
    if step is not None:
        run_length(case.fault_time + longest_fault + m.T, step, states=case_variables(case), name="run length")
