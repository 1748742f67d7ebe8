"""Load growth with adaptive re-optimization (the paper's Sec. IV-B, Fig. 7-8).

At each load scale s (every load's P and Q and every PV unit's dispatch times s, the
slack taking the rest) the contingencies are screened with the gains in force; when a
margin is violated the gains are re-optimized from the current ones (continuation and
cutting plane, as ``optimize``), giving the next gain set λ¹, λ², ...; the sweep then
continues with it. At every scale the penalties under λ⁰ and under every gain set found
so far are recorded (the curves of Fig. 7b-d).

Contingencies are bus faults (the paper's) or event lists (an N-1 list: ``pfscreen
contingencies``), alone or mixed in one file. Each is screened at its own clearing (an
event list: its events as the file gives them) by the same tasks as the re-optimization
(``studies/tasks.py``: the spread stability rule; a file's security criteria are not
applied), so its penalty and status are the ones the optimizer sees.

A scale with no power-flow solution, or whose dispatch lies outside a governor's
output limits (no equilibrium), ends the sweep; it is recorded as such.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from pfscreen.case import Case
from pfscreen.io.contingencies import ContingencySet
from pfscreen.engine.system import System
from pfscreen.errors import InputError, PowerFlowError
from pfscreen import limits
from pfscreen.run.executor import Executor, ExecutorSpec, open_executor
from pfscreen.studies.metrics import p_sys as system_penalty
from pfscreen.studies.metrics import penalty_of, run_status
from pfscreen.studies.optimization import CCT_MAX, OptimizeOptions, Optimizer
from pfscreen.studies.tasks import ContingencyTasks


def parse_scales(text: str) -> np.ndarray:
    """``--scales START:STOP:STEP`` as load scales, within the documented bounds
    (``limits.MAX_SWEEP_SCALES`` scales, each up to ``limits.MAX_SCALE``)."""
    return limits.grid("--scales", text, max_points=limits.MAX_SWEEP_SCALES, hi_value=limits.MAX_SCALE)


@dataclass
class ScaleRecord:
    scale: float
    active_set: int                       # index of the gain set in force after this scale
    penalties: list                       # [set k][contingency i] for the sets found so far
    statuses: list
    optimized: bool = False               # a re-optimization ran here
    converged: bool = True                # the active set holds every margin here
    p_sys: float = 0.0                    # under the active set
    p_sys_fixed: float = 0.0              # under λ⁰
    message: str = ""
    simulations: int = 0
    init_notes: list = field(default_factory=list)   # limits widened at t = 0 (init_limits = extend)

    def as_dict(self):
        return self.__dict__.copy()


@dataclass
class SweepResult:
    scales: list[ScaleRecord]
    gain_sets: list[dict]                 # {"index", "found_at", "gains": {name: value}}
    names: list[str]
    contingencies: list[str]
    stopped: str = ""                     # reason the sweep ended early
    simulations: int = 0
    wall_s: float = 0.0

    def _max_scale(self, ok) -> float | None:
        best = None
        for r in self.scales:
            if not ok(r):
                break
            best = r.scale
        return best

    @property
    def max_scale_fixed(self):
        """Largest scale up to which (from the first) every margin holds with λ⁰."""
        return self._max_scale(lambda r: r.p_sys_fixed == 0.0 and not r.message)

    @property
    def max_scale_adaptive(self):
        """Largest scale up to which every margin holds with the adaptive gains."""
        return self._max_scale(lambda r: r.converged and r.p_sys == 0.0 and not r.message)

    @property
    def all_held(self) -> bool:
        return not self.stopped and all(r.converged and r.p_sys == 0.0 for r in self.scales)

    def summary(self) -> dict:
        f, a = self.max_scale_fixed, self.max_scale_adaptive
        return {"max_scale_fixed": f, "max_scale_adaptive": a,
                "loadability_gain": (a / f - 1.0) if f and a else None,
                "gain_sets": self.gain_sets, "stopped": self.stopped, "simulations": self.simulations,
                "wall_s": self.wall_s, "contingencies": self.contingencies,
                "scales": [r.as_dict() for r in self.scales]}


def sweep(case: Case, cset: ContingencySet, scales, *, gains=None, jobs: int | None = None,
          pool: Executor | None = None, opts: OptimizeOptions | None = None, done: list[dict] | None = None,
          on_scale: Callable[[ScaleRecord, list], None] | None = None, on_event=None,
          options=None, metric=None, executor: ExecutorSpec | str | None = None) -> SweepResult:
    """Run the load sweep. ``done`` holds ScaleRecord dicts and gain sets of a previous,
    interrupted run (from the output file) to continue from. Simulations run on ``pool``
    or an executor opened for the call (``executor``, ``jobs``: as ``screen``)."""
    cset.check_against(case)
    cset.require_thresholds()
    names = case.gain_names()
    lam0 = np.zeros(len(names)) if gains is None else np.asarray(gains, dtype=float)
    sets = [lam0.copy()]
    found_at = [None]
    records: list[ScaleRecord] = []
    thr = np.array([c.threshold for c in cset])
    t0 = time.perf_counter()
    sims = 0
    if done:
        for d in done["scales"]:
            records.append(ScaleRecord(**d))
        sets = [np.array([gs["gains"][n] for n in names]) for gs in done["gain_sets"]]
        found_at = [gs["found_at"] for gs in done["gain_sets"]]
        sims = int(sum(r.simulations for r in records))
    own = pool is None
    pool = pool or open_executor(case, options, metric, jobs, executor)
    limits.check_case(case, pool.metric, pool.options.h, max(cset.span(case), CCT_MAX))
    stopped = ""
    try:
        if own:
            pool.__enter__()
        m_bar = pool.metric.m_bar
        start = len(records)
        for s in list(scales)[start:]:
            s = float(s)
            cs = case.scaled(s)
            active = records[-1].active_set if records else 0
            try:
                notes = System(cs).init_notes     # power flow and a valid initial point
            except (PowerFlowError, InputError) as exc:
                what = "no power-flow solution" if isinstance(exc, PowerFlowError) else "no valid operating point"
                rec = ScaleRecord(s, active, [], [], converged=False, p_sys=math.nan, p_sys_fixed=math.nan,
                                  message=f"{what}: {exc}")
                records.append(rec)
                stopped = f"{what} at scale {s:g}"
                if on_scale:
                    on_scale(rec, _sets(sets, found_at, names))
                break
            # every gain set found so far at this scale (one batch), λ⁰ first; each contingency
            # at its own clearing, as the re-optimization screens it
            ct = ContingencyTasks(cs, cset)
            tasks = [ct.sim(i, lam) for lam in sets for i in range(len(cset))]
            out = pool.map(tasks)
            n0 = len(out)
            P = np.array([penalty_of(r, m_bar) for r in out]).reshape(len(sets), len(cset))
            st = [[run_status(r)[0] for r in out[k * len(cset):(k + 1) * len(cset)]]
                  for k in range(len(sets))]
            p_active = system_penalty(P[active], thr)
            rec = ScaleRecord(s, active, P.tolist(), st, p_sys=p_active, p_sys_fixed=system_penalty(P[0], thr),
                              init_notes=notes)
            if p_active > 0:
                if on_event:
                    on_event({"event": "reoptimize", "scale": s, "from_set": active, "p_sys": p_active})
                opt = Optimizer(cs, cset, pool, opts, on_event=on_event)
                res = opt.run(sets[active])
                n0 += res.simulations
                rec.optimized = True
                if res.converged:
                    lam = np.array([res.gains[n] for n in names])
                    sets.append(lam)
                    found_at.append(s)
                    Pn = np.array(res.final_screen[0])
                    rec.penalties.append(Pn.tolist())
                    rec.statuses.append(list(res.final_screen[1]))
                    rec.active_set = len(sets) - 1
                    rec.p_sys = 0.0
                else:
                    rec.converged = False
                    rec.p_sys = res.p_sys
                    rec.message = f"re-optimization failed: {res.stop_reason}"
            rec.simulations = n0
            sims += n0
            records.append(rec)
            if on_scale:
                on_scale(rec, _sets(sets, found_at, names))
    finally:
        if own:
            pool.__exit__(None, None, None)
    return SweepResult(records, _sets(sets, found_at, names), names, [c.name for c in cset], stopped, sims,
                       time.perf_counter() - t0)


def _sets(sets, found_at, names):
    return [{"index": k, "found_at": found_at[k], "gains": dict(zip(names, map(float, lam)))}
            for k, lam in enumerate(sets)]
