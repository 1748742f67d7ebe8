"""Compiled loops for the engine profile of ``scripts/bench.py``: each engine piece called
n times from compiled code, so that its cost is measured without the Python call
overhead (what it costs inside ``integrator.advance``).

Compile-time measurements (each in a fresh numba cache directory, CPU and wall seconds;
the machine is shared, so CPU time is the figure to compare, repeated):

    python scripts/bench_kernels.py compile [MODEL ...]     # each family's kernel, in turn
    python scripts/bench_kernels.py cold -- simulate ieee11 --fault 4:0.1
                                        # a first use of the pfscreen command, children included

``compile`` compiles the families in one process, in registry order (a helper shared by
several families is paid by the first); ``PFSCREEN_PARALLEL_COMPILE=0`` is set so that
nothing is compiled by child processes. ``cold`` reports, from the children's log
(``PFSCREEN_PRECOMPILE_LOG``), what each compile child did.
"""

from __future__ import annotations

import os
import sys
import time

if __name__ == "__main__":      # measure this tree's pfscreen, not an installed one
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np
from numba import njit

from pfscreen.engine.kernels import build_and_factor, evaluate, newton_solve
from pfscreen.models.base import F, JAC, Y
from pfscreen.network.sparse import solve as network_solve


@njit(cache=True)
def loop_evaluate(n, z, Fz, flags, FAM, UN, NET, MON, zc):
    for _ in range(n):
        evaluate(z, Fz, flags, FAM, UN, NET, MON, zc)


@njit(cache=True)
def loop_build(n, cc, z, UN, NET, LU, EL):
    ok = True
    for _ in range(n):
        ok = build_and_factor(cc, z, UN, NET, LU, EL)
    return ok


@njit(cache=True)
def loop_solve(n, R, R0, UN, LU, EL, nx):
    for _ in range(n):
        R[:] = R0
        newton_solve(R, UN, LU, EL, nx)


@njit(cache=True)
def loop_network_solve(n, ry, ry0, lu, dinv, order, nb_ptr, nb_bus, nb_low, nb_up):
    for _ in range(n):
        ry[:, :] = ry0
        network_solve(lu, dinv, order, nb_ptr, nb_bus, nb_low, nb_up, ry)


def _per_call_us(fn, n, repeats=5) -> float:
    """Smallest process CPU time per call over the repeats (µs): on a shared machine the
    wall time also counts the waits for a CPU."""
    fn(1)
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fn(n)
        best = min(best, (time.process_time() - t0) / n)
    return best * 1e6


def engine_profile(system, stats: dict, run_s: float, n: int = 50) -> dict:
    """Per-call costs of the engine pieces at the system's initial point and the time of
    a run split by them, with the run's counts: every step evaluates at its start (modes,
    history) and every Newton iteration once (the residual after its update, or the
    first one of the step); every Jacobian is an evaluate with JAC plus a build_and_factor;
    every iteration one newton_solve. The rest is the integrator's own work (predictor,
    recording, step logic) and Python (``integrate``, ``apply_topology``). ``run_s``: the
    run's process CPU time (all times here are CPU times)."""
    s = system
    z = s.z0.copy()
    Fz = np.empty(s.N)
    zc = np.empty(s.zc_n)
    t_eval = _per_call_us(lambda k: loop_evaluate(k, z, Fz, 0, s.FAM, s.UN, s.NET, s.MON, zc), n)
    t_jac = _per_call_us(lambda k: loop_evaluate(k, z, Fz, JAC, s.FAM, s.UN, s.NET, s.MON, zc), n)
    t_build = _per_call_us(lambda k: loop_build(k, 0.005, z, s.UN, s.NET, s.LU, s.EL), max(1, n // 5))
    R0 = np.random.default_rng(0).standard_normal(s.N)
    R = R0.copy()
    t_solve = _per_call_us(lambda k: loop_solve(k, R, R0, s.UN, s.LU, s.EL, s.nx), n)
    # the split of evaluate: base signals and network alone, then the family calls added
    # one by one in their order (machines' outputs, PE/QE, controllers, machines' f)
    kern, meta, fb, jb, ib, calls, zc_off = s.FAM
    split = []
    prev = None
    for c in range(calls.shape[0] + 1):
        fam = (kern, meta, fb, jb, ib, np.ascontiguousarray(calls[:c]), zc_off)
        t = _per_call_us(lambda k: loop_evaluate(k, z, Fz, 0, fam, s.UN, s.NET, s.MON, zc), n)
        name = "base+network" if c == 0 else ("PE/QE" if calls[c - 1, 0] < 0 else
                                               f"{s.instances[calls[c - 1, 0]].family.name}"
                                               f"({'Y' if calls[c - 1, 1] & Y else ''}{'F' if calls[c - 1, 1] & F else ''})")
        split.append({"part": name, "us": t - (prev if prev is not None else 0.0)})
        prev = t
    ry0 = R0[s.nx:].reshape(s.nb, 2).copy()
    ry = ry0.copy()
    L = s.LU
    t_net = _per_call_us(lambda k: loop_network_solve(k, ry, ry0, L[0], L[1], L[2], L[4], L[5], L[6], L[7]), n)
    t0 = time.process_time()
    for _ in range(3):
        s.apply_topology()
    t_topo = (time.process_time() - t0) / 3 * 1e6
    t0 = time.process_time()
    s.reset()
    t_reset = (time.process_time() - t0) * 1e6
    steps, its, jacs = stats["steps"], stats["newton_iterations"], stats["jacobians"]
    parts = {"evaluate": (steps + its) * t_eval, "jacobian_evaluate": jacs * t_jac,
             "build_and_factor": jacs * t_build, "newton_solve": its * t_solve}
    total = run_s * 1e6
    rest = total - sum(parts.values())
    return {"per_call_us": {"evaluate": t_eval, "evaluate_jac": t_jac, "build_and_factor": t_build,
                            "newton_solve": t_solve, "network_solve_in_it": t_net, "apply_topology": t_topo,
                            "reset": t_reset},
            "evaluate_split_us": split,
            "run_ms": {k: v / 1e3 for k, v in {**parts, "rest": rest}.items()},
            "run_share": {k: v / total for k, v in {**parts, "rest": rest}.items()}}


def family_profile(system, n: int = 50) -> list[dict]:
    """Each family's kernel alone on its devices (Y and F calls, then with JAC), µs per
    call and ns per device, at the initial states with the initial signals as inputs."""
    from pfscreen.models.base import SIG
    out = []
    for inst in system.instances:
        fam = inst.family
        nd = len(inst.units)
        ns, nu, ny = len(fam.states), len(fam.inputs), len(fam.outputs)
        x = np.ascontiguousarray(inst.x0, float)
        u = np.ascontiguousarray(np.array([system.sig_init[SIG[k], inst.units] for k in fam.inputs]).reshape(nu, nd))
        f = np.zeros((ns, nd))
        y = np.zeros((ny, nd))
        zz = np.zeros((fam.n_zc, nd))
        mode = np.ascontiguousarray(inst.mode, float).copy()
        J = [np.zeros((nd, a, b)) for a, b in ((ns, ns), (ns, nu), (ny, ns), (ny, nu))]
        p = np.ascontiguousarray(inst.p)
        kern = system.FAM[0]
        i = system.instances.index(inst)
        t = _per_call_us(lambda m: _kernel_loop(m, kern, i, Y | F, p, x, u, f, y, zz, mode, *J), n)
        tj = _per_call_us(lambda m: _kernel_loop(m, kern, i, Y | F | JAC, p, x, u, f, y, zz, mode, *J), n)
        out.append({"family": fam.name, "devices": nd, "us": t, "us_jac": tj, "ns_per_device": t / nd * 1e3})
    return out


@njit(cache=True)
def _kernel_loop(m, kern, i, flags, p, x, u, f, y, zz, mode, a, b, c, d):
    k = kern[i]
    for _ in range(m):
        k(flags, p, x, u, f, y, zz, mode, a, b, c, d)


# ---------------------------------------------------------------------------------
# compile time (fresh numba cache directories)

_COMPILE_CHILD = """
import json, sys, time, warnings
from numba import njit
@njit
def _first(x):
    return x + 1
_first(1)                     # numba's own start-up, not charged to the first family
from numba.core.errors import NumbaExperimentalFeatureWarning
warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)
from pfscreen.engine.system import _kernel
from pfscreen.models import registry
out = {}
for name in sys.argv[1:] or registry.names():
    c0, w0 = time.process_time(), time.perf_counter()
    _kernel(registry.family(name))
    out[name] = [time.process_time() - c0, time.perf_counter() - w0]
print(json.dumps(out))
"""


def _fresh_env(tmp):
    import os
    import pfscreen
    root = os.path.dirname(os.path.dirname(os.path.abspath(pfscreen.__file__)))
    return dict(os.environ, NUMBA_CACHE_DIR=tmp, PYTHONPATH=os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]))


def compile_times(names=()) -> dict:
    """name -> (CPU s, wall s) of compiling each family kernel in a fresh cache."""
    import json
    import subprocess
    import sys
    import tempfile
    with tempfile.TemporaryDirectory(prefix="pfscreen-numba-") as tmp:
        env = dict(_fresh_env(tmp), PFSCREEN_PARALLEL_COMPILE="0")
        r = subprocess.run([sys.executable, "-c", _COMPILE_CHILD, *names], env=env, capture_output=True, text=True,
                           check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def cold_first_use(args) -> dict:
    """Wall and CPU seconds (the command and its children) of ``pfscreen ARGS`` in a fresh
    cache; ``children``: the compile children's log (pid, item, CPU s)."""
    import os
    import resource
    import subprocess
    import sys
    import tempfile
    with tempfile.TemporaryDirectory(prefix="pfscreen-numba-") as tmp:
        log = os.path.join(tmp, "children.log")
        env = dict(_fresh_env(tmp), PFSCREEN_PRECOMPILE_LOG=log)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        w0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-c", "from _pfscreen_cli import main; main()", *args], env=env,
                           capture_output=True, text=True)
        wall = time.perf_counter() - w0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        children = open(log).read().split("\n") if os.path.exists(log) else []
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return {"rc": r.returncode, "wall_s": wall, "cpu_s": cpu,
            "children": [c.split()[:3] for c in children if c.strip()]}


def main() -> int:
    import argparse
    import json
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    c = sub.add_parser("compile", help="each family kernel's compile time")
    c.add_argument("models", nargs="*")
    c.add_argument("--json", action="store_true")
    k = sub.add_parser("cold", help="a first use of the pfscreen command")
    k.add_argument("args", nargs=argparse.REMAINDER)
    a = ap.parse_args()
    if a.what == "compile":
        out = compile_times(a.models)
        if a.json:
            print(json.dumps(out))
        else:
            for name, (cpu, wall) in out.items():
                print(f"{name:10s} {cpu:6.2f} s CPU {wall:6.2f} s wall")
            print(f"{'total':10s} {sum(v[0] for v in out.values()):6.2f} s CPU")
        return 0
    args = a.args[1:] if a.args[:1] == ["--"] else a.args
    out = cold_first_use(args)
    print(json.dumps(out))
    return out["rc"]


if __name__ == "__main__":
    raise SystemExit(main())
