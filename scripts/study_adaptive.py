#!/usr/bin/env python
"""The adaptive control on a real grid: the N-1 line list at a stressed load, λ = 0 against
optimized gains (docs/gradients.md).

    python scripts/study_adaptive.py [--case wecc240|activsg2000] [--kv-min 231] [--sample N]
        [--gains-for SPEC ...] [--kinks locate|step] [--jobs 2] [--step 0.01] [-o study.json]

1. The case from the shared folder (wecc240: synchronous units modelled, the renewables
   netted by the reader; ACTIVSg2000 with its TAMU dynamics), the default feedback on
   every unit with a governor (case/feedback.py; wecc240: 463 gains), or on those
   ``--gains-for`` selects, λ = 0; controller limits a grown load violates at t = 0
   widened (init_limits = extend).
2. The N-1 line list (``pfscreen contingencies --kind lines``): a bolted fault at each end
   of every in-service line at or above --kv-min, the near end opened after 5 cycles, the
   far end after 5 cycles; ``--sample N``: N of them spread evenly over the list (the
   full ACTIVSg2000 list is too long for one machine, docs/gradients.md).
3. Thresholds: P̄_i = --factor × P_i at the base load with λ = 0 (capped at M̄); a
   contingency unstable at the base load is left out (no gains can be asked to keep a
   margin the base case does not have).
4. The load grown by --step with λ = 0 until a margin is violated: the last scale where
   every margin holds is the λ = 0 loadability, the first violated one the stressed load.
5. optimize there (exact gradients, L-BFGS beyond 200 gains, continuation, cutting
   planes); then the load grown further with the gains in force, re-optimized from them
   at each violated scale (what sweep-load does) until a re-optimization cannot reach
   P_sys = 0 or the case has no operating point: the adaptive loadability.

Prints and (-o) writes the figures: contingencies, P_sys with λ = 0 and optimized, the
loadabilities, simulations and wall times.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace

import numpy as np


CASES = {"wecc240": ("wecc240/240busWECC_2018_PSS_fixedshunt.raw", "wecc240/240busWECC_2018_PSS_mod.dyr"),
         "activsg2000": ("activsg2000/ACTIVSg2000.RAW", "activsg2000/ACTIVSg2000_dynamics.dyr")}


def shared_psse():
    from pathlib import Path
    repo = Path(__file__).resolve().parent.parent
    for cand in (os.environ.get("PFSCREEN_SHARED"), repo.parent / "shared"):
        if cand and (Path(cand) / "cases" / "psse").is_dir():
            return Path(cand) / "cases" / "psse"
    raise SystemExit("shared/cases/psse not found (set PFSCREEN_SHARED)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", choices=sorted(CASES), default="wecc240")
    ap.add_argument("--gains-for", action="append", default=[], metavar="SPEC",
                    help="feedback only on these units (area=A,B; kv>=KV; gen=NAME,...; as optimize --gains-for)")
    ap.add_argument("--kinks", choices=("locate", "step"), default="locate", help="as screen --kinks")
    ap.add_argument("--kv-min", type=float, default=231.0, help="lines at or above this kV (231: 287-500 kV)")
    ap.add_argument("--factor", type=float, default=1.2, help="P̄ = factor × P at the base load (1.2)")
    ap.add_argument("--step", type=float, default=0.01, help="load-scale step (0.01: wecc240 has no valid "
                                                               "operating point much beyond 1.05)")
    ap.add_argument("--max-scale", type=float, default=1.5)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--max-simulations", type=int, default=20000)
    ap.add_argument("--sample", type=int, default=None, help="N contingencies spread evenly over the list")
    ap.add_argument("--m-bar", default="case", metavar="CAP",
                    help="penalty cap M̄: 'case' (the case's, 0.1 by default), a number, or 'per-bus': "
                         "0.1 × buses / 11 (the metric sums over buses and units, so the paper's cap on its "
                         "11-bus grid, scaled to the grid)")
    ap.add_argument("-o", "--output", help="JSON file of the figures")
    a = ap.parse_args()

    from pfscreen.case.feedback import GainSelection, default_feedback
    from pfscreen.engine.integrator import Options
    from pfscreen.io.contingencies import parse_contingencies
    from pfscreen.io.psse import read_psse
    from pfscreen.io.yamlio import read_yaml
    from pfscreen.run.executor import open_executor
    from pfscreen.studies.criteria import Criteria
    from pfscreen.studies.nminus1 import generate, to_yaml
    from pfscreen.studies.optimization import OptimizeOptions, optimize
    from pfscreen.studies.screening import screen

    t_all = time.perf_counter()
    sh = shared_psse()
    raw, dyr = CASES[a.case]
    base = read_psse(sh / raw, sh / dyr, unsupported="drop")[0]
    # a grown load may ask a unit for more than a controller limit allows at t = 0: widened
    # to 105 % of what the point needs and reported (engine/system.py, --init-limits extend)
    sel = GainSelection.parse(a.gains_for) if a.gains_for else None
    case = default_feedback(base, sel).with_init_limits("extend")
    if a.m_bar != "case":
        cap = 0.1 * len(case.buses) / 11 if a.m_bar == "per-bus" else float(a.m_bar)
        case = replace(case, metric=replace(case.metric, m_bar=cap))
    opts = Options(locate_kinks=a.kinks == "locate")
    n_gains = len(case.gain_names())
    n1 = generate(case, "lines", kv_min=a.kv_min)
    cs = parse_contingencies(read_yaml("n1.yaml", to_yaml(n1, Criteria())))
    n_listed = len(cs)
    if a.sample and a.sample < n_listed:
        pick = np.unique(np.linspace(0, n_listed - 1, a.sample).round().astype(int))
        cs = replace(cs, items=tuple(cs.items[i] for i in pick))
    out: dict = {"case": a.case, "m_bar": case.metric.m_bar, "gains": n_gains, "gains_for": a.gains_for, "kinks": a.kinks, "kv_min": a.kv_min,
                 "contingencies_listed": n_listed, "contingencies_sampled": len(cs), "factor": a.factor}
    sims = 0

    def log(msg):
        print(f"[{time.perf_counter() - t_all:7.1f} s] {msg}", flush=True)

    log(f"{a.case}: {len(case.generators)} units, {n_gains} gains; {len(cs)} of {n_listed} N-1 line "
        f"contingencies >= {a.kv_min:g} kV; M̄ = {case.metric.m_bar:.4g}")
    m_bar = case.metric.m_bar
    # thresholds from the base load with λ = 0 (an unset threshold screens against M̄)
    cs0 = replace(cs, items=tuple(replace(c, threshold=m_bar) for c in cs))
    t0 = time.perf_counter()
    r0 = screen(case, cs0, jobs=a.jobs, options=opts)
    sims += r0.simulations
    keep, thr = [], []
    for c, r in zip(cs0.items, r0.contingencies):
        if r.status in ("within_margin", "margin_violated") and r.penalty < m_bar:
            keep.append(replace(c, threshold=min(m_bar, a.factor * max(r.penalty, 1e-9))))
    cs = replace(cs0, items=tuple(keep))
    out.update(base_screen_s=time.perf_counter() - t0, contingencies=len(cs),
               left_out_unstable_or_failed_at_base=len(cs0) - len(cs))
    for c, r in zip(cs0.items, r0.contingencies):
        log(f"  base {c.name}: {r.status}, M = {r.metric:.4g} (M_f {r.metric_frequency:.4g}, "
            f"M_v {r.metric_voltage:.4g})")
    log(f"base load: {len(cs)} contingencies kept ({len(cs0) - len(cs)} unstable or failed left out), "
        f"{out['base_screen_s']:.1f} s")

    def grow(lam, start):
        """Screen from ``start`` up by a.step until a margin is violated: (last scale held,
        first violated, its screen)."""
        nonlocal sims
        s, last = start, None
        while s <= a.max_scale + 1e-9:
            c = case.scaled(round(s, 10))
            try:
                r = screen(c, cs, gains=lam, jobs=a.jobs, options=opts)
            except Exception as exc:  # noqa: BLE001 - a scale without a power flow ends the growth
                log(f"scale {s:.2f}: {type(exc).__name__}: {exc}")
                return last, None, None
            sims += r.simulations
            bad = [x for x in r.contingencies if x.status in ("failed", "incomplete")]
            log(f"scale {s:.2f}, λ {'= 0' if not np.any(lam) else 'optimized'}: P_sys = {r.p_sys:.4g}, "
                f"{sum(1 for x in r.contingencies if x.penalty > x.threshold)} violated, "
                f"{sum(1 for x in r.contingencies if x.status == 'unstable')} unstable, {len(bad)} failed"
                + (f" ({bad[0].name}: {bad[0].message})" if bad else ""))
            if bad and all("no valid operating point" in x.message for x in bad):
                log(f"scale {s:.2f}: no valid operating point (the case's own limit on load growth)")
                return last, None, None
            if r.p_sys > 0:
                return last, round(s, 10), r
            last = round(s, 10)
            s += a.step
        return last, None, None

    def progress(rec):
        log(f"  iteration {rec['iteration']}: P_sys = {rec['p_sys']:.4g}, {len(rec['active'])} active, "
            f"{rec['simulations']} simulations, |λ|max = {np.max(np.abs(rec['lam'])):.3g}")

    def event(ev):
        log(f"  {ev.get('event')}: " + ", ".join(f"{k} = {v}" for k, v in ev.items()
                                                  if k != "event" and not isinstance(v, (list, np.ndarray))))

    lam0 = np.zeros(n_gains)
    t0 = time.perf_counter()
    held0, stressed, r_st = grow(lam0, 1.0 + a.step)
    out.update(loadability_lambda0=held0 if held0 is not None else 1.0, stressed_scale=stressed,
               grow_lambda0_s=time.perf_counter() - t0)
    if stressed is None:
        log("no margin violated up to --max-scale: nothing to optimize")
        out["wall_s"] = time.perf_counter() - t_all
        _write(a.output, out)
        return 0
    out["p_sys_lambda0"] = r_st.p_sys
    out["violated_lambda0"] = [x.name for x in r_st.contingencies if x.penalty > x.threshold]
    cst = case.scaled(stressed)
    t0 = time.perf_counter()
    with open_executor(cst, opts, None, a.jobs, None) as pool:
        res = optimize(cst, cs, pool=pool, opts=OptimizeOptions(max_simulations=a.max_simulations),
                       on_iteration=progress, on_event=event)
    sims += res.simulations
    out.update(optimize_s=time.perf_counter() - t0, optimize_simulations=res.simulations,
               optimize_adjoint_runs=res.adjoint_runs, optimize_iterations=res.iterations,
               optimize_converged=res.converged, optimize_stop=res.stop_reason, p_sys_optimized=res.p_sys,
               optimize_rounds=len(res.rounds),
               gains_nonzero=int(sum(1 for v in res.gains.values() if abs(v) > 1e-9)),
               gains_max_abs=float(max(abs(v) for v in res.gains.values())))
    log(f"optimize at {stressed:.2f}: P_sys {out['p_sys_lambda0']:.4g} -> {res.p_sys:.4g} "
        f"({res.stop_reason}), {res.simulations} simulations ({res.adjoint_runs} with the adjoint), "
        f"{out['optimize_s']:.1f} s")
    lam = np.array(list(res.gains.values()))
    # adaptive: grow on with the gains in force, re-optimizing from them at each violation
    # (what sweep-load does), until a re-optimization fails or the case has no operating point
    t0 = time.perf_counter()
    reopt = []
    held1, scale = (stressed if res.converged else None), stressed
    while res.converged:
        last, viol, rv = grow(lam, scale + a.step)
        held1 = last if last is not None else held1
        if viol is None:
            break
        cv = case.scaled(viol)
        t1 = time.perf_counter()
        with open_executor(cv, opts, None, a.jobs, None) as pool:
            res = optimize(cv, cs, gains=lam, pool=pool, opts=OptimizeOptions(max_simulations=a.max_simulations),
                           on_iteration=progress, on_event=event)
        sims += res.simulations
        reopt.append({"scale": viol, "p_sys_before": rv.p_sys, "p_sys_after": res.p_sys, "converged": res.converged,
                      "simulations": res.simulations, "wall_s": time.perf_counter() - t1})
        log(f"re-optimize at {viol:.2f}: P_sys {rv.p_sys:.4g} -> {res.p_sys:.4g} ({res.stop_reason}), "
            f"{res.simulations} simulations, {reopt[-1]['wall_s']:.1f} s")
        if res.converged:
            lam = np.array(list(res.gains.values()))
            held1 = viol
        scale = viol
    out.update(loadability_adaptive=held1, reoptimizations=reopt, adaptive_s=time.perf_counter() - t0)
    out["simulations"] = sims
    out["wall_s"] = time.perf_counter() - t_all
    _write(a.output, out)
    print(json.dumps(out, indent=2, default=str))
    return 0


def _write(path, out):
    if path:
        with open(path, "w") as f:
            json.dump(out, f, indent=2, default=str)


if __name__ == "__main__":
    sys.exit(main())
