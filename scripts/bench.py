#!/usr/bin/env python
"""Benchmarks of pfscreen on this machine: medians over repeats, printed or as JSON.

    python scripts/bench.py            # table
    python scripts/bench.py --json     # one JSON object on stdout
    python scripts/bench.py --quick    # fewer repeats (about half the time)

simulate_ms: one fault simulation on ieee11 (bus-4 fault of 0.10 s at t = 1 s, run to
5 s after clearing, step 0.01 s), median wall time; steps and us_per_step of that run.

screen_per_s_j1, screen_per_s_j2: contingencies per second when screening ieee11 with
the 6 faults of ieee11-faults replicated --copies times (default 4, so 24 simulations)
through ``pfscreen.studies.screening.screen`` with jobs=1 and jobs=2. Every measurement uses a
fresh ``pfscreen.run.pool.Pool``, so the worker start-up (process creation, one power flow
and model build per worker) is paid once per measurement, as in a real run. The two
job counts are measured alternately; medians over the repeats.
pool_speedup = screen_per_s_j2 / screen_per_s_j1.

cpu_probe_speedup: a fixed CPU-bound loop of small numpy operations (about 1 s; 0.5 s
with --quick) is run in one process alone, then in two processes at once; speedup =
2 t_single / t_parallel, with t_parallel the wall time from the common start (a
barrier) to the last finish. It measures how much two processes can really gain on this
machine right now (cores, SMT, frequency scaling, other load). It is run once per
screening round, right after the jobs=1 and jobs=2 screens, so both see the same load;
median over the rounds. pool_efficiency = pool_speedup / cpu_probe_speedup (target
>= 0.9): how much of what the machine offers the screening pool actually gets.

pool_startup_s: what a fresh pool costs beyond its simulations (process start, imports,
loading compiled kernels, power flow and models in the worker), from a pool that runs a
single contingency and the jobs=1 screen; pool_ms_per_sim the per-simulation time
there. Start-up weighs more the faster a simulation is: the speedup is bounded by
(start-up + n·t_sim) / (start-up + n·t_sim/2).

screen_s_j1/j2 are the median wall times behind the rates; screen_worker_cpu_s_j1/j2 the
CPU seconds the workers used in total (equal when the pool adds no work in parallel; a
wall time much above cpu/jobs means the workers waited for a CPU).

cct_s: wall time of ``screen(..., cct=True)`` of the 6 ieee11 faults with jobs=2 (base
runs plus bisection to 1 ms, fresh pool each time); cct_simulations the number of runs.

optimize_s, optimize_simulations: one ``optimize`` of ieee11 faults 7-9 (0.24 s) at the first
load scale (0.5, 0.55, ...) where they violate their margins with λ = 0 (optimize_scale),
2 workers; optimize_pool_utilization = summed task time in the workers / (wall · 2).

sweep_s, sweep_simulations_per_s: the paper's whole load sweep (ieee11, faults 4-9 at
0.24 s, 18 scales 0.5:1.35:0.05, every re-optimization) on 2 workers, with the pool
utilization during it and the sweep's result (largest scales with λ = 0 and adaptive).

dask_*: the Dask executor (--executor dask) against the local pool, both with 2 workers
(a LocalCluster of 2 single-threaded processes; needs pip install '.[dask]'), rounds
alternating local, dask, CPU probe. Small tasks: ieee11 fault simulations (the 6 faults
of ieee11-faults at --dask-copies durations). Per executor: the total wall time of a
fresh executor running the list (start-up included: the pool's fork and kernel loading,
the cluster's start, the plugin and the workers' warm-up) and, on the started executor,
the wall time of the same list again; overhead_ms_per_task = (wall · 2 - summed task
time in the workers) / tasks on that second run: what the executor costs per task
beyond the simulation (scheduling, transfer, idle workers at the end of the list).
dask_batch_overhead_ms: the same on the Dask executor for fixed batch sizes (tasks per
Dask task) and for the adaptive choice ("auto"). Large tasks: bus faults on ACTIVSg2000
(/work/shared/cases/psse/activsg2000, read with read_psse(..., unsupported="drop") and
init_limits "extend"; --large-tasks buses, 0.1 s), each a fresh executor, start-up
included; dask_large_total_ratio = dask / local total time (target <= 1.1). The
section's cpu_probe_speedup is measured in its own rounds.

other_load_cpus: CPUs' worth of other work on the machine (other processes, the
hypervisor's steal time): sampled for 1 s before starting ("start"), and during every
screening and probe measurement as the CPU time /proc/stat counts minus what this script
and its workers used ("median", "max" over the measurements). Above 0.25 a warning is
printed: the parallel figures then depend on what the other work did at each moment.

Large grids (``scripts/bench_grids.py``, each case in a fresh process; ``--grids only``
runs just these, ``--grids none`` skips them): ieee11_7s (the ieee11 fault run to 7 s
with its set-up), grid and grid_zip (the 2240-bus, 400-machine synthetic grid of
``scripts/make_grid.py`` with constant-impedance, then half constant-current half
constant-power loads: 7-s bolted fault at h = 0.01), scaling (the grid at 560 to 4480
buses), machines (2240 buses with 200 and 600 machines), activsg2000 (10-s bus fault with
TAMU's dynamics): µs per step (median and min),
set-up, peak memory, and where the time goes (evaluate, Jacobian and factorization,
network solve, the rest).
n1 (``--n1 wecc240,activsg2000``; ``--n1-only`` skips the other sections): the full N-1
line list of a shared PSS/E case (``pfscreen contingencies --kind lines``: a fault at each
end of every line, 5-cycle clearing) screened with ``jobs`` workers (``--n1-jobs``, 2)
through ``screen`` with its security criteria, from a fresh pool. ``--n1-sample N``
screens N contingencies evenly spread over the list instead of all of them and
extrapolates the total (``n1_<case>_full_s_estimate`` = list size / rate). Reported per
case: contingencies listed and screened, wall time, contingencies per second, the
per-simulation time inside the workers (median, 90th percentile, max), the pool's
delivered parallelism (summed task time / wall), the CPU probe's speedup measured right
after, and pool_efficiency = delivered parallelism / probe speedup; the set-up time (case
read, list written and read back) is reported apart; the wall time includes the pool's
start (workers forked after the power flow and models are built in the parent). ACTIVSg2000 is
read with ``--unsupported drop --init-limits extend``; the case files are found in
``$PFSCREEN_SHARED``, else ``<repo>/../shared``, else ``/work/shared``.

A section that fails is reported on stderr and as null in the output; the other sections
still run and the exit code is then 1.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing as mp
import os
import statistics
import sys
import time
import traceback

CASE = "ieee11"
FAULTS = "ieee11-faults"


# ---------------------------------------------------------------------------------
# one simulation

GRADIENT_LAM11 = (0.1, -0.2, 0.3, 0.05, -0.1, 0.2, 0.15)


def bench_gradient(repeats: int) -> dict:
    """Gradient cost ratio: the wall time of one exact gradient of a contingency's penalty
    (studies.gradients.penalty_gradient: the forward run recording every state, the step
    grid's reconstruction, the adjoint sweep) over the wall time of one simulation of it
    (Simulator.run, keep=False, as the optimizer's penalty runs), medians over repeats,
    default integrator options. ieee11: bus 7, 0.15 s (4 located limit crossings) and bus
    4, 0.10 s (none), 7 gains; wecc240 (shared folder): the default feedback on every unit
    (463 gains), a bus-1002 fault through 0.02 pu for 0.05 s. Target: ratio <= 3."""
    import numpy as np

    from pfscreen import Fault, Simulator, load_case
    from pfscreen.studies.gradients import penalty_gradient
    runs = [("ieee11_b7", load_case(CASE), Fault(7, 0.15), np.array(GRADIENT_LAM11)),
            ("ieee11_b4", load_case(CASE), Fault(4, 0.10), np.array(GRADIENT_LAM11))]
    d = shared_dir()
    if d is not None:
        from pfscreen.case.feedback import default_feedback
        from pfscreen.io.psse import read_psse
        w = os.path.join(d, "cases", "psse", "wecc240")
        wc = default_feedback(read_psse(os.path.join(w, "240busWECC_2018_PSS_fixedshunt.raw"),
                                        os.path.join(w, "240busWECC_2018_PSS_mod.dyr"), unsupported="drop")[0])
        lam = np.random.default_rng(0).normal(0, 0.05, len(wc.gain_names()))
        runs.append(("wecc240", wc, Fault(1002, 0.05, x=0.02), lam))
    out = {}
    for name, case, fault, lam in runs:
        sim = Simulator(case)
        sim.run(fault, gains=lam, keep=False)
        penalty_gradient(sim, fault, gains=lam)              # warm-up (kernels loaded)
        ts, tg, tf = [], [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            sim.run(fault, gains=lam, keep=False)
            ts.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            g = penalty_gradient(sim, fault, gains=lam)
            tg.append(time.perf_counter() - t0)
            tf.append(g.forward_s)
        if g.status != "ok":
            raise RuntimeError(f"gradient benchmark run {name} is not ok: {g.status}")
        sm, gm = statistics.median(ts), statistics.median(tg)
        out[f"gradient_{name}_ratio"] = gm / sm
        out[f"gradient_{name}_sim_ms"] = sm * 1e3
        out[f"gradient_{name}_grad_ms"] = gm * 1e3
        out[f"gradient_{name}_forward_ms"] = statistics.median(tf) * 1e3
        out[f"gradient_{name}_gains"] = len(lam)
        out[f"gradient_{name}_located"] = g.stats["located_steps"]
    return out


def bench_simulate(repeats: int) -> dict:
    from pfscreen import Fault, Simulator, load_case
    sim = Simulator(load_case(CASE))
    sim.run(Fault(4, 0.10), keep=False)          # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = sim.run(Fault(4, 0.10), keep=False)
        times.append(time.perf_counter() - t0)
    if res.status != "ok":
        raise RuntimeError(f"benchmark run is not stable: {res.status} {res.message}")
    med = statistics.median(times)
    steps = res.stats["steps"]
    return {"simulate_ms": med * 1e3, "simulate_ms_min": min(times) * 1e3, "steps": steps,
            "us_per_step": med / steps * 1e6, "newton_iterations": res.stats["newton_iterations"],
            "jacobians": res.stats["jacobians"]}


# ---------------------------------------------------------------------------------
# screening through the process pool

def replicated_faults(copies: int):
    """The ieee11 fault set repeated ``copies`` times, names made unique (bus4#0, ...)."""
    from pfscreen.io.contingencies import load_contingencies
    base = load_contingencies(FAULTS)
    items = tuple(dataclasses.replace(c, name=f"{c.name}#{k}") for k in range(copies) for c in base)
    return base, dataclasses.replace(base, items=items)


# ---------------------------------------------------------------------------------
# other work on the machine

_OTHER: list[float] = []      # CPUs' worth of other work during each parallel measurement


def _cpu_times() -> list[int] | None:
    try:
        with open("/proc/stat") as f:
            return [int(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None


def _busy_s(a, b) -> float:
    """CPU seconds (all CPUs) not idle between two /proc/stat samples, steal included."""
    d = [y - x for x, y in zip(a, b)]
    idle = d[3] + (d[4] if len(d) > 4 else 0)              # idle + iowait
    return (sum(d[:8]) - idle) / os.sysconf("SC_CLK_TCK")  # user nice system idle iowait irq softirq steal


def _own_cpu() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


class OtherLoad:
    """Measures the CPU used by everything except this script and its (joined) child
    processes while the block runs, as a number of CPUs; appended to _OTHER. Linux only
    (no-op elsewhere)."""

    def __enter__(self):
        self.a, self.c, self.t = _cpu_times(), _own_cpu(), time.perf_counter()
        return self

    def __exit__(self, *exc):
        b, dt = _cpu_times(), time.perf_counter() - self.t
        if self.a is not None and b is not None and len(b) >= 5 and dt > 0 and exc[0] is None:
            _OTHER.append(max(0.0, (_busy_s(self.a, b) - (_own_cpu() - self.c)) / dt))
        return False


def busy_cpus(interval: float = 1.0) -> float | None:
    """CPUs' worth of other work (processes, steal time) over ``interval`` s of idling."""
    a = _cpu_times()
    time.sleep(interval)
    b = _cpu_times()
    if a is None or b is None or len(b) < 5:
        return None
    return round(_busy_s(a, b) / interval, 2)


def _close(pool) -> None:
    """Shut the pool down and wait for its workers to exit, so that a finished
    measurement leaves no process behind to compete with the next one."""
    ex = getattr(pool, "_ex", None)
    if ex is not None:
        ex.shutdown(wait=True, cancel_futures=True)
    pool.close()


def _children_cpu() -> float:
    t = os.times()
    return t.children_user + t.children_system


def timed_screen(case, cset, jobs: int, cpu: list | None = None, **kw):
    """Wall time of one screen with a fresh pool (worker start-up included). With
    ``cpu`` given, the CPU seconds its worker processes used are appended to it."""
    from pfscreen.run.pool import Pool
    from pfscreen.studies.screening import screen
    c0 = _children_cpu()
    with OtherLoad():
        t0 = time.perf_counter()
        pool = Pool(case, jobs=jobs)
        try:
            res = screen(case, cset, pool=pool, **kw)
            wall = time.perf_counter() - t0
        finally:
            _close(pool)
    if cpu is not None:
        cpu.append(_children_cpu() - c0)     # workers are joined by now, so counted
    return wall, res


def _check(res, what: str) -> None:
    bad = [f"{c.name}: {c.message}" for c in res.contingencies if c.status == "failed"]
    if bad:
        raise RuntimeError(f"{what}: {len(bad)} contingencies failed, e.g. {bad[0]}")


def bench_pool(repeats: int, copies: int, probe_s: float) -> dict:
    """Screening rates with jobs=1 and 2 and the CPU probe, interleaved round by round
    (j1, j2, probe alone, probe x2) so that a change in the machine's load during the
    run affects the pool and the probe alike."""
    from pfscreen import load_case
    case = load_case(CASE)
    base, cset = replicated_faults(copies)
    n = len(cset)
    timed_screen(case, base, 2)                  # warm-up (imports, caches)
    probe_n = calibrate_probe(probe_s)
    ctx = mp.get_context()                       # the start method the pool uses too
    times = {1: [], 2: []}
    cpus = {1: [], 2: []}
    singles, pars, speedups = [], [], []
    penalties = {}
    probe_error = None
    one = dataclasses.replace(base, items=base.items[:1])
    startup = []
    for _ in range(repeats):
        wall1, res = timed_screen(case, one, 1)      # a pool that runs a single contingency
        _check(res, "screen of one contingency")
        startup.append(wall1)
        for jobs in (1, 2):
            wall, res = timed_screen(case, cset, jobs, cpus[jobs])
            _check(res, f"screen jobs={jobs}")
            if res.simulations != n:
                raise RuntimeError(f"screen jobs={jobs} ran {res.simulations} simulations, expected {n}")
            times[jobs].append(wall)
            penalties[jobs] = [c.penalty for c in res.contingencies]
        if probe_error is None:
            try:
                t1 = _run_probe(ctx, probe_n, 1)
                t2 = _run_probe(ctx, probe_n, 2)
                singles.append(t1)
                pars.append(t2)
                speedups.append(2.0 * t1 / t2)
            except Exception as exc:  # noqa: BLE001 - keep the pool figures
                probe_error = f"{type(exc).__name__}: {exc}"
                print(f"bench: cpu probe failed: {probe_error}", file=sys.stderr)
    if penalties[1] != penalties[2]:
        print("bench: warning: jobs=1 and jobs=2 gave different penalties", file=sys.stderr)
    r1 = statistics.median(n / t for t in times[1])
    r2 = statistics.median(n / t for t in times[2])
    # jobs=1: wall = start-up + n·t_sim; a one-contingency pool: start-up + t_sim
    t_one = statistics.median(startup)
    t_sim = max(0.0, (statistics.median(times[1]) - t_one) / (n - 1)) if n > 1 else float("nan")
    out = {"screen_simulations": n, "screen_per_s_j1": r1, "screen_per_s_j2": r2,
           "screen_s_j1": statistics.median(times[1]), "screen_s_j2": statistics.median(times[2]),
           "pool_speedup": r2 / r1,
           "screen_worker_cpu_s_j1": statistics.median(cpus[1]),
           "screen_worker_cpu_s_j2": statistics.median(cpus[2]),
           "pool_ms_per_sim": t_sim * 1e3, "pool_startup_s": t_one - t_sim if t_sim == t_sim else None}
    if speedups:
        out.update({"cpu_probe_single_s": statistics.median(singles),
                    "cpu_probe_parallel_s": statistics.median(pars),
                    "cpu_probe_speedup": statistics.median(speedups)})
    else:
        out["cpu_probe_speedup"] = None
    if probe_error:
        out["cpu_probe_error"] = probe_error
    return out


def bench_cct(repeats: int) -> dict:
    from pfscreen import load_case
    from pfscreen.io.contingencies import load_contingencies
    case = load_case(CASE)
    cset = load_contingencies(FAULTS)
    times, sims = [], 0
    for _ in range(repeats):
        wall, res = timed_screen(case, cset, 2, cct=True)
        _check(res, "screen --cct")
        if not all(math.isfinite(c.cct) for c in res.contingencies):
            raise RuntimeError("screen --cct: a critical clearing time was not found")
        times.append(wall)
        sims = res.simulations
    return {"cct_s": statistics.median(times), "cct_simulations": sims}


def _f789():
    from dataclasses import replace

    from pfscreen.io.contingencies import load_contingencies
    cs = load_contingencies(FAULTS)
    return replace(cs, items=tuple(c for c in cs if c.bus in (7, 8, 9)))


def bench_optimize(repeats: int) -> dict:
    """optimize on ieee11, faults 7-9 at 0.24 s, at the first load scale (step 0.05 from
    0.5) where they violate their margins with λ = 0; 2 workers."""
    import numpy as np

    from pfscreen import load_case
    from pfscreen.studies.optimization import optimize
    from pfscreen.run.pool import Pool
    from pfscreen.studies.screening import screen
    base = load_case(CASE)
    cs = _f789()
    scale = None
    with Pool(base, jobs=2) as pool:
        for s in np.round(np.arange(0.5, 1.5001, 0.05), 10):
            if screen(base.scaled(float(s)), cs, pool=pool).p_sys > 0:
                scale = float(s)
                break
    if scale is None:
        raise RuntimeError("faults 7-9 never violate their margins up to scale 1.5")
    case = base.scaled(scale)
    times, util, sims = [], [], 0
    for _ in range(repeats):
        with Pool(case, jobs=2) as pool:
            t0 = time.perf_counter()
            res = optimize(case, cs, pool=pool)
            wall = time.perf_counter() - t0
        if not res.converged:
            raise RuntimeError(f"optimize did not reach P_sys = 0: {res.stop_reason}")
        times.append(wall)
        util.append(pool.busy_s / (wall * 2))
        sims = res.simulations
    return {"optimize_s": statistics.median(times), "optimize_simulations": sims, "optimize_scale": scale,
            "optimize_pool_utilization": statistics.median(util)}


def bench_sweep(repeats: int) -> dict:
    """The paper's whole load sweep: ieee11, faults 4-9 at 0.24 s, scales 0.5:1.35:0.05
    (18 scales), every re-optimization; 2 workers."""
    from pfscreen import load_case
    from pfscreen.io.contingencies import load_contingencies
    from pfscreen.run.pool import Pool
    from pfscreen.studies.sweep import parse_scales
    from pfscreen.studies.sweep import sweep
    case = load_case(CASE)
    cs = load_contingencies(FAULTS)
    scales = parse_scales("0.5:1.35:0.05")
    times, util, sims, res = [], [], 0, None
    for _ in range(repeats):
        with Pool(case, jobs=2) as pool:
            t0 = time.perf_counter()
            res = sweep(case, cs, scales, pool=pool)
            wall = time.perf_counter() - t0
        times.append(wall)
        util.append(pool.busy_s / (wall * 2))
        sims = res.simulations
    med = statistics.median(times)
    return {"sweep_s": med, "sweep_simulations": sims, "sweep_simulations_per_s": sims / med,
            "sweep_pool_utilization": statistics.median(util), "sweep_scales": len(scales),
            "sweep_max_scale_fixed": res.max_scale_fixed, "sweep_max_scale_adaptive": res.max_scale_adaptive,
            "sweep_gain_sets": len(res.gain_sets) - 1}


# ---------------------------------------------------------------------------------
# N-1 line lists of the shared PSS/E cases

N1_CASES = {
    "wecc240": ("wecc240/240busWECC_2018_PSS_fixedshunt.raw", "wecc240/240busWECC_2018_PSS_mod.dyr", False),
    "activsg2000": ("activsg2000/ACTIVSg2000.RAW", "activsg2000/ACTIVSg2000_dynamics.dyr", True),
}


def shared_dir():
    """The shared folder (bench_grids.shared_dir: one rule for every section)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import bench_grids
    return bench_grids.shared_dir()


def bench_n1(name: str, jobs: int, sample: int | None, probe_s: float, kinks: str = "locate",
             h_max: float = 0.0, lte_tol: float = 1e-5, newton_tol: float = 1e-8) -> dict:
    import numpy as np

    from pfscreen.cli.common import integrator_options
    from pfscreen.engine.integrator import Options
    from pfscreen.io.contingencies import parse_contingencies
    from pfscreen.io.psse import read_psse
    from pfscreen.io.yamlio import read_yaml
    from pfscreen.run.pool import Pool
    from pfscreen.studies.criteria import Criteria
    from pfscreen.studies.nminus1 import generate, to_yaml
    from pfscreen.studies.screening import screen
    shared = shared_dir()
    if shared is None:
        raise RuntimeError("shared/cases/psse not found (set PFSCREEN_SHARED)")
    raw, dyr, extend = N1_CASES[name]
    t0 = time.perf_counter()
    case, _ = read_psse(shared / "cases" / "psse" / raw, shared / "cases" / "psse" / dyr, unsupported="drop")
    if extend:
        case = case.with_init_limits("extend")
    n1 = generate(case, "lines", clearing=5.0)
    cset = parse_contingencies(read_yaml(f"{name}-n1.yaml", to_yaml(n1, Criteria())))
    n_all = len(cset)
    if sample is not None and sample < n_all:
        pick = np.unique(np.linspace(0, n_all - 1, sample).round().astype(int))
        cset = dataclasses.replace(cset, items=tuple(cset.items[i] for i in pick))
    n = len(cset)
    task_s = []
    # the options as `screen` makes them from its flags (one mapping of --kinks)
    pool = Pool(case, jobs=jobs, options=integrator_options(Options().h, kinks, h_max or None, lte_tol, newton_tol))
    from pfscreen.run.pool import _load_kernels
    _load_kernels(case, pool.options, pool.metric)     # compiled kernels and the case's models, before the clock
    c0 = _children_cpu()
    with OtherLoad():
        try:
            pool.__enter__()
            t_setup = time.perf_counter() - t0
            t1 = time.perf_counter()
            res = screen(case, cset, pool=pool, on_result=lambda k, r: task_s.append(r.get("task_s", math.nan)))
            wall = time.perf_counter() - t1
        finally:
            _close(pool)
    cpu = _children_cpu() - c0
    probe_n = calibrate_probe(probe_s)
    ctx = mp.get_context()
    t_single = _run_probe(ctx, probe_n, 1)
    t_par = _run_probe(ctx, probe_n, jobs) if jobs > 1 else t_single
    probe = jobs * t_single / t_par if jobs > 1 else 1.0
    ts = np.array(task_s)
    delivered = float(np.nansum(ts) / wall)
    counts = {}
    for c in res.contingencies:
        counts[c.status] = counts.get(c.status, 0) + 1
    classes = {}
    for c in res.contingencies:
        classes[str(c.severity_class)] = classes.get(str(c.severity_class), 0) + 1
    rate = n / wall
    p = f"n1_{name}"
    return {f"{p}_listed": n_all, f"{p}_screened": n, f"{p}_jobs": jobs, f"{p}_kinks": kinks, f"{p}_h_max": h_max,
            f"{p}_lte_tol": lte_tol, f"{p}_newton_tol": newton_tol, f"{p}_setup_s": t_setup,
            f"{p}_wall_s": wall, f"{p}_per_s": rate, f"{p}_full_s_estimate": n_all / rate,
            f"{p}_sim_s_median": float(np.nanmedian(ts)), f"{p}_sim_s_p90": float(np.nanpercentile(ts, 90)),
            f"{p}_sim_s_max": float(np.nanmax(ts)), f"{p}_worker_cpu_s": cpu, f"{p}_parallelism": delivered,
            f"{p}_cpu_probe_speedup": probe, f"{p}_pool_efficiency": delivered / probe if probe else None,
            f"{p}_statuses": counts, f"{p}_severity_classes": classes,
            f"{p}_failed": [f"{c.name}: {c.message}" for c in res.contingencies if c.status == "failed"][:5]}
# the Dask executor against the local pool



def _executor(case, kind: str, batch_size=None):
    if kind == "local":
        from pfscreen.run.pool import Pool
        return Pool(case, jobs=2)
    from pfscreen.run.cluster import DaskExecutor
    return DaskExecutor(case, jobs=2, batch_size=batch_size)


def _overhead_ms(ex, tasks, workers: int = 2) -> tuple[float, float, list]:
    """Wall time of ``tasks`` on a started executor and the executor's cost per task (ms)."""
    busy0 = ex.busy_s
    with OtherLoad():
        t0 = time.perf_counter()
        out = ex.map(tasks)
        wall = time.perf_counter() - t0
    busy = ex.busy_s - busy0
    return wall, (wall * workers - busy) / len(tasks) * 1e3, out


def _fresh(case, kind: str, tasks) -> tuple[float, float, list]:
    """(total wall time of a fresh executor running ``tasks``, its start-up part, results)."""
    with OtherLoad():
        t0 = time.perf_counter()
        ex = _executor(case, kind)
        ex.__enter__()
        t_start = time.perf_counter() - t0
        try:
            out = ex.map(tasks)
            total = time.perf_counter() - t0
        finally:
            if kind == "local":
                _close(ex)
            else:
                ex.close()
    return total, t_start, out


def _penalties(out) -> list:
    bad = [r for r in out if r.get("status") == "failed"]
    if bad:
        raise RuntimeError(f"{len(bad)} tasks failed, e.g. {bad[0].get('message')}")
    return [r.get("penalty") for r in out]


class _Rounds:
    """Fresh executors of both kinds on one task list, round after round: their total and
    start-up times, their results checked against the first run's, a CPU probe per round."""

    def __init__(self, what: str, ctx, probe_n: int):
        self.what, self.ctx, self.probe_n = what, ctx, probe_n
        self.total = {"local": [], "dask": []}
        self.start = {"local": [], "dask": []}
        self.speedups: list = []
        self.task_s: list = []         # mean time of a task in a worker, per run
        self.ref = None

    def check(self, kind: str, out) -> None:
        p = _penalties(out)
        if self.ref is None:
            self.ref = p
        elif p != self.ref:
            raise RuntimeError(f"{self.what} {kind}: penalties differ from the first run's")

    def fresh(self, case, kind: str, tasks) -> None:
        total, t_start, out = _fresh(case, kind, tasks)
        self.total[kind].append(total)
        self.start[kind].append(t_start)
        self.task_s.append(sum(r.get("task_s", 0.0) for r in out) / len(out))
        self.check(kind, out)

    def probe(self) -> None:
        t1, t2 = _run_probe(self.ctx, self.probe_n, 1), _run_probe(self.ctx, self.probe_n, 2)
        self.speedups.append(2.0 * t1 / t2)

    def report(self, prefix: str) -> dict:
        med = statistics.median
        out = {}
        for kind in ("local", "dask"):
            out[f"{prefix}_{kind}_total_s"] = med(self.total[kind])
            out[f"{prefix}_{kind}_startup_s"] = med(self.start[kind])
        out[f"{prefix}_total_ratio"] = out[f"{prefix}_dask_total_s"] / out[f"{prefix}_local_total_s"]
        out[f"{prefix}_cpu_probe_speedup"] = med(self.speedups)
        out[f"{prefix}_task_s"] = med(self.task_s)
        return out


def load_large_case():
    from pfscreen.io.psse import read_psse
    shared = shared_dir()
    if shared is None:
        raise RuntimeError("shared/cases/psse not found (set PFSCREEN_SHARED)")
    raw = os.path.join(shared, "cases", "psse", "activsg2000", "ACTIVSg2000.RAW")
    dyr = os.path.join(shared, "cases", "psse", "activsg2000", "ACTIVSg2000_dynamics.dyr")
    case, _ = read_psse(raw, dyr, unsupported="drop")
    return case.with_init_limits("extend")


def bench_dask(repeats: int, copies: int, large_tasks: int, large_repeats: int, probe_s: float) -> dict:
    """The Dask executor against the local pool (see the module doc)."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise RuntimeError("Dask is not installed (pip install '.[dask]')") from None
    from pfscreen import load_case
    from pfscreen.io.contingencies import load_contingencies
    from pfscreen.run.pool import sim_task
    case = load_case(CASE)
    lam = [0.0] * len(case.gain_names())
    base = load_contingencies(FAULTS)
    tasks = [sim_task(case.scale, c.bus, c.duration * (0.5 + 0.5 * k / max(1, copies - 1)), c.x, lam)
             for k in range(copies) for c in base]
    ctx = mp.get_context()
    rounds = _Rounds("ieee11", ctx, calibrate_probe(probe_s))
    walls = {"local": [], "dask": []}
    over = {"local": [], "dask": []}
    batch = {}
    for r in range(repeats):
        for kind in ("local", "dask"):
            rounds.fresh(case, kind, tasks)
            with _executor(case, kind) as ex:
                ex.map(tasks[:4])                                # started, workers warm
                wall, ov, out = _overhead_ms(ex, tasks)
                rounds.check(kind, out)
                walls[kind].append(wall)
                over[kind].append(ov)
                if kind == "dask" and r == 0:
                    for b in (1, 4, 16, None):
                        ex.batch_size = b
                        batch[str(b or "auto")] = round(_overhead_ms(ex, tasks)[1], 3)
                    ex.batch_size = None
        rounds.probe()
    med = statistics.median
    out = {"dask_small_tasks": len(tasks), **rounds.report("dask_small")}
    for kind in ("local", "dask"):
        out[f"dask_small_{kind}_wall_s"] = med(walls[kind])
        out[f"dask_small_{kind}_overhead_ms_per_task"] = med(over[kind])
    out["dask_small_wall_ratio"] = out["dask_small_dask_wall_s"] / out["dask_small_local_wall_s"]
    out["dask_batch_overhead_ms"] = batch
    if large_tasks > 0:
        out.update(bench_dask_large(large_tasks, large_repeats, ctx, rounds.probe_n))
    return out


def bench_dask_large(n: int, repeats: int, ctx, probe_n: int) -> dict:
    from pfscreen.run.pool import sim_task
    case = load_large_case()
    lam = [0.0] * len(case.gain_names())
    # buses spread over the case, one 0.1 s fault each
    step = max(1, len(case.buses) // n)
    tasks = [sim_task(case.scale, case.buses[k * step].key, 0.1, None, lam) for k in range(n)]
    rounds = _Rounds("ACTIVSg2000", ctx, probe_n)
    for _ in range(repeats):
        for kind in ("local", "dask"):
            rounds.fresh(case, kind, tasks)
        rounds.probe()
    return {"dask_large_tasks": n, **rounds.report("dask_large")}


# ---------------------------------------------------------------------------------
# CPU probe: what two processes can gain on this machine

def _probe_loop(n: int) -> float:
    import numpy as np
    a = np.linspace(0.0, 1.0, 32)
    b = np.ones(32)
    s = 0.0
    for _ in range(n):
        c = np.sin(a) * b + a
        b = np.sqrt(c * c + 1.0) - c
        s += float(c.sum())
    return s


def _probe_child(n: int, barrier, queue) -> None:
    try:
        _probe_loop(50)                          # warm up numpy in this process
        if barrier is not None:
            barrier.wait(timeout=60)
        t0 = time.perf_counter()                 # CLOCK_MONOTONIC: comparable across processes
        _probe_loop(n)
        queue.put((t0, time.perf_counter()))
    except BaseException as exc:                 # noqa: BLE001 - reported to the parent
        queue.put(("error", repr(exc)))


def _run_probe(ctx, n: int, procs: int) -> float:
    """Wall time (s) of ``procs`` processes each running the probe loop, from the common
    start to the last finish."""
    queue = ctx.Queue()
    barrier = ctx.Barrier(procs) if procs > 1 else None
    ps = [ctx.Process(target=_probe_child, args=(n, barrier, queue), daemon=True) for _ in range(procs)]
    with OtherLoad():
        for p in ps:
            p.start()
        try:
            out = [queue.get(timeout=300) for _ in range(procs)]
        finally:
            for p in ps:
                p.join(timeout=10)
                if p.is_alive():
                    p.terminate()
                    p.join()
    for o in out:
        if o[0] == "error":
            raise RuntimeError(f"probe process failed: {o[1]}")
    return max(e for _, e in out) - min(s for s, _ in out)


def calibrate_probe(target_s: float) -> int:
    """Loop count for which the probe takes about ``target_s`` in this process."""
    n = 2000
    while True:
        t0 = time.perf_counter()
        _probe_loop(n)
        dt = time.perf_counter() - t0
        if dt > 0.1:
            break
        n *= 4
    return max(1, int(n * target_s / dt))


# ---------------------------------------------------------------------------------

def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--quick", action="store_true", help="fewer repeats (a rough figure in less time)")
    ap.add_argument("--repeats", type=int, default=None, help="repeats of the single simulation (21; quick 5)")
    ap.add_argument("--pool-repeats", type=int, default=None,
                    help="repeats of each screening measurement (5; quick 3)")
    ap.add_argument("--copies", type=int, default=4, help="copies of the 6 ieee11 faults to screen (4)")
    ap.add_argument("--grids", choices=("all", "none", "only"), default="all",
                    help="the large-grid sections: with the others (all), skipped (none), alone (only)")
    ap.add_argument("--grid-sections", default="ieee11,grid,zip,scaling,machines,activsg",
                    help="which large-grid sections (comma-separated)")
    ap.add_argument("--n1", default="", help="N-1 line lists to screen: wecc240, activsg2000 (comma-separated)")
    ap.add_argument("--n1-sample", type=int, default=None, help="screen this many contingencies of each list")
    ap.add_argument("--n1-jobs", type=int, default=2, help="workers for the N-1 screens (2)")
    ap.add_argument("--n1-only", action="store_true", help="only the N-1 sections")
    ap.add_argument("--n1-kinks", choices=("locate", "step", "step-limits"), default="locate",
                    help="the integrator's treatment of clips crossed inside a step (screen --kinks)")
    ap.add_argument("--n1-h-max", type=float, default=0.0, metavar="S",
                    help="let the steps grow to S where the local error allows (screen --h-max; default fixed)")
    ap.add_argument("--n1-lte-tol", type=float, default=1e-5, help="screen --lte-tol")
    ap.add_argument("--n1-newton-tol", type=float, default=1e-8, help="screen --newton-tol")
    ap.add_argument("--only", default=None, metavar="SECTIONS",
                    help="comma-separated sections to run: simulate, pool, cct, optimize, sweep, dask, gradient "
                         "(default all)")
    ap.add_argument("--dask-copies", type=int, default=40,
                    help="durations of each ieee11 fault in the Dask small-task list (40: 240 tasks)")
    ap.add_argument("--large-tasks", type=int, default=16,
                    help="ACTIVSg2000 bus faults in the Dask large-task list (16; 0 skips it)")
    a = ap.parse_args()
    rep = a.repeats if a.repeats is not None else (5 if a.quick else 21)
    prep = a.pool_repeats if a.pool_repeats is not None else (3 if a.quick else 5)
    cct_rep = 1 if a.quick else 3
    for name, v in (("--repeats", rep), ("--pool-repeats", prep), ("--copies", a.copies)):
        if v < 1:
            ap.error(f"{name} must be at least 1")

    out: dict = {}
    errors: dict = {}
    busy0 = busy_cpus()
    # The pool sections run first, while this process has not run a simulation, so the
    # first pool pays the kernel loading a real `pfscreen screen` pays.
    def grids():
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        import bench_grids
        res = bench_grids.run(set(a.grid_sections.split(",")), a.quick)
        return {"large_grids": res}

    grid_section = [("large grids", grids, ("large_grids",))]
    sections = [] if a.grids == "only" else [
        ("pool + cpu probe", lambda: bench_pool(prep, a.copies, 0.5 if a.quick else 1.0),
         ("screen_per_s_j1", "screen_per_s_j2", "pool_speedup", "cpu_probe_speedup")),
        ("cct", lambda: bench_cct(cct_rep), ("cct_s",)),
        ("optimize", lambda: bench_optimize(cct_rep), ("optimize_s", "optimize_simulations")),
        ("sweep", lambda: bench_sweep(1 if a.quick else 3), ("sweep_s", "sweep_simulations_per_s")),
        ("simulate", lambda: bench_simulate(rep), ("simulate_ms", "steps", "us_per_step")),
        ("gradient", lambda: bench_gradient(5 if a.quick else 11), ("gradient_ieee11_b7_ratio",)),
        ("dask", lambda: bench_dask(prep, a.dask_copies, a.large_tasks, 1 if a.quick else 3,
                                    0.5 if a.quick else 1.0),
         ("dask_small_dask_overhead_ms_per_task", "dask_large_total_ratio")),
    ]
    if a.only:
        wanted = {w.strip() for w in a.only.split(",")}
        known = {"simulate", "pool", "cct", "optimize", "sweep", "dask", "gradient"}
        if not wanted <= known:
            ap.error(f"unknown sections {', '.join(sorted(wanted - known))}")
        sections = [sec for sec in sections if sec[0].split(" ")[0] in wanted]
    if a.grids != "none":
        sections += grid_section
    n1 = [x for x in a.n1.split(",") if x]
    for x in n1:
        if x not in N1_CASES:
            ap.error(f"--n1: unknown case {x!r} (one of {', '.join(N1_CASES)})")
    if a.n1_only:
        sections = []
    sections += [(f"n1 {x}", (lambda x=x: bench_n1(x, a.n1_jobs, a.n1_sample, 0.5 if a.quick else 1.0, a.n1_kinks,
                                                       a.n1_h_max, a.n1_lte_tol, a.n1_newton_tol)),
                  (f"n1_{x}_per_s",)) for x in n1]
    from pfscreen.run.threads import single_blas_thread
    single_blas_thread()                        # as the command line runs (run/threads.py)
    parts: dict = {}
    for name, fn, keys in sections:
        if not a.json:
            print(f"bench: {name} ...", file=sys.stderr, flush=True)
        try:
            parts[name] = fn()
        except Exception as exc:  # noqa: BLE001 - report, go on with the others
            errors[name] = f"{type(exc).__name__}: {exc}"
            print(f"bench: {name} failed: {errors[name]}", file=sys.stderr)
            traceback.print_exc(file=sys.stderr)
            parts[name] = dict.fromkeys(keys)
    order = ["simulate", "gradient", "pool + cpu probe", "cct", "optimize", "sweep", "dask", "large grids"]
    for name in order + [f"n1 {x}" for x in n1]:
        out.update(parts.get(name, {}))
    ps, cs = out.get("pool_speedup"), out.get("cpu_probe_speedup")
    out["pool_efficiency"] = ps / cs if ps and cs else None
    out["cpus"] = mp.cpu_count()
    during = sorted(_OTHER)
    out["other_load_cpus"] = {"start": busy0,
                              "median": round(statistics.median(during), 2) if during else None,
                              "max": round(during[-1], 2) if during else None}
    worst = max((v for v in (busy0, during[-1] if during else None) if v is not None), default=None)
    if worst is not None and worst > 0.25:
        # other work takes CPU from the pool and from the probe at different moments,
        # so the parallel figures (and their ratio) scatter
        print(f"bench: warning: other work used up to {worst:.2f} of {out['cpus']} CPUs during the "
              "benchmark; the parallel figures are unreliable, run it again on a quiet machine",
              file=sys.stderr)
    out["repeats"] = {"simulate": rep, "screen": prep, "cct": cct_rep}
    if errors:
        out["errors"] = errors
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            if k == "large_grids":
                sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
                import bench_grids
                print(f"{k:>28}:")
                for line in bench_grids.summary_lines(v):
                    print(f"{'':>30}{line}")
            elif isinstance(v, float):
                print(f"{k:>28}: {v:.4g}")
            elif isinstance(v, dict):
                print(f"{k:>28}: " + ", ".join(f"{kk}={vv}" for kk, vv in v.items()))
            else:
                print(f"{k:>28}: {v}")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
