"""Large-grid sections of ``scripts/bench.py`` (also runnable alone:
``python scripts/bench_grids.py [--quick] [--json] [--only grid,zip,scaling,activsg,ieee11]``).

Every case is measured in a fresh process (so that its set-up includes what a real run
pays and its peak memory is its own):

- ``ieee11_7s``: ieee11, bus-4 fault of 0.10 s at t = 1 s, run to t = 7 s, h = 0.01:
  ms per run (median, min) and µs per step; set-up = load_case + System.
- ``grid``: the synthetic grid of ``scripts/make_grid.py`` (2240 buses, 400 classical
  machines, constant-impedance loads), a bolted fault at its largest load bus at t = 1 s
  cleared at 1.1 s, run to 7 s at h = 0.01. ``zip``: the same grid with every load half
  constant current, half constant power. ``scaling``: the grid at 560, 1120, 2240 and
  4480 buses (100 .. 800 machines); ``machines``: 2240 buses with 200 and 600 machines.
- ``activsg``: ACTIVSg2000 with TAMU's dynamics (``unsupported="drop"``: the renewables
  without a model are netted), the GridPACK bus fault at 8001 (t = 1 s, 0.1 s, bolted),
  run to 10 s at h = 0.01. Controllers whose dispatch lies outside their limits at
  t = 0 are dropped (listed in the output) until the engine's initialization policy
  handles them.

Per case: ``setup_s`` (reading the case, power flow, initialization: YAML for the
synthetic grids, ``setup_mem_s`` from the case built in memory; both after the compiled
kernels were loaded from numba's cache, ``kernel_load_s``, paid once per process),
``ms`` per run (median and min over the repeats), ``us_per_step`` (median, min) and
``cpu_us_per_step_min`` (process CPU time: on a shared machine the wall time also counts
waits for a CPU), the run's counts, the peak resident memory of the process
(``peak_rss_mb``; ``base_rss_mb`` after importing the engine and numba, before the case),
``other_load_cpus`` (other work on the machine meanwhile), and the engine profile of
``bench_kernels.engine_profile`` (CPU times: the run's smallest, each piece's per call;
per family kernel costs for ``activsg``).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SIZES = ((560, 100), (1120, 200), (2240, 400), (4480, 800))
GRID = (2240, 400)
ACTIVSG = ("activsg2000/ACTIVSg2000.RAW", "activsg2000/ACTIVSg2000_dynamics.dyr")


def _rss_mb() -> float:
    """Peak resident memory of this process, MB: the address space's high-water mark
    (VmHWM). Not ru_maxrss: Linux carries that across fork and exec, so a child started
    by a large parent (bench.py after its ACTIVSg2000 sections) reports the parent's."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def shared_dir() -> Path | None:
    """$PFSCREEN_SHARED, else <repo>/../shared, else /work/shared: the first holding
    cases/psse (None if none does). bench.py uses it too."""
    env = os.environ.get("PFSCREEN_SHARED")
    for c in ([Path(env)] if env else []) + [HERE.parent.parent / "shared", Path("/work/shared")]:
        if (c / "cases" / "psse").is_dir():
            return c
    return None


def grid_file(buses: int, machines: int, loads: str, seed: int = 1) -> Path:
    """The synthetic grid as a YAML file (generated once, cached by the generator's hash)."""
    sys.path.insert(0, str(HERE))
    import make_grid
    h = hashlib.sha1((HERE / "make_grid.py").read_bytes()).hexdigest()[:10]
    d = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "pfscreen-bench"
    d.mkdir(parents=True, exist_ok=True)
    p = d / f"grid{buses}_{machines}_{loads}_s{seed}_{h}.yaml"
    if not p.exists():
        doc = make_grid.generate(buses, machines, seed, loads)
        tmp = p.with_suffix(".tmp")
        tmp.write_text(make_grid.to_yaml(doc))
        tmp.replace(p)
        (p.with_suffix(".json")).write_text(json.dumps(doc))
    return p


def _timed_runs(system, events, t_end, repeats):
    from pfscreen.engine.simulation import integrate
    tr = integrate(system, events, t_end)                # warm-up
    times, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        tr = integrate(system, events, t_end)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    if tr.status != "ok":
        raise RuntimeError(f"benchmark run not stable: {tr.status} {tr.message}")
    steps = tr.stats["steps"]
    # process CPU time as well: on a shared machine the wall time also counts waits for a CPU
    return tr, {"ms": statistics.median(times) * 1e3, "ms_min": min(times) * 1e3,
                "us_per_step": statistics.median(times) / steps * 1e6, "us_per_step_min": min(times) / steps * 1e6,
                "cpu_us_per_step_min": min(cpu) / steps * 1e6, **tr.stats}, min(cpu)


def _largest_load_bus(case) -> str:
    ld = max(case.loads, key=lambda x: abs(complex(x.p + x.ip + x.yp, x.q + x.iq + x.yq)))
    return next(b.key for b in case.buses if b.id == ld.bus)


# ---------------------------------------------------------------------------------
# children (one case per process)

def _imports():
    """The engine's modules (and numba) imported: the resident memory before any case."""
    import pfscreen.engine.simulation  # noqa: F401
    import pfscreen.engine.system  # noqa: F401
    import pfscreen.io.psse  # noqa: F401
    sys.path.insert(0, str(HERE))
    import bench_kernels  # noqa: F401
    import make_grid  # noqa: F401
    return _rss_mb()


def _load_kernels() -> float:
    """Seconds to load the compiled engine and classical-machine kernels from numba's
    cache (what a fresh process pays once, before its first case): a smib run."""
    from pfscreen import load_case
    from pfscreen.engine.simulation import integrate
    from pfscreen.engine.system import System
    t0 = time.perf_counter()
    integrate(System(load_case("smib")), [], 0.02)
    return time.perf_counter() - t0


def child_grid(buses, machines, loads, repeats, profile) -> dict:
    base = _imports()
    from pfscreen import load_case
    from pfscreen.engine.events import Event
    from pfscreen.engine.system import System
    import make_grid
    path = grid_file(buses, machines, loads)
    kernels = _load_kernels()
    t0 = time.perf_counter()
    case = load_case(path)
    t1 = time.perf_counter()
    system = System(case)
    t2 = time.perf_counter()
    bus = _largest_load_bus(case)
    evs = [Event(1.0, "fault", bus, x=1e-4), Event(1.1, "clear_fault", bus)]
    tr, runs, best = _timed_runs(system, evs, 7.0, repeats)
    out = {"buses": len(case.buses), "machines": system.ng, "branches": len(case.branches), "loads": loads,
           "fault_bus": bus, "kernel_load_s": kernels, "yaml_load_s": t1 - t0, "system_s": t2 - t1,
           "setup_s": t2 - t0,
           "yaml_kb": path.stat().st_size / 1024, "lu_blocks": system.sym.nslot,
           "lu_update_triples": len(system.sym.tr), **runs}
    if profile:
        import bench_kernels
        out["profile"] = bench_kernels.engine_profile(system, tr.stats, best)
    # the peak so far is the case's: one System and its runs (the builds below add theirs)
    out["base_rss_mb"], out["peak_rss_mb"] = base, _rss_mb()
    del system, tr
    t3 = time.perf_counter()
    doc = json.loads(path.with_suffix(".json").read_text())
    case2 = make_grid.to_case(doc)
    System(case2)
    out["setup_mem_s"] = time.perf_counter() - t3
    t4 = time.perf_counter()
    System(case)
    out["system_warm_s"] = time.perf_counter() - t4
    return out


def child_ieee11(repeats) -> dict:
    base = _imports()
    from pfscreen import load_case
    from pfscreen.engine.events import Event
    from pfscreen.engine.system import System
    t0 = time.perf_counter()
    case = load_case("ieee11")
    system = System(case)
    t1 = time.perf_counter()
    evs = [Event(1.0, "fault", "4", x=case.fault_x), Event(1.1, "clear_fault", "4")]
    tr, runs, best = _timed_runs(system, evs, 7.0, repeats)
    import bench_kernels
    return {"setup_s": t1 - t0, **runs, "profile": bench_kernels.engine_profile(system, tr.stats, best),
            "base_rss_mb": base, "peak_rss_mb": _rss_mb()}


def activsg_system(case):
    """A System of ACTIVSg2000, dropping the controllers that cannot start within their
    limits (the engine raises at the first family with such devices: each round drops
    every problem device of the families that raised)."""
    from pfscreen.engine.system import System
    from pfscreen.errors import InputError
    from pfscreen.models import registry
    from pfscreen.models.base import InitError
    caught: dict = {}
    originals = {}

    def wrap(fam):
        orig = fam.initialize

        def init(p, sig):
            try:
                return orig(p, sig)
            except InitError as exc:
                caught[fam.name] = (fam, exc.problems)
                raise
        originals[fam.name] = (fam, orig)
        object.__setattr__(fam, "initialize", init)

    for name in registry.names():
        wrap(registry.family(name))
    dropped = []
    try:
        for _ in range(50):
            caught.clear()
            try:
                return System(case), case, dropped
            except InputError:
                if not caught:
                    raise
                gens = list(case.generators)
                for fam, problems in caught.values():
                    members = [gi for gi, g in enumerate(gens) if g.in_service and g.machine is not None
                               and getattr(g, fam.role) is not None
                               and registry.family(getattr(g, fam.role).model) is fam]
                    for pr in problems:
                        gi = members[pr[0]]
                        dropped.append({"generator": gens[gi].name, "model": fam.name, "why": pr[1]})
                        gens[gi] = dataclasses.replace(gens[gi], **{fam.role: None})
                case = dataclasses.replace(case, generators=tuple(gens))
        raise RuntimeError("could not drop enough controllers")
    finally:
        for fam, orig in originals.values():
            object.__setattr__(fam, "initialize", orig)


def child_activsg(repeats, profile) -> dict:
    base = _imports()
    from pfscreen.engine.events import Event
    from pfscreen.io.psse import read_psse
    sh = shared_dir()
    if sh is None:
        raise RuntimeError("shared/cases/psse not found (set PFSCREEN_SHARED)")
    raw, dyr = (sh / "cases" / "psse" / p for p in ACTIVSG)
    t0 = time.perf_counter()
    case, _ = read_psse(raw, dyr, unsupported="drop")
    t1 = time.perf_counter()
    system, case, dropped = activsg_system(case)
    t2 = time.perf_counter()
    evs = [Event(1.0, "fault", "8001", x=1e-4), Event(1.1, "clear_fault", "8001")]
    tr, runs, best = _timed_runs(system, evs, 10.0, repeats)
    t3 = time.perf_counter()
    from pfscreen.engine.system import System
    System(case)
    warm = time.perf_counter() - t3
    case0, _ = read_psse(raw, dyr, unsupported="drop")
    t4 = time.perf_counter()
    activsg_system(case0)                       # the rounds of dropping again, kernels loaded
    warm_rounds = time.perf_counter() - t4
    out = {"buses": len(case.buses), "units": system.ng, "states": system.nx, "read_s": t1 - t0,
           "system_s": t2 - t1, "setup_s": t2 - t0, "system_warm_s": warm, "system_rounds_warm_s": warm_rounds,
           "netted": len(case.dropped),
           "controllers_dropped_at_init": len(dropped), "dropped": dropped, **runs,
           "lu_blocks": system.sym.nslot, "lu_update_triples": len(system.sym.tr)}
    if profile:
        import bench_kernels
        out["profile"] = bench_kernels.engine_profile(system, tr.stats, best)
        out["families"] = bench_kernels.family_profile(system)
    out["base_rss_mb"], out["peak_rss_mb"] = base, _rss_mb()
    return out


# ---------------------------------------------------------------------------------
# parent

def _proc_busy():
    """CPU seconds not idle, all CPUs (None off Linux)."""
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    return (sum(v[:8]) - v[3] - v[4]) / os.sysconf("SC_CLK_TCK")


def _spawn(args: list[str], timeout: float = 1800) -> dict:
    """One case in a fresh process; adds ``other_load_cpus``: the CPUs' worth of other
    work on the machine while it ran (everything but the child)."""
    import resource
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", json.dumps(args)]
    b0, c0, t0 = _proc_busy(), resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    b1, c1, dt = _proc_busy(), resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"child {args} failed:\n{r.stderr[-3000:]}")
    out = json.loads(r.stdout.strip().splitlines()[-1])
    if b0 is not None and b1 is not None:
        child = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
        out["other_load_cpus"] = round(max(0.0, (b1 - b0 - child) / dt), 2)
    return out


def run(only: set[str], quick: bool) -> dict:
    rep = 3 if quick else 9
    out: dict = {}
    if "ieee11" in only:
        out["ieee11_7s"] = _spawn(["ieee11", 11 if quick else 31])
    if "grid" in only:
        out["grid"] = _spawn(["grid", *GRID, "z", rep, True])
    if "zip" in only:
        out["grid_zip"] = _spawn(["grid", *GRID, "zip", rep, True])
    if "scaling" in only:
        out["scaling"] = [_spawn(["grid", b, m, "z", max(3, rep // 2), True]) for b, m in SIZES]
        s = out["scaling"]
        out["scaling_ratios"] = [{"buses": f"{a['buses']}->{b['buses']}",
                                  "us_per_step": b["us_per_step_min"] / a["us_per_step_min"],
                                  "buses_ratio": b["buses"] / a["buses"],
                                  "peak_rss": (b["peak_rss_mb"] - b["base_rss_mb"]) / max(1e-9, a["peak_rss_mb"]
                                                                                        - a["base_rss_mb"])}
                                 for a, b in zip(s[:-1], s[1:])]
    if "machines" in only:
        out["machines"] = [_spawn(["grid", GRID[0], m, "z", max(3, rep // 2), True]) for m in (200, 600)]
    if "activsg" in only:
        out["activsg2000"] = _spawn(["activsg", rep, True])
    return out


def _child(args):
    kind = args[0]
    if kind == "grid":
        return child_grid(int(args[1]), int(args[2]), args[3], int(args[4]), bool(args[5]))
    if kind == "ieee11":
        return child_ieee11(int(args[1]))
    if kind == "activsg":
        return child_activsg(int(args[1]), bool(args[2]))
    raise ValueError(kind)


def summary_lines(out: dict) -> list[str]:
    lines = []

    def prof(p):
        if not p:
            return ""
        sh = p["run_share"]
        pc = p["per_call_us"]
        return (f"  [eval {sh['evaluate']:.0%} ({pc['evaluate']:.0f} us/call), solve {sh['newton_solve']:.0%} "
                f"({pc['newton_solve']:.0f}), jac+factor {sh['jacobian_evaluate'] + sh['build_and_factor']:.0%} "
                f"({pc['evaluate_jac']:.0f}+{pc['build_and_factor']:.0f}), rest {sh['rest']:.0%}]")
    if "ieee11_7s" in out:
        r = out["ieee11_7s"]
        lines.append(f"ieee11 7-s fault: {r['ms']:.2f} ms median, {r['ms_min']:.2f} min, cpu "
                     f"{r['cpu_us_per_step_min'] * r['steps'] / 1e3:.2f} min; {r['us_per_step']:.1f} us/step "
                     f"({r['steps']} steps); set-up {r['setup_s']:.2f} s" + prof(r.get("profile")))
    for key in ("grid", "grid_zip"):
        if key in out:
            r = out[key]
            lines.append(f"{key}: {r['buses']} buses, {r['machines']} machines ({r['loads']}): {r['us_per_step']:.0f} us/step "
                         f"median, {r['us_per_step_min']:.0f} min, cpu {r['cpu_us_per_step_min']:.0f}; run {r['ms']:.0f} ms; set-up {r['setup_s']:.2f} s "
                         f"(YAML {r['yaml_load_s']:.2f} s + System {r['system_s']:.2f} s; in memory {r['setup_mem_s']:.2f} s"
                         f"; warm System {r['system_warm_s']:.2f} s; kernels {r['kernel_load_s']:.2f} s once); peak RSS {r['peak_rss_mb']:.0f} MB "
                         f"(base {r['base_rss_mb']:.0f})" + prof(r.get("profile")))
    for r in out.get("scaling", []):
        lines.append(f"  scaling {r['buses']:>5} buses {r['machines']:>4} machines: {r['us_per_step_min']:.0f} us/step min "
                     f"({r['us_per_step']:.0f} median, cpu {r['cpu_us_per_step_min']:.0f}), set-up {r['setup_s']:.2f} s, peak RSS {r['peak_rss_mb']:.0f} MB"
                     + prof(r.get("profile")))
    for r in out.get("machines", []):
        lines.append(f"  machines {r['buses']:>5} buses {r['machines']:>4} machines: {r['us_per_step_min']:.0f} us/step min "
                     f"({r['us_per_step']:.0f} median, cpu {r['cpu_us_per_step_min']:.0f})" + prof(r.get("profile")))
    for q in out.get("scaling_ratios", []):
        lines.append(f"  {q['buses']}: x{q['buses_ratio']:.1f} buses -> x{q['us_per_step']:.2f} per step, "
                     f"x{q['peak_rss']:.2f} memory above base")
    if "activsg2000" in out:
        r = out["activsg2000"]
        lines.append(f"activsg2000 10-s fault: {r['ms'] / 1e3:.2f} s median, {r['ms_min'] / 1e3:.2f} min; "
                     f"{r['us_per_step']:.0f} us/step (cpu {r['cpu_us_per_step_min']:.0f} min); set-up {r['setup_s']:.2f} s (read "
                     f"{r['read_s']:.2f}, System {r['system_s']:.2f} with kernel loading, warm {r['system_warm_s']:.2f}, "
                     f"warm with the drop rounds {r['system_rounds_warm_s']:.2f}); {r['controllers_dropped_at_init']} controllers "
                     f"dropped at init; peak RSS {r['peak_rss_mb']:.0f} MB" + prof(r.get("profile")))
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", default="ieee11,grid,zip,scaling,machines,activsg")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child is not None:
        print(json.dumps(_child(json.loads(a.child))))
        return 0
    out = run(set(a.only.split(",")), a.quick)
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        print("\n".join(summary_lines(out)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
