"""Contingency screening (the paper's Sec. III-A/B): penalties, margins, P_sys, CCTs.

>>> from pfscreen import load_case
>>> from pfscreen.io.contingencies import load_contingencies
>>> from pfscreen.studies.screening import screen
>>> res = screen(load_case("ieee11"), load_contingencies("ieee11-faults"), jobs=2)
>>> res.p_sys, [c.status for c in res.contingencies]

Statuses: ``within_margin`` (P ≤ P̄), ``margin_violated`` (P > P̄, still stable),
``unstable`` (loss of synchronism; P = M̄), ``incomplete`` (the run did not cover the
metric window; counted as P = M̄), ``failed`` (no solution, with the reason; counted as
P = M̄). S is the set within margin; U the rest that ran (approaching or past instability).

Every contingency is also judged against the transient security criteria
(``studies/criteria.py``: stability under the chosen rule, voltage recovery, frequency,
damping), gets a severity class and index, and ``ScreenResult.ranking`` orders them most
severe first. The criteria decide the outcome (``all_secure``) for the contingencies
whose file states them (a ``criteria:`` block); elsewhere they are reported only.
Event-list contingencies (fault-and-trip sequences) run as given; their CCT moves the
clearing events and everything after them.

Thresholds P̄ come from the fault file, or from ``calibrate``: P̄_i is the penalty of
the same fault cleared at ``fraction`` × its critical clearing time (default 0.9),
at the operating point and gains being screened. Below its CCT the penalty grows
monotonically with the duration (the paper's Fig. 3), so "P_i > P̄_i" then means
exactly "the fault's clearing time is within 10 % of critical": a margin in the unit
planners already use. (A fraction of the penalty just before the CCT would depend on
how finely the CCT is resolved, because P rises steeply there.)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from pfscreen import limits
from pfscreen.case import Case
from pfscreen.errors import InputError
from pfscreen.io.contingencies import ContingencySet
from pfscreen.run.pool import cct_event_task, event_task
from pfscreen.studies import criteria as crit
from pfscreen.run.executor import Executor, ExecutorSpec, open_executor
from pfscreen.studies.metrics import CONTINGENCY_STATUSES as STATUSES
from pfscreen.studies.metrics import classify, p_sys
from pfscreen.studies.sequence import shift_clearing

CCT_MAX = 2.0         # s: the bisection's search limit (a CCT beyond it is reported as inf)


@dataclass
class ContingencyResult:
    name: str
    bus: int
    duration: float
    threshold: float
    metric: float = math.nan
    metric_frequency: float = math.nan
    metric_voltage: float = math.nan
    penalty: float = math.nan
    margin: float = math.nan              # P - P̄
    status: str = "failed"
    message: str = ""
    max_angle_spread_deg: float = math.nan
    cct: float = math.nan
    kind: str = "bus_fault"            # or "events"
    events: str = ""                   # what happens when (Contingency.describe)
    islanding: bool = False            # marked in the file: the element's loss splits the grid
    islanded: bool = False             # the run split the grid or de-energized buses
    stability_rule: str = "spread"
    t_unstable: float = math.nan
    unstable_unit: str = ""
    criteria: dict = field(default_factory=dict)    # per criterion: status, value, limit, stress, worst, t, message
    severity_class: int = 2            # 3 unstable, 2 no verdict, 1 a criterion violated, 0 all met
    severity: float = math.nan         # SI = Σ stress
    judged: bool = False               # the file states criteria: they decide the outcome
    rank: int = 0                      # 1 = most severe

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def secure(self) -> bool:
        """Every security criterion met (or undetermined); a run without verdict is not."""
        if self.status in ("unstable", "incomplete", "failed"):
            return False
        return not any(v.get("status") == "fail" for v in self.criteria.values())


@dataclass
class ScreenResult:
    contingencies: list[ContingencyResult]
    m_bar: float
    scans: dict = field(default_factory=dict)    # name -> {"durations", "penalty", "metric", "status"}
    simulations: int = 0
    calibrated: bool = False

    @property
    def p_sys(self) -> float:
        """Eq. 7: Σ max(0, P_i - P̄_i); a failed or incomplete contingency counts as P_i = M̄."""
        return p_sys([c.penalty if c.status in ("within_margin", "margin_violated", "unstable") else self.m_bar
                      for c in self.contingencies], [c.threshold for c in self.contingencies])

    @property
    def stable_set(self) -> list[str]:
        return [c.name for c in self.contingencies if c.status == "within_margin"]

    @property
    def unstable_set(self) -> list[str]:
        return [c.name for c in self.contingencies if c.status in ("margin_violated", "unstable")]

    @property
    def all_within(self) -> bool:
        return all(c.status == "within_margin" for c in self.contingencies)

    @property
    def all_secure(self) -> bool:
        """Every contingency whose file states security criteria meets them."""
        return all(c.secure for c in self.contingencies if c.judged)

    @property
    def ranking(self) -> list[ContingencyResult]:
        """The contingencies, most severe first (class, then severity index)."""
        return sorted(self.contingencies, key=lambda c: c.rank)

    def summary(self) -> dict:
        return {"p_sys": self.p_sys, "all_within_margin": self.all_within, "all_secure": self.all_secure,
                "ranking": [{"rank": c.rank, "name": c.name, "severity_class": c.severity_class,
                             "severity": c.severity, "status": c.status,
                             "criteria": {k: v.get("status") for k, v in c.criteria.items()}}
                            for c in self.ranking],
                "S": self.stable_set, "U": self.unstable_set,
                "failed": [c.name for c in self.contingencies if c.status == "failed"],
                "simulations": self.simulations, "thresholds_calibrated": self.calibrated,
                "contingencies": [c.as_dict() for c in self.contingencies],
                "scans": {k: {kk: list(map(float, vv)) if kk != "status" else list(vv)
                              for kk, vv in v.items()} for k, v in self.scans.items()}}


def fill(r: ContingencyResult, s: dict) -> None:
    """Copy a simulation summary into a contingency result and classify it."""
    r.message = s.get("message", "") or ""
    if s.get("status") in ("ok", "unstable", "incomplete"):
        for k in ("metric", "metric_frequency", "metric_voltage", "penalty", "max_angle_spread_deg"):
            r.__dict__[k] = float(s[k])
        r.margin = r.penalty - r.threshold
    r.status = classify(s, r.threshold)
    r.stability_rule = s.get("stability_rule") or r.stability_rule
    r.t_unstable = math.nan if s.get("t_unstable") is None else float(s["t_unstable"])
    r.unstable_unit = s.get("unstable_unit") or ""
    r.islanded = bool(s.get("islanded", False))
    r.criteria = dict(s.get("criteria") or {})
    if r.criteria:
        r.severity_class, r.severity = crit.severity(r.criteria, r.status)
    else:
        r.severity_class = {"unstable": 3, "incomplete": 2, "failed": 2}.get(r.status, 0)


def set_ranks(results: list[ContingencyResult]) -> None:
    """Number the results by severity (1 = most severe)."""
    order = crit.rank([(r.name, r.severity_class, r.severity) for r in results])
    for k, i in enumerate(order):
        results[i].rank = k + 1


def parse_scan(text: str) -> np.ndarray:
    """``--scan START:STOP:STEP`` (s) as fault durations, within the documented bounds
    (``limits.MAX_SCAN_POINTS`` points, durations up to ``limits.MAX_TIME``)."""
    return limits.grid("--scan", text, max_points=limits.MAX_SCAN_POINTS, unit="seconds",
                       hi_value=limits.MAX_TIME)


def calibration_duration(cct: float, fraction: float) -> float:
    """The fault duration whose penalty becomes the calibrated threshold P̄: ``fraction``
    × the CCT (rounded to the µs)."""
    return round(fraction * cct, 6)


def check_screen_options(case: Case, cset: ContingencySet, metric, options, *, cct_tol: float,
                         calibrate_fraction: float, scan, cct_max: float = CCT_MAX) -> None:
    """The bounds of a screening run (docs/limits.md): CCT tolerance, calibration
    fraction, scan size, and the length of its longest simulation."""
    limits.number("--cct-tol", cct_tol, lo=limits.MIN_CCT_TOL, hi=1.0)
    limits.number("--calibrate-fraction", calibrate_fraction, lo=0.0, lo_open=True, hi=1.0)
    if not calibrate_fraction < 1.0:
        raise InputError("must be between 0 and 1", None, "--calibrate-fraction")
    if scan is not None and len(scan) > limits.MAX_SCAN_POINTS:
        raise InputError(f"more than {limits.MAX_SCAN_POINTS} points", None, "--scan")
    need = max((c.criteria.damping.run_until(0.0) for c in cset), default=-math.inf)   # damping window
    longest = max([cset.span(case) + max(0.0, need - metric.T), cct_max]
                  + ([float(np.max(scan))] if scan is not None and len(scan) else []))
    limits.check_case(case, metric, getattr(options, "h", None), longest)


def screen(case: Case, cset: ContingencySet, *, gains=None, jobs: int | None = None, pool: Executor | None = None,
           cct: bool = False, cct_tol: float = 1e-3, cct_max: float = CCT_MAX, scan: np.ndarray | None = None,
           calibrate: bool = False, calibrate_fraction: float = 0.9, keep_trajectories: str = "none",
           done: dict | None = None, on_result: Callable | None = None, options=None, metric=None,
           rule: str | None = None, executor: ExecutorSpec | str | None = None) -> ScreenResult:
    """Screen every contingency of ``cset`` on ``case``.

    Simulations run on ``pool`` (an open executor) or on one opened for the call:
    ``executor`` local (default, ``jobs`` processes) or dask (an ExecutorSpec with the
    scheduler; see :mod:`pfscreen.run.executor`).

    ``done`` maps work keys (("base", i), ("cct", i), ("cal", i), ("scan", i, k)) to
    results already computed (for --resume); ``on_result(key, result)`` is called as
    each piece finishes (to save it and report progress). ``rule`` (``spread`` or
    ``coi``) overrides the stability rule of every contingency's criteria; the CCTs use
    the same rule. A contingency without a threshold whose file states criteria gets
    P̄ = M̄ (the criteria judge it, not the paper's margin).
    """
    cset.check_against(case)
    m = metric or case.metric
    if rule is not None and rule not in crit.RULES:
        raise InputError(f"unknown stability rule {rule!r}; one of {', '.join(crit.RULES)}", None, "--stability-rule")
    if not calibrate:
        missing = [c.name for c in cset if c.threshold is None and not c.judge]
        if missing:
            raise InputError(f"no threshold for {', '.join(missing)}: set 'threshold' per contingency or in "
                             "'defaults', or use --calibrate-thresholds", cset.file, "contingencies")
    lam = np.zeros(0) if gains is None else np.asarray(gains, dtype=float)
    done = dict(done or {})
    own = pool is None
    pool = pool or open_executor(case, options, m, jobs, executor)
    check_screen_options(case, cset, m, pool.options, cct_tol=cct_tol, calibrate_fraction=calibrate_fraction,
                         scan=scan, cct_max=cct_max)
    thr = [c.threshold if c.threshold is not None else (m.m_bar if c.judge and not calibrate else math.nan)
           for c in cset]
    crits = [c.criteria.with_rule(rule) for c in cset]
    seqs = [c.sequence(case) for c in cset]
    clearing = [c.clearing_events(case) for c in cset]
    results = [ContingencyResult(c.name, c.bus, c.duration, thr[i], kind=c.kind, events=c.describe(),
                                 islanding=c.islanding, stability_rule=crits[i].stability.rule, judged=c.judge)
               for i, c in enumerate(cset)]
    sims = 0

    def run(keys_tasks):
        nonlocal sims
        keys = [k for k, _ in keys_tasks if k not in done]
        tasks = [t for k, t in keys_tasks if k not in done]

        def cb(i, r):
            done[keys[i]] = r
            if on_result is not None:
                on_result(keys[i], r)
        pool.map(tasks, cb)
        for k, _ in keys_tasks:
            r = done[k]
            sims += int(r.get("simulations", 1))

    gl = lam if len(lam) else np.zeros(len(case.gain_names()))
    keep_base = keep_trajectories != "none"

    def sim_of(i, duration=None, keep=False):
        ev = seqs[i] if duration is None else shift_clearing(seqs[i], clearing[i], duration)
        return event_task(case.scale, ev, gl, keep, crits[i])

    try:
        if own:
            pool.__enter__()
        run([(("base", i), sim_of(i, keep=keep_base)) for i, c in enumerate(cset)])
        if cct or calibrate:
            run([(("cct", i), cct_event_task(case.scale, seqs[i], clearing[i], gl, crits[i],
                                             c.duration if c.duration > 0 else 0.1, cct_tol, cct_max))
                 for i, c in enumerate(cset)])
            for i in range(len(cset)):
                r = done[("cct", i)]
                results[i].cct = r.get("cct", math.nan) if r.get("status") == "ok" else math.nan
        if calibrate:
            cal = []
            for i, c in enumerate(cset):
                cc = results[i].cct
                if math.isfinite(cc) and cc > 0:
                    cal.append((("cal", i), sim_of(i, calibration_duration(cc, calibrate_fraction))))
            run(cal)
            for i, c in enumerate(cset):
                r = done.get(("cal", i))
                if r is not None and classify(r, math.inf) == "within_margin":
                    results[i].threshold = float(r["penalty"])
                else:
                    # stable beyond cct_max (or no CCT): the cap is the only margin left
                    results[i].threshold = m.m_bar
        if scan is not None:
            run([(("scan", i, k), sim_of(i, float(d)))
                 for i, c in enumerate(cset) for k, d in enumerate(scan) if clearing[i]])
    finally:
        if own:
            pool.__exit__(None, None, None)
    for i in range(len(cset)):
        fill(results[i], done[("base", i)])
    set_ranks(results)
    out = ScreenResult(results, m.m_bar, simulations=sims, calibrated=calibrate)
    if scan is not None:
        for i, c in enumerate(cset):
            if not clearing[i]:
                continue
            rs = [done[("scan", i, k)] for k in range(len(scan))]
            out.scans[c.name] = {
                "durations": np.asarray(scan, dtype=float),
                "penalty": np.array([r.get("penalty", math.nan) for r in rs], dtype=float),
                "metric": np.array([r.get("metric", math.nan) for r in rs], dtype=float),
                "status": [r.get("status", "failed") for r in rs],
            }
    return out
