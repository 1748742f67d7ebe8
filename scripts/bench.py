#!/usr/bin/env python
"""Benchmarks of pfscreen on this machine: medians over repeats, printed or as JSON.

    python scripts/bench.py          # table
    python scripts/bench.py --json   # one JSON object

simulate_ms: one fault simulation on ieee11 (bus-4 fault of 0.10 s at t = 1 s, run to
5 s after clearing, step 0.01 s), median wall time; steps and us_per_step of that run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time


def bench_simulate(repeats: int) -> dict:
    from pfscreen import Fault, Simulator, load_case
    sim = Simulator(load_case("ieee11"))
    sim.run(Fault(4, 0.10), keep=False)          # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = sim.run(Fault(4, 0.10), keep=False)
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    steps = res.stats["steps"]
    return {"simulate_ms": med * 1e3, "simulate_ms_min": min(times) * 1e3, "steps": steps,
            "us_per_step": med / steps * 1e6, "newton_iterations": res.stats["newton_iterations"],
            "jacobians": res.stats["jacobians"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeats", type=int, default=21)
    a = ap.parse_args()
    out = {}
    out.update(bench_simulate(a.repeats))
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:>28}: {v:.4g}" if isinstance(v, float) else f"{k:>28}: {v}")


if __name__ == "__main__":
    main()
