"""Running many independent simulations: a process pool that survives crashes.

Each worker loads the case once (in its initializer) and keeps one ``Simulator`` per
load scale, so start-up and power-flow work happen once per worker, not per task.
Tasks are plain tuples; results come back in task order, whatever the worker count,
and every simulation is computed by the same code from the same inputs, so results
are bit-identical for any ``jobs``.

A task that raises is returned as a failed result with its reason. A task that kills
its worker (segfault, out of memory, ``kill -9``) breaks the pool: the tasks that were
in flight are then re-run one at a time in a fresh single-worker pool, so the culprit
is identified and recorded as failed and the innocent ones still finish.

Workers and signals: a worker ignores SIGINT (the parent handles Ctrl-C) and takes the
default action on SIGTERM (no inherited Python handler, so no traceback when the pool
stops it), both set right after the fork. A worker dies with its parent: on Linux the
kernel kills it when the parent dies (``PR_SET_PDEATHSIG``), and everywhere a watch
thread ends it once its parent process is gone, so a ``kill -9`` of the parent never
leaves workers running or holding its stdout. The watch thread starts in the worker's
initializer, not in the fork handler: other libraries' fork handlers run after ours (h5py
releases its global lock there), and ``Thread.start`` waits for the new thread, which can
meet a garbage collection that finalizes an inherited h5py object and needs that lock. When ``map`` is interrupted (Ctrl-C,
SIGTERM, any exception) the workers are killed at once rather than left to finish
their current tasks.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections import deque
from contextlib import contextmanager
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Callable

import numpy as np

from pfscreen.errors import InputError, PowerFlowError

_W: dict = {}


def default_jobs() -> int:
    return max(1, min(2, os.cpu_count() or 1))


# ---------------------------------------------------------------------------------
# worker side

_FORKING = {"parent": None}      # set while a Pool starts workers: the parent's pid
_WATCH = {"parent": None}        # in a forked worker: the parent its initializer watches


def _after_fork_in_child() -> None:
    """Runs in every child forked while a Pool starts workers, before anything else."""
    parent = _FORKING["parent"]
    if parent is None:
        return
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # the parent handles Ctrl-C
    signal.signal(signal.SIGTERM, signal.SIG_DFL)     # stopped quietly, without the parent's handler
    _die_with_parent(parent)
    _WATCH["parent"] = parent       # no thread here: see the module doc


def _die_with_parent(parent: int) -> None:
    """Ask the kernel to kill this process with ``parent``; exit now if it is gone."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)      # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:                          # the parent died before prctl
        os._exit(1)


def _watch_parent(parent: int) -> None:
    """A daemon thread that ends this process once ``parent`` is gone (where there is
    no PR_SET_PDEATHSIG, or it was reset by an exec)."""
    def watch():
        import time
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)
    threading.Thread(target=watch, name="pfscreen-parent-watch", daemon=True).start()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def worker_state(case, options, metric) -> dict:
    """What a worker keeps for one case: the case, its options and one Simulator per
    load scale (built on first use)."""
    return {"case": case, "options": options, "metric": metric, "sims": {}}


@contextmanager
def using_state(state: dict):
    """Run tasks against ``state`` (a :func:`worker_state`) instead of this process's
    pool state: an executor whose workers serve several cases binds one per batch."""
    global _W
    old, _W = _W, state
    try:
        yield
    finally:
        _W = old


def _init_worker(case, options, metric, ignore_sigint=True):
    from pfscreen.run.threads import single_blas_thread
    single_blas_thread()                       # the pool is the parallelism: no BLAS threads on top
    if ignore_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent handles Ctrl-C
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    parent, _WATCH["parent"] = _WATCH["parent"], None
    if parent is not None:
        _watch_parent(parent)
    _W.clear()
    _W.update(worker_state(case, options, metric))
    # a fork inherits the parent's warm-up Simulator for this very case: reuse it
    pre = _PREBUILT.get(id(case))
    if pre is not None and pre.case is case and pre.options == options and pre.metric_options == metric:
        _W["sims"][case.scale] = pre


def _simulator(scale: float):
    from pfscreen.studies.simulate import Simulator
    sims = _W["sims"]
    if scale not in sims:
        case = _W["case"] if scale == _W["case"].scale else _W["case"].scaled(scale)
        try:
            sims[scale] = Simulator(case, _W["options"], _W["metric"])
        except (PowerFlowError, InputError) as exc:
            sims[scale] = exc
    sim = sims[scale]
    if isinstance(sim, Exception):
        raise sim
    return sim


def sim_task(scale: float, bus: int, duration: float, x, gains, keep: bool = False) -> tuple:
    """The task of one fault simulation: load scale, fault bus, duration (s), fault
    reactance (pu, None: the case's), gains λ, and whether to return the trajectory."""
    return ("sim", float(scale), bus, float(duration), x, tuple(map(float, gains)), keep)


def event_task(scale: float, events, gains, keep: bool = False, criteria=None, t_end=None) -> tuple:
    """The task of one run of a timed event list (engine Events) with the security
    ``criteria`` (a ``studies.criteria.Criteria``, whose stability rule decides the
    verdict; None: the spread rule and no criteria)."""
    return ("events", float(scale), tuple(events), tuple(map(float, gains)), keep, criteria, t_end)


def cct_event_task(scale: float, events, clearing, gains, criteria, start: float, tol: float,
                   max_duration: float) -> tuple:
    """The task of a critical clearing time search on an event list: the events at
    indices ``clearing`` (and every later one with them) are moved, the duration from
    the first fault to them bisected, under the stability rule of ``criteria``."""
    return ("cct_events", float(scale), tuple(events), tuple(clearing), tuple(map(float, gains)), criteria,
            float(start), float(tol), float(max_duration))


def run_task(task: tuple) -> dict:
    """Execute one task in this process. Never raises: failures come back as results.
    ``task_s`` in the result is the time the task took here (for pool utilization)."""
    import time
    t0 = time.perf_counter()
    r = _run_task(task)
    r["task_s"] = time.perf_counter() - t0
    return r


def _run_task(task: tuple) -> dict:
    kind = task[0]
    try:
        if kind == "sim":
            return _task_sim(*task[1:])
        if kind == "cct":
            return _task_cct(*task[1:])
        if kind == "grad":
            return _task_grad(*task[1:])
        if kind == "grad_events":
            return _task_grad_events(*task[1:])
        if kind == "events":
            return _task_events(*task[1:])
        if kind == "cct_events":
            return _task_cct_events(*task[1:])
        if kind == "crash":          # for tests of crash isolation
            os._exit(13)
        raise ValueError(f"unknown task kind {kind!r}")
    except PowerFlowError as exc:
        return {"status": "failed", "message": f"no power-flow solution: {exc}"}
    except InputError as exc:
        return {"status": "failed", "message": f"no valid operating point: {exc}"}
    except Exception as exc:  # noqa: BLE001 - recorded, the run goes on
        return {"status": "failed", "message": f"{type(exc).__name__}: {exc}"}


def _task_sim(scale, bus, duration, x, gains, keep=False, t_end=None):
    from pfscreen.studies.simulate import Fault
    from pfscreen.studies.metrics import normalize_summary
    sim = _simulator(scale)
    sim.set_gains(np.asarray(gains, dtype=float))
    res = sim.run(Fault(bus, duration, x=x), t_end=t_end, keep=keep)
    out = normalize_summary(res.summary(), res.t_clear, float(res.t[-1]), res.t_clear + sim.metric_options.T)
    if keep:
        out["trajectory"] = res
    return out


def grad_task(scale: float, bus: int, duration: float, x, gains) -> tuple:
    """The task of one fault simulation with the exact gradient of its penalty (adjoint):
    the result is the simulation summary plus ``gradient`` (dP/dλ) and ``gradient_metric``
    (dM/dλ), lists in the case's gain order (zero where P is capped)."""
    return ("grad", float(scale), bus, float(duration), x, tuple(map(float, gains)))


def _task_grad(scale, bus, duration, x, gains):
    from pfscreen.studies.gradients import penalty_gradient
    from pfscreen.studies.simulate import Fault
    sim = _simulator(scale)
    g = penalty_gradient(sim, Fault(bus, duration, x=x), gains=np.asarray(gains, dtype=float))
    return dict(g.summary, gradient=g.d_penalty.tolist(), gradient_metric=g.d_metric.tolist(),
                adjoint=g.stats)


def grad_event_task(scale: float, events, gains) -> tuple:
    """``grad_task`` for a timed event list (engine Events; the spread stability rule)."""
    return ("grad_events", float(scale), tuple(events), tuple(map(float, gains)))


def _task_grad_events(scale, events, gains):
    from pfscreen.studies.gradients import penalty_gradient
    sim = _simulator(scale)
    g = penalty_gradient(sim, events=list(events), gains=np.asarray(gains, dtype=float))
    return dict(g.summary, gradient=g.d_penalty.tolist(), gradient_metric=g.d_metric.tolist(),
                adjoint=g.stats)


def _task_events(scale, events, gains, keep=False, criteria=None, t_end=None):
    from pfscreen.studies.metrics import normalize_summary
    sim = _simulator(scale)
    sim.set_gains(np.asarray(gains, dtype=float))
    res = sim.run(events=list(events), t_end=t_end, keep=keep, criteria=criteria)
    out = normalize_summary(res.summary(), res.t_clear, float(res.t[-1]), res.t_clear + sim.metric_options.T)
    if keep:
        out["trajectory"] = res
    return out


def _task_cct(scale, bus, x, gains, start, tol, max_duration):
    """Critical clearing time by bisection on the fault duration (loss of synchronism)."""
    from pfscreen.studies.simulate import Fault
    sim = _simulator(scale)
    sim.set_gains(np.asarray(gains, dtype=float))
    return _bisect(lambda d: sim.run(Fault(bus, d, x=x), keep=False), start, tol, max_duration)


def _task_cct_events(scale, events, clearing, gains, criteria, start, tol, max_duration):
    """Critical clearing time of an event list (see ``cct_event_task``)."""
    from pfscreen.studies.sequence import shift_clearing
    if not clearing or not any(e.action in ("fault", "line_fault") for e in events):
        return {"status": "ok", "cct": float("nan"), "simulations": 0,
                "message": "no fault cleared by marked events: no critical clearing time"}
    sim = _simulator(scale)
    sim.set_gains(np.asarray(gains, dtype=float))
    rule = criteria.stability.rule if criteria is not None else "spread"
    return _bisect(lambda d: sim.run(events=shift_clearing(list(events), list(clearing), d), keep=False, rule=rule),
                   start, tol, max_duration)


def _bisect(run, start, tol, max_duration):
    """The largest clearing time d (within ``tol``) for which ``run(d)`` stays stable:
    grow or shrink from ``start`` by 1.5× to bracket it, then bisect."""
    n = 0

    def stable(d):
        nonlocal n
        n += 1
        r = run(d)
        if r.status == "newton_failed" or r.status == "failed":
            raise RuntimeError(f"simulation failed at duration {d:.4f} s: {r.message}")
        return r.stable

    lo, hi = 0.0, None
    d = start
    if stable(d):
        lo = d
        while hi is None:
            d = min(d * 1.5, max_duration)
            if stable(d):
                lo = d
                if d >= max_duration:
                    return {"status": "ok", "cct": float("inf"), "simulations": n,
                            "message": f"stable up to {max_duration:g} s"}
            else:
                hi = d
    else:
        hi = d
        while True:
            d = d / 1.5
            if d < tol:
                return {"status": "ok", "cct": 0.0, "simulations": n,
                        "message": "unstable even for the shortest fault"}
            if stable(d):
                lo = d
                break
            hi = d
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:           # the float resolution of a time: as fine as it gets
            break
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return {"status": "ok", "cct": lo, "cct_upper": hi, "simulations": n, "message": ""}


# ---------------------------------------------------------------------------------
# parent side

_KERNELS_LOADED = False
_PREBUILT: dict = {}     # id(case) -> Simulator built in the parent, inherited by forks


def warm_kernels(case, state: dict | None = None) -> None:
    """Load (compiling and caching them where numba's cache lacks them) every compiled
    kernel a task on ``case`` uses, by a short fault that touches them all (events,
    outputs). ``state``: a :func:`worker_state` whose Simulator for the case's scale is
    built and used for this (a worker's first task then finds it ready). Raises what the
    case raises (no power flow, ...).

    Processes sharing numba's cache directory never write it at once: the first to warm
    a kind of case holds a lock file there while it compiles and writes, the others wait,
    and it then notes the kind in the lock file; a kind noted there is warmed by any
    number of processes at once (they only read the cache), so a hundred workers starting
    on a warm cache do not queue."""
    from pfscreen.studies.simulate import Fault, Simulator

    def warm():
        if state is None:
            sim = Simulator(case)
        else:
            with using_state(state):
                sim = _simulator(case.scale)
        res = sim.run(Fault(case.buses[0].key, 0.01), t_end=case.fault_time + 0.03, keep=True,
                      states=bool(len(sim.system.m_lam)))
        if len(sim.system.m_lam):         # the adjoint's entries too (gradient tasks)
            from pfscreen.engine.adjoint import gains_gradient
            gains_gradient(sim.system, res.trajectory, np.zeros_like(res.omega), np.zeros_like(res.v))

    _with_cache_lock(_kernel_kind(case), warm)


def _kernel_kind(case) -> str:
    """What decides which compiled kernels a case's tasks load: the device models, the
    load model and the network size, with the numba and Python versions (numba keys its
    cache entries on them)."""
    import hashlib
    import numba
    models = sorted({d.model for g in case.generators
                     for d in (g.machine, g.exciter, g.governor, g.stabilizer) if d is not None})
    text = "|".join([numba.__version__, sys.version.split()[0], repr(getattr(case, "load_model", None)),
                     str(len(case.buses)), *models])
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def _with_cache_lock(kind: str, fn) -> None:
    """Run ``fn`` with the cache directory's lock file: shared where ``kind`` is noted in
    it (the cache holds its kernels), else exclusive and then noted. Without a cache
    directory, or where the lock cannot be made, ``fn`` runs unlocked."""
    d = os.environ.get("NUMBA_CACHE_DIR") or ""
    fd = None
    try:
        import fcntl
        if d:
            os.makedirs(d, exist_ok=True)
            fd = os.open(os.path.join(d, ".pfscreen-warm.lock"), os.O_CREAT | os.O_RDWR | os.O_CLOEXEC, 0o644)
    except (OSError, ImportError):
        fd = None
    if fd is None:
        fn()
        return

    def noted() -> bool:
        os.lseek(fd, 0, os.SEEK_SET)
        return kind in os.read(fd, 1 << 20).decode(errors="replace").split()

    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH)
        except OSError:                         # a file system without locks
            fn()
            return
        if not noted():
            fcntl.flock(fd, fcntl.LOCK_EX)      # (releases the shared lock while it waits)
            if not noted():
                fn()
                try:
                    os.lseek(fd, 0, os.SEEK_END)
                    os.write(fd, (kind + "\n").encode())
                except OSError:                 # a full disk: the next warm-up is exclusive again
                    pass
                return
            fcntl.flock(fd, fcntl.LOCK_SH)      # a sibling has just warmed it
        fn()
    finally:
        os.close(fd)                            # closing releases the lock


def _load_kernels(case, options, metric) -> None:
    """Load the compiled kernels in the parent once, so forked workers inherit them
    instead of each spending ~0.2 s loading them from numba's cache; and build the
    case's Simulator here, so the workers inherit that too."""
    global _KERNELS_LOADED
    from pfscreen.studies.simulate import Simulator
    try:
        if id(case) not in _PREBUILT:
            _PREBUILT.clear()
            _PREBUILT[id(case)] = Simulator(case, options, metric)
        if not _KERNELS_LOADED:
            warm_kernels(case)
            _KERNELS_LOADED = True
    except Exception:  # noqa: BLE001 - only a warm-up; the workers report real errors
        _PREBUILT.pop(id(case), None)


def _context():
    """fork where available: workers start in milliseconds with the kernels loaded."""
    import multiprocessing as mp
    return mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None

class Pool:
    """A pool of ``jobs`` worker processes for one case (``jobs=0``: run in-process)."""

    def __init__(self, case, options=None, metric=None, jobs: int | None = None):
        from pfscreen.engine.integrator import Options
        self.case = case
        self.options = options or Options()
        self.metric = metric or case.metric
        self.jobs = default_jobs() if jobs is None else jobs
        self._ex: ProcessPoolExecutor | None = None
        self.tasks_run = 0
        self.crashes = 0
        self.busy_s = 0.0       # summed task time in the workers (utilization = busy / (wall · jobs))

    def _executor(self, workers: int) -> ProcessPoolExecutor:
        _load_kernels(self.case, self.options, self.metric)
        _FORKING["parent"] = os.getpid()
        return ProcessPoolExecutor(max_workers=workers, mp_context=_context(), initializer=_init_worker,
                                   initargs=(self.case, self.options, self.metric))

    def __enter__(self):
        if self.jobs == 0:
            _init_worker(self.case, self.options, self.metric, ignore_sigint=False)
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self, kill: bool = False):
        """Shut the workers down; ``kill``: at once, without waiting for running tasks."""
        if self._ex is not None:
            ex, self._ex = self._ex, None
            _shutdown(ex, kill)
        _FORKING["parent"] = None

    def map(self, tasks: list[tuple], on_result: Callable[[int, dict], None] | None = None) -> list[dict]:
        """Run ``tasks``; return their results in order. ``on_result(i, r)`` is called
        as each finishes (in completion order) - the place to save and report progress."""
        results: list[dict | None] = [None] * len(tasks)

        def done(i, r):
            results[i] = r
            self.tasks_run += 1
            self.busy_s += r.get("task_s", 0.0)
            if on_result is not None:
                on_result(i, r)

        if self.jobs == 0:
            for i, t in enumerate(tasks):
                done(i, run_task(t))
            return results
        pending = deque(range(len(tasks)))
        isolate: deque[int] = deque()
        while pending or isolate:
            if isolate:
                i = isolate.popleft()
                ex = self._executor(1)
                try:
                    done(i, ex.submit(run_task, tasks[i]).result())
                except BrokenProcessPool:
                    self.crashes += 1
                    done(i, {"status": "failed", "message": "the worker process died running this contingency"})
                except BaseException:
                    _shutdown(ex, kill=True)
                    raise
                _shutdown(ex, kill=False)
                continue
            if self._ex is None:
                self._ex = self._executor(self.jobs)
            inflight = {}
            try:
                while pending or inflight:
                    while pending and len(inflight) < 2 * self.jobs:
                        i = pending.popleft()
                        inflight[self._ex.submit(run_task, tasks[i])] = i
                    fin, _ = wait(inflight, return_when=FIRST_COMPLETED)
                    for f in fin:
                        r = f.result()          # raises BrokenProcessPool if the worker died
                        done(inflight.pop(f), r)
            except BrokenProcessPool:
                self.crashes += 1
                isolate.extend(sorted(inflight.values()))
                self.close(kill=True)
            except BaseException:
                self.close(kill=True)
                raise
        return results


def _shutdown(ex: ProcessPoolExecutor, kill: bool) -> None:
    """Stop an executor's workers (``kill``: SIGKILL at once, so a long task never delays
    an interrupt, and join them without waiting on the executor's own threads, which can
    block on a pipe to a dead worker)."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    if not kill:
        try:
            ex.shutdown(wait=True, cancel_futures=True)
            return
        except (OSError, ValueError, RuntimeError):
            pass
    for proc in procs:
        try:
            proc.kill()
        except (OSError, ValueError, AttributeError):
            pass
    try:
        ex.shutdown(wait=False, cancel_futures=True)
    except (OSError, ValueError, RuntimeError):
        pass
    for proc in procs:
        try:
            proc.join(timeout=5)
        except (OSError, ValueError, AssertionError, AttributeError):
            pass
