"""Cold-cache compilation in parallel: the kernels a case needs that numba's disk cache
lacks are compiled by two child processes, which write them to the cache; the parent
(System) meanwhile solves the power flow and builds its arrays, then loads them.

On a cold cache a large case compiles for about a minute in one process (the engine
~20 s, each family 0.2-4 s); split over two processes it takes about half. The split is
by *compile groups*: families whose kernels reach a common non-inlined compiled helper
(e.g. the four subtransient machines, IEEET1 and the DC16 exciters) are compiled in the
same child, since two processes must never compile (and write the cache index of) the
same function at once. The engine comes in three such groups (the residual, the
factorization and solve, the integrator: ``_engine_parts``), compiled for the argument
types of a two-bus GENCLS case (the engine's compiled functions are typed by the case's
array types, not by its models).

"Cold" is read from numba's cache index files (``_cached``). A wrong guess only costs
time: a kernel thought cached is compiled by the parent as before, one thought missing is
loaded by a child. ``PFSCREEN_PARALLEL_COMPILE=0`` turns this off (children run with it).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

ENV = "PFSCREEN_PARALLEL_COMPILE"
MIN_SPLIT_S = 4.0         # the lighter child's estimated work (CPU s) below which children do not pay:
                          # each costs ~1 s to start, the engine is no faster in one, and a cold
                          # ieee11 (engine ~18 s then, in one part, its families ~2 s) measured
                          # 2-3 s slower split
_CHILD_TIMEOUT_S = 600.0

_pending: list = []       # (Popen, lock fd) of running children


def _engine_parts() -> dict:
    """The engine in three parts that share no compiled function (the integrator calls the
    kernels through pointers, ``kernels.engine_table``), so that two children can compile
    them side by side: name -> (entry points, their estimated compile time in CPU s, in
    the units of ``_cost``)."""
    from pfscreen.engine import integrator, kernels
    return {"engine.evaluate": ([kernels.evaluate], 5.0),
            "engine.factor": ([kernels.build_and_factor, kernels.newton_solve], 7.0),
            "engine.integrator": ([integrator.run_segments], 8.0)}


def _cached(disp, sig=None) -> bool:
    """Whether numba's disk cache holds ``disp`` for ``sig`` (any signature when None).
    Reads numba's index file (private API): on any surprise, True (then nothing is
    compiled in parallel, as before)."""
    try:
        cache = disp._cache
        index = cache._cache_file._load_index()       # {} when absent or for an edited source
        if sig is None:
            return bool(index)
        from numba.core.registry import cpu_target
        return cache._index_key(sig, cpu_target.target_context.codegen()) in index
    except Exception:  # noqa: BLE001 - a guess; see the module doc
        return True


def _callees(disp) -> set:
    """The non-inlined compiled functions reachable from ``disp`` (through inlined ones
    too), ``disp`` included: what compiling it may compile and write to the cache."""
    from numba.core.registry import CPUDispatcher
    out, stack, seen = {disp}, [disp], set()
    while stack:
        f = stack.pop()
        if id(f) in seen:
            continue
        seen.add(id(f))
        code = f.py_func.__code__
        names = set(code.co_names)
        for c in code.co_consts:
            if hasattr(c, "co_names"):
                names |= set(c.co_names)
        for n in names:
            v = f.py_func.__globals__.get(n)
            if isinstance(v, CPUDispatcher):
                if v.targetoptions.get("inline", "never") == "never":
                    out.add(v)
                stack.append(v)
    return out


def _cost(roots) -> float:
    """Estimated compile time (CPU s) of family kernels: their bytecode and that of every
    compiled function they reach, each counted once (a function shared by several is
    compiled once), at about 1 s per 2.2 kB on this machine; a rough guess is enough to
    balance two processes."""
    from numba.core.registry import CPUDispatcher
    total, stack, seen = 0, list(roots), set()
    while stack:
        f = stack.pop()
        if id(f) in seen:
            continue
        seen.add(id(f))
        total += len(f.py_func.__code__.co_code)
        for n in f.py_func.__code__.co_names:
            v = f.py_func.__globals__.get(n)
            if isinstance(v, CPUDispatcher):
                stack.append(v)
    return 0.1 * len(roots) + total / 2200.0


def _case_families(case) -> dict:
    """name -> Family of every device model the case's generating units use."""
    from pfscreen.models import registry
    out = {}
    for g in case.generators:
        if not (g.in_service and g.machine is not None):
            continue
        for dev in (g.machine, g.governor, g.stabilizer, g.exciter):
            fam = registry.family(dev.model) if dev is not None else None
            if fam is not None:
                out[fam.name] = fam
    return out


def _plan(case):
    """Two lists of work items (family names, "engine") for the children, or None when
    the cache holds what the case needs or a split would not pay (MIN_SPLIT_S)."""
    from pfscreen.models import registry
    from pfscreen.models.base import KERNEL_SIG
    items = {}          # name -> (resources, kernel or None for the engine)
    by_kernel = {}
    for name, fam in _case_families(case).items():
        if id(fam.kernel) in by_kernel or _cached(fam.kernel, KERNEL_SIG):
            continue
        by_kernel[id(fam.kernel)] = name
        items[name] = (_callees(fam.kernel), fam.kernel)
    parts = _engine_parts()
    for name, (entries, _) in parts.items():
        if not all(_cached(d) for d in entries):
            # (the warm-up case's model is compiled under a lock of its own: _warm_system)
            items[name] = (set().union(*(_callees(d) for d in entries)), None)

    def cost(names):
        return sum(parts[n][1] for n in names if n in parts) + \
            _cost([items[n][1] for n in names if items[n][1] is not None])
    if not items:
        return None
    # compile groups: items sharing a compiled function (union-find on the resources)
    parent = {n: n for n in items}

    def root(n):
        while parent[n] != n:
            n = parent[n]
        return n
    owner = {}
    for n, (res, _) in items.items():
        for d in res:
            if id(d) in owner:
                parent[root(n)] = root(owner[id(d)])
            else:
                owner[id(d)] = n
    groups: dict[str, list] = {}
    for n in items:
        groups.setdefault(root(n), []).append(n)
    if len(groups) < 2:
        return None
    # longest first, each to the lighter child
    bins = [[[], 0.0], [[], 0.0]]
    for g in sorted(groups.values(), key=lambda g: -cost(g)):
        b = min(bins, key=lambda b: b[1])
        b[0].extend(g)
        b[1] += cost(g)
    if min(b[1] for b in bins) < MIN_SPLIT_S:
        return None
    return [b[0] for b in bins]


def _cpus() -> int:
    """CPUs this process may run on (a batch job's allocation, not the node's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def start(case) -> None:
    """Start the children compiling what ``case`` needs and the cache lacks (returns at
    once; :func:`wait` joins them). Does nothing on a warm cache, when turned off, on one
    CPU, or where the cache directory or a lock cannot be used."""
    if os.environ.get(ENV, "1") == "0" or _pending or _cpus() < 2:
        return
    d = os.environ.get("NUMBA_CACHE_DIR") or ""
    if not d or os.environ.get("NUMBA_DISABLE_JIT", "0") != "0":
        return
    try:
        plan = _plan(case)              # warm: a few index files read, no lock taken
    except Exception:  # noqa: BLE001 - only a speed-up
        plan = None
    if plan is None:
        return
    try:
        import fcntl
        os.makedirs(d, exist_ok=True)
        if not os.access(d, os.W_OK):          # children could not save what they compile
            return
        fd = os.open(os.path.join(d, ".pfscreen-compile.lock"), os.O_CREAT | os.O_RDWR | os.O_CLOEXEC, 0o644)
    except (OSError, ImportError):
        return
    try:
        # one parent compiles at a time: another one started on the same cold cache waits
        # here, then finds (most of) the kernels cached
        fcntl.flock(fd, fcntl.LOCK_EX)
        plan = _plan(case)
    except Exception:  # noqa: BLE001 - only a speed-up
        plan = None
    if plan is None:
        os.close(fd)
        return
    import pfscreen
    root = os.path.dirname(os.path.dirname(os.path.abspath(pfscreen.__file__)))
    env = dict(os.environ, **{ENV: "0"})
    env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    procs = []
    try:
        for work in plan:
            procs.append(subprocess.Popen([sys.executable, "-m", "pfscreen.engine.precompile", *work], env=env,
                                          stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, close_fds=True))
    except OSError:
        pass
    _pending.extend([(p, None) for p in procs])
    _pending.append((None, fd))


def cancel() -> None:
    """Stop the children (the case failed before using a kernel: report it now rather
    than after their compilation; numba writes its cache files whole, by rename)."""
    for p, _ in _pending:
        if p is not None and p.poll() is None:
            p.kill()
    wait()


def wait() -> None:
    """Join the children started by :func:`start` (before the parent loads a kernel: it
    must not compile one a child is compiling)."""
    if not _pending:
        return
    deadline = time.monotonic() + _CHILD_TIMEOUT_S
    items = list(_pending)
    _pending.clear()
    for p, fd in items:
        if p is not None:
            try:
                p.wait(max(1.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        if fd is not None:
            os.close(fd)                 # releases the lock


_WARMUP_CASE = """name: engine-warmup
system: {base_mva: 100, frequency_hz: 60}
buses:
  - {id: 1, base_kv: 20}
  - {id: 2, base_kv: 230}
branches:
  - {name: 1-2, from: 1, to: 2, x: 0.2}
generators:
  - {name: G1, bus: 1, type: pv, v_set: 1.0, p_mw: 50, x_source: 0.3, machine: {model: GENCLS, H: 3.5, D: 0}}
  - {name: G2, bus: 2, type: slack, v_set: 1.0, x_source: 0.3, machine: {model: GENCLS, H: 0, D: 0}}
"""


WARMUP_FAMILY = "GENCLS"     # the warm-up case's model


def _warm_system():
    """A System of the warm-up case (the engine's argument types are the same for every
    case), without its equilibrium check (which would compile evaluate, another child's
    part). Built under a lock: two children may both need it, and its model's kernel must
    not be compiled by both at once."""
    import fcntl
    from pfscreen.engine.system import System
    from pfscreen.io.cases import parse_case_text
    fd = os.open(os.path.join(os.environ.get("NUMBA_CACHE_DIR") or ".", ".pfscreen-warmup.lock"),
                 os.O_CREAT | os.O_RDWR | os.O_CLOEXEC, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        case = parse_case_text(_WARMUP_CASE)
        s = System.__new__(System)
        s.case = case
        s._build(case, None, check=False)
        return s
    finally:
        os.close(fd)


def _compile_engine_part(name: str, system) -> None:
    from pfscreen.engine.kernels import engine_signatures
    from pfscreen.engine.simulation import run_segments_signature
    entries = _engine_parts()[name][0]
    s = system
    for disp, sig in engine_signatures(s.z0, s.FAM, s.UN, s.NET, s.MON, s.LU, s.EL):
        if disp in entries:
            disp.compile(sig.args)        # as engine_table does (the cache's key)
    if name == "engine.integrator":
        entries[0].compile(run_segments_signature(s))


def _child(work: list[str]) -> None:
    import warnings
    from numba.core.errors import NumbaExperimentalFeatureWarning
    warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)
    from pfscreen.engine.system import _kernel
    from pfscreen.models import registry
    log = os.environ.get("PFSCREEN_PRECOMPILE_LOG")      # scripts/bench_kernels.py: CPU s per item
    warm = None
    for name in work:
        t0 = time.process_time()
        if name.startswith("engine."):
            warm = warm or _warm_system()
            _compile_engine_part(name, warm)
        elif name == WARMUP_FAMILY:
            warm = warm or _warm_system()
        else:
            _kernel(registry.family(name))
        if log:
            with open(log, "a") as f:
                f.write(f"{os.getpid()} {name} {time.process_time() - t0:.2f} {time.process_time():.2f}\n")


if __name__ == "__main__":
    _child(sys.argv[1:])
