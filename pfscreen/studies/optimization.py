"""Gain optimization (the paper's Sec. III-C): find λ with P_sys = 0.

Variables: one gain per (generator, monitored branch) pair, in case order, within
bounds (default ±DEFAULT_BOUND). Method: scipy's ``trust-constr``, whose bounds make it
an interior-point (barrier) trust-region method, with a quasi-Newton Hessian (dense BFGS
up to ``DENSE_HESSIAN_MAX`` gains, limited-memory BFGS beyond: ``studies/quasi_newton.py``).
Gradients (``gradient``): ``adjoint`` (default) — one run per active contingency returns
its penalty and the exact dP/dλ (``studies/gradients.py``: about 2-3 simulations' cost
whatever the number of gains), in one pool batch; ``fd`` — forward differences, the base
simulations of the active contingencies and all their perturbed copies (one per gain)
in one pool batch.

Kinks. P_sys = Σ max(0, P_i - P̄_i) has a kink at each threshold and P = min(M, M̄)
one at the cap. The method minimizes a smooth surrogate instead,
Σ ε·softplus(r_i/ε) with r_i = (P_i - P̄_i)/P̄_i (ε = 0.05), whose gradient stays
informative just below the thresholds, while the stopping rule uses the true P_sys:
the run stops at the first evaluated λ with P_sys = 0 (the paper: a margin is enough,
no chase of a minimum). The cap is kept out of the way by continuation: a contingency
at M̄ (past its CCT) is optimized at a shorter duration first.

Continuation: an active contingency that is unstable at its duration gets a working
duration just below its current CCT; after P_sys = 0 there, the working durations are
raised by ``step`` toward the targets, re-optimizing from the last gains each time; a
raise that cannot be made feasible is halved down to ``min_step``, after which the
longest duration reached is reported.

Contingencies are bus faults (the paper's) or event lists (an N-1 list: ``pfscreen
contingencies``), whose clearing events move with the working duration
(``sequence.shift_clearing``) and whose runs use the spread stability rule; the tasks
come from ``studies/tasks.py``, which ``sweep-load``'s screening shares.

Cutting plane: only violated contingencies are active. After P_sys = 0 all
contingencies are screened again with the new gains; newly violated ones join the
active set and the optimization repeats, until none are found.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.optimize import BFGS, Bounds, minimize

from pfscreen import limits
from pfscreen.case import Case
from pfscreen.io.contingencies import ContingencySet
from pfscreen.run.executor import Executor, ExecutorSpec, open_executor
from pfscreen.studies.metrics import p_sys as system_penalty
from pfscreen.studies.metrics import penalty_of, run_status
from pfscreen.studies.quasi_newton import LBFGS
from pfscreen.studies.tasks import ContingencyTasks

CCT_MAX = 2.0      # s: the CCT bisection's search limit (as screening)

DEFAULT_BOUND = 5.0
EPS = 0.05
DENSE_HESSIAN_MAX = 200     # gains: dense BFGS up to this, L-BFGS beyond
GRADIENTS = ("adjoint", "fd")


class _Feasible(Exception):
    """Raised inside the objective at the first λ with P_sys = 0."""


@dataclass
class OptimizeOptions:
    bounds: tuple[float, float] = (-DEFAULT_BOUND, DEFAULT_BOUND)
    fd_step: float = 5e-3          # finite-difference step on λ
    max_iterations: int = 60       # objective evaluations per optimization (one continuation stage)
    max_simulations: int = 20000   # for the whole run
    cont_step: float = 0.02        # continuation: duration increment, s
    cont_min_step: float = 0.0025  # smallest increment before giving up, s
    cct_tol: float = 1e-3
    gradient: str = "adjoint"      # adjoint (exact, one run per contingency) or fd (one run per gain)
    hessian: str = "auto"          # auto, bfgs (dense), lbfgs (limited memory)

    def __post_init__(self):
        if self.gradient not in GRADIENTS:
            raise ValueError(f"gradient must be one of {', '.join(GRADIENTS)}, got {self.gradient!r}")
        if self.hessian not in ("auto", "bfgs", "lbfgs"):
            raise ValueError(f"hessian must be auto, bfgs or lbfgs, got {self.hessian!r}")


@dataclass
class OptimizeResult:
    gains: dict[str, float]
    converged: bool
    p_sys: float
    stop_reason: str
    iterations: int = 0
    simulations: int = 0
    gradient_evaluations: int = 0
    adjoint_runs: int = 0          # simulations that also ran the adjoint sweep (counted in simulations)
    gradient: str = "adjoint"
    rounds: list = field(default_factory=list)
    history: list = field(default_factory=list)
    final_screen: object = None
    max_duration: dict = field(default_factory=dict)
    wall_s: float = 0.0

    def summary(self) -> dict:
        return {"p_sys": self.p_sys, "converged": self.converged, "stop_reason": self.stop_reason,
                "gains": self.gains, "iterations": self.iterations, "simulations": self.simulations,
                "gradient_evaluations": self.gradient_evaluations, "gradient": self.gradient,
                "adjoint_runs": self.adjoint_runs, "rounds": self.rounds,
                "max_duration_reached": self.max_duration, "wall_s": self.wall_s}


class Optimizer:
    """Runs the optimization against one case and contingency set on a pool."""

    def __init__(self, case: Case, cset: ContingencySet, pool: Executor, opts: OptimizeOptions | None = None,
                 on_iteration: Callable[[dict], None] | None = None,
                 on_event: Callable[[dict], None] | None = None):
        cset.check_against(case)
        cset.require_thresholds()
        self.case, self.cset, self.pool = case, cset, pool
        # bus faults and event lists (N-1 lists) as tasks, cleared after a working duration
        self.tasks = ContingencyTasks(case, cset)
        self.o = opts or OptimizeOptions()
        self.names = case.gain_names()
        self.thr = np.array([c.threshold for c in cset], dtype=float)
        self.m_bar = pool.metric.m_bar
        self.sims = 0
        self.grads = 0
        self.adjoints = 0
        self.iterations = 0
        self.history: list[dict] = []
        self.on_iteration = on_iteration or (lambda rec: None)
        self.on_event = on_event or (lambda ev: None)
        self.t0 = time.perf_counter()

    # --- simulation batches -------------------------------------------------------
    def _tasks(self, lam, idx, durations):
        return [self.tasks.sim(i, lam, durations[i]) for i in idx]

    def penalties(self, lam, idx, durations) -> tuple[np.ndarray, list[str]]:
        out = self.pool.map(self._tasks(lam, idx, durations))
        self.sims += len(out)
        return np.array([penalty_of(r, self.m_bar) for r in out]), [run_status(r)[0] for r in out]

    def screen_all(self, lam) -> tuple[np.ndarray, list[str]]:
        return self.penalties(lam, range(len(self.cset)), [c.duration for c in self.cset])

    def cct(self, lam, i) -> float:
        r = self.pool.map([self.tasks.cct(i, lam, self.o.cct_tol, CCT_MAX)])[0]
        self.sims += int(r.get("simulations", 1))
        return float(r.get("cct", 0.0)) if r.get("status") == "ok" else 0.0

    # --- one optimization at fixed durations ------------------------------------
    def solve(self, lam0, active: list[int], durations) -> tuple[np.ndarray, bool, str]:
        """Minimize the smooth surrogate over ``active`` until P_sys = 0 there."""
        n = len(lam0)
        thr = self.thr[active]
        lo, hi = self.o.bounds
        h = self.o.fd_step
        cache: dict[bytes, tuple[float, np.ndarray]] = {}
        best = {"lam": np.array(lam0, float), "p": math.inf}

        def evaluate(lam):
            key = np.asarray(lam, float).tobytes()
            if key in cache:
                return cache[key]
            if self.sims >= self.o.max_simulations:
                raise _Budget()
            lam = np.clip(np.asarray(lam, float), lo, hi)
            adjoint = self.o.gradient == "adjoint"
            # fd: the base point first (if it is feasible, no gradient is needed); adjoint:
            # each run returns its penalty and gradient together
            out0 = self.pool.map(self._grad_tasks(lam, active, durations) if adjoint
                                 else self._tasks(lam, active, durations))
            self.sims += len(out0)
            if adjoint:
                self.adjoints += len(out0)
            P0 = np.array([penalty_of(r, self.m_bar) for r in out0])
            status0 = [run_status(r)[0] for r in out0]
            p_sys = system_penalty(P0, thr)
            r = (P0 - thr) / thr
            f = float(np.sum(EPS * np.logaddexp(0.0, r / EPS)))
            self.iterations += 1
            rec = {"iteration": self.iterations, "lam": lam.copy(), "p_sys": p_sys, "surrogate": f,
                   "active": list(active), "durations": [float(durations[i]) for i in active],
                   "penalties": P0.copy(), "status": status0, "simulations": self.sims,
                   "wall_s": time.perf_counter() - self.t0}
            if p_sys < best["p"]:
                best.update(lam=lam.copy(), p=p_sys)
            if p_sys == 0.0:
                self.history.append(rec)
                self.on_iteration(rec)
                raise _Feasible()
            w = 1.0 / (1.0 + np.exp(-r / EPS))          # d softplus / dr
            if adjoint:
                G = np.array([r_.get("gradient") or np.zeros(n) for r_ in out0], float).reshape(len(active), n)
                g = (w / thr) @ G
                self.grads += 1
                self.history.append(rec)
                self.on_iteration(rec)
                cache[key] = (f, g)
                return f, g
            # all forward perturbations in one batch (backward at the upper bound)
            pts = [lam + h * e if lam[k] + h <= hi else lam - h * e for k, e in enumerate(np.eye(n))]
            out = self.pool.map([t for p in pts for t in self._tasks(p, active, durations)])
            self.sims += len(out)
            P = np.array([penalty_of(x, self.m_bar) for x in out]).reshape(n, len(active))
            g = np.empty(n)
            for k in range(n):
                step = pts[k][k] - lam[k]
                g[k] = float(np.sum(w * (P[k] - P0) / step / thr))
            self.grads += 1
            self.history.append(rec)
            self.on_iteration(rec)
            cache[key] = (f, g)
            return f, g

        it0 = self.iterations
        try:
            with warnings.catch_warnings():
                # BFGS notes a zero gradient change (flat region) on stderr; harmless here
                warnings.filterwarnings("ignore", message="delta_grad == 0.0")
                self._minimize(evaluate, lam0, lo, hi, n)
            reason = "iteration limit" if self.iterations - it0 >= self.o.max_iterations else "no progress"
            return best["lam"], False, reason
        except _Feasible:
            return best["lam"], True, "P_sys = 0"
        except _Budget:
            return best["lam"], False, "simulation budget"

    def _grad_tasks(self, lam, idx, durations):
        return [self.tasks.grad(i, lam, durations[i]) for i in idx]

    def _minimize(self, evaluate, lam0, lo, hi, n):
        """scipy's trust-constr: with bounds it runs its interior-point (barrier) algorithm."""
        kind = self.o.hessian if self.o.hessian != "auto" else ("bfgs" if n <= DENSE_HESSIAN_MAX else "lbfgs")
        minimize(lambda x: evaluate(x)[0], np.clip(lam0, lo, hi), jac=lambda x: evaluate(x)[1],
                 method="trust-constr", hess=BFGS() if kind == "bfgs" else LBFGS(),
                 bounds=Bounds(lo * np.ones(n), hi * np.ones(n)),
                 options={"maxiter": self.o.max_iterations, "initial_tr_radius": 0.5,
                          "gtol": 1e-10, "xtol": 1e-8, "verbose": 0})

    # --- continuation + cutting plane --------------------------------------------
    def run(self, lam0) -> OptimizeResult:
        lam = np.asarray(lam0, dtype=float)
        targets = np.array([c.duration for c in self.cset])
        rounds = []
        max_dur: dict[str, float] = {}
        P, st = self.screen_all(lam)
        viol = [i for i in range(len(self.cset)) if P[i] > self.thr[i]]
        active: list[int] = []
        converged, reason = True, "P_sys = 0"
        while viol:
            active = sorted(set(active) | set(viol))
            rnd = {"round": len(rounds) + 1, "added": [self.cset.items[i].name for i in viol],
                   "active": [self.cset.items[i].name for i in active], "continuation": []}
            self.on_event({"event": "round", **rnd})
            lam, ok, reason, reached = self._continuation(lam, active, targets, P, rnd)
            max_dur.update(reached)
            rounds.append(rnd)
            if not ok:
                converged = False
                P, st = self.screen_all(lam)          # report P_sys at the gains returned
                break
            P, st = self.screen_all(lam)                      # the cutting-plane re-screen
            viol = [i for i in range(len(self.cset)) if P[i] > self.thr[i]]
            rnd["rescreen_violations"] = [self.cset.items[i].name for i in viol]
        p_sys = system_penalty(P, self.thr)
        ok = converged and p_sys == 0.0
        return OptimizeResult(dict(zip(self.names, map(float, lam))), ok, p_sys, "P_sys = 0" if ok else reason,
                              self.iterations, self.sims, self.grads, self.adjoints, self.o.gradient, rounds,
                              self.history,
                              (P, st), max_dur, time.perf_counter() - self.t0)

    def _continuation(self, lam, active, targets, P, rnd):
        """Optimize ``active`` at their target durations, through shorter ones where needed."""
        work = targets.copy()
        for i in active:
            if P[i] >= self.m_bar:                   # unstable: start below its CCT
                c = self.cct(lam, i)
                if math.isfinite(c):
                    work[i] = min(targets[i], max(self.o.cct_tol, math.floor(0.98 * c / 1e-3) * 1e-3))
                # else stable up to the search limit with its penalty at the cap: no shorter
                # duration is known to be easier, so it is optimized at its own duration
                self.on_event({"event": "continuation_start", "contingency": self.cset.items[i].name,
                               "cct": c, "working_duration": work[i]})
        step = {i: self.o.cont_step for i in active}
        reached: dict[str, float] = {}
        last_ok = None
        while True:
            lam_new, ok, reason = self.solve(lam, active, work)
            stage = {"durations": {self.cset.items[i].name: float(work[i]) for i in active},
                     "feasible": ok, "reason": reason}
            rnd["continuation"].append(stage)
            self.on_event({"event": "stage", **stage})
            if ok:
                lam = lam_new
                reached.update({self.cset.items[i].name: float(work[i]) for i in active})
                if all(work[i] >= targets[i] for i in active):
                    return lam, True, "P_sys = 0", reached
                last_ok = work.copy()
                for i in active:
                    work[i] = min(targets[i], work[i] + step[i])
                continue
            if reason == "simulation budget" or last_ok is None:
                # nothing feasible: report the best gains seen (lowest P_sys at these durations)
                return (lam if last_ok is not None else lam_new), False, reason, reached
            # the raise was too far: halve it (from the last feasible durations)
            for i in active:
                if work[i] > last_ok[i]:
                    step[i] *= 0.5
                    work[i] = last_ok[i] + step[i]
            if min(step[i] for i in active) < self.o.cont_min_step:
                return lam, False, f"no feasible gains beyond the durations reached ({reason})", reached


class _Budget(Exception):
    pass


def optimize(case: Case, cset: ContingencySet, *, gains=None, jobs: int | None = None, pool: Executor | None = None,
             opts: OptimizeOptions | None = None, on_iteration=None, on_event=None, options=None,
             metric=None, executor: ExecutorSpec | str | None = None) -> OptimizeResult:
    """Optimize the power-flow feedback gains of ``case`` for ``cset`` (see module doc),
    on ``pool`` or an executor opened for the call (``executor``, ``jobs``: as ``screen``)."""
    own = pool is None
    pool = pool or open_executor(case, options, metric, jobs, executor)
    limits.check_case(case, pool.metric, pool.options.h, max(cset.span(case), CCT_MAX))
    if own:
        pool.__enter__()
    try:
        lam0 = np.zeros(len(case.gain_names())) if gains is None else np.asarray(gains, dtype=float)
        return Optimizer(case, cset, pool, opts, on_iteration, on_event).run(lam0)
    finally:
        if own:
            pool.__exit__(None, None, None)
