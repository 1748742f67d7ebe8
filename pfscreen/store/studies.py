"""Result files of the studies: what ``screen``, ``optimize`` and ``sweep-load`` write,
and how an interrupted screen or sweep is read back for ``--resume``.

The command line uses these; so can the Python API::

    from pfscreen.store.studies import screen_file, ScreenRecorder, write_screen
    with screen_file("s.h5", case, cset, options, m_bar=case.metric.m_bar, resume=True) as rf:
        res = screen(case, cset, done=rf.done, on_result=ScreenRecorder(rf, cset), ...)
        write_screen(rf, res)
        rf.finish()

Everything read back on resume is checked (docs/files.md): the digest of the inputs,
the stored inputs themselves, and every stored result's keys, statuses and ranges (a
penalty within [0, M̄], a CCT at least 0, finite gains); anything else is a damaged
file (OutputError, exit 2), refused before the file is touched.
"""

from __future__ import annotations

import json
import math

import h5py
import numpy as np

from pfscreen.errors import OutputError
from pfscreen.store.results import (ResultFile, _json_default, append, case_inputs, inputs_digest, load_work,
                                    save_work,
                                    trajectory_bytes,
                                    write_gains_group, write_table, write_trajectory)
from pfscreen.studies.metrics import RUN_STATUSES, classify

_SUMMARY_STATUSES = set(RUN_STATUSES) | {"newton_failed"}


class DamagedFile(OutputError):
    pass


def _bad(what: str) -> DamagedFile:
    return DamagedFile(f"the file is damaged: {what}; use --overwrite to start again")


def _num(v, lo=None, hi=None, *, nan_ok=True, inf_ok=False, what="value") -> float:
    if v is None and nan_ok:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _bad(f"{what} is not a number ({v!r})")
    x = float(v)
    if math.isnan(x):
        if not nan_ok:
            raise _bad(f"{what} is NaN")
        return x
    if math.isinf(x) and not inf_ok:
        raise _bad(f"{what} is infinite")
    if lo is not None and x < lo or hi is not None and x > hi:
        raise _bad(f"{what} {x:g} lies outside [{lo:g}, {hi:g}]")
    return x


def check_summary(r, m_bar: float, what: str) -> dict:
    """One stored simulation summary: a mapping with a known status and, where it ran,
    metric ≥ 0 and a penalty within [0, M̄]."""
    if not isinstance(r, dict):
        raise _bad(f"{what} is not a result record")
    st = r.get("status")
    if st not in _SUMMARY_STATUSES:
        raise _bad(f"{what} has an unknown status {st!r}")
    if st in ("ok", "unstable"):
        _num(r.get("penalty"), 0.0, m_bar * (1 + 1e-12), nan_ok=False, what=f"{what}: penalty")
        for k in ("metric", "metric_frequency", "metric_voltage"):
            _num(r.get(k), 0.0, None, inf_ok=True, what=f"{what}: {k}")
    return r


# ---------------------------------------------------------------------------------
# screen

def screen_digest(case, cset, options: dict, init_notes: list | None = None) -> str:
    return inputs_digest(case_inputs(case, init_notes), case.scale, cset.text, case.gains(), options)


def check_screen_work(h5: h5py.File, n_contingencies: int, n_scan: int, m_bar: float) -> dict:
    """The finished work units of a screen file, each checked (see module doc)."""
    try:
        done = load_work(h5)
    except (ValueError, TypeError) as exc:
        raise _bad(f"a stored result cannot be read ({exc})") from None
    for key, r in done.items():
        name = "/".join(map(str, key))
        kind, idx = key[0], key[1:]
        ok_shape = (kind in ("base", "cct", "cal") and len(idx) == 1) or (kind == "scan" and len(idx) == 2)
        if not ok_shape or not 0 <= idx[0] < n_contingencies or (kind == "scan" and not 0 <= idx[1] < n_scan):
            raise _bad(f"unexpected work unit {name!r}")
        if kind == "cct":
            if not isinstance(r, dict) or r.get("status") not in ("ok", "failed"):
                raise _bad(f"work unit {name!r} is not a CCT record")
            if r["status"] == "ok":
                _num(r.get("cct"), 0.0, None, nan_ok=False, inf_ok=True, what=f"{name}: cct")
        else:
            check_summary(r, m_bar, f"work unit {name!r}")
    return done


def screen_file(output, case, cset, options: dict, *, m_bar: float, n_scan: int = 0, overwrite: bool = False,
                resume: bool = False, init_notes: list | None = None) -> ResultFile:
    """The ResultFile of a screening run (enter it; ``rf.done`` holds the finished work
    of a resumed run). ``init_notes``: the limits widened at t = 0 (``System.init_notes``)."""
    n = len(cset)
    return ResultFile(output, "screen", overwrite=overwrite, resume=resume, options=options, case=case,
                      extra_inputs={"faults_file": str(cset.file), "faults_text": cset.text},
                      digest=screen_digest(case, cset, options, init_notes), init_notes=init_notes,
                      check=lambda h5: check_screen_work(h5, n, n_scan, m_bar))


class ScreenRecorder:
    """``on_result`` for :func:`pfscreen.studies.screening.screen`: saves every finished
    work unit (and the trajectories asked for) as it arrives. ``progress``: called once
    per unit."""

    def __init__(self, rf: ResultFile | None, cset, save_trajectories: str = "none", progress=None):
        self.rf, self.cset, self.save, self.progress = rf, cset, save_trajectories, progress

    def __call__(self, key, result):
        if self.progress is not None:
            self.progress()
        if self.rf is None:
            return
        traj = result.pop("trajectory", None) if isinstance(result, dict) else None
        if traj is not None and key[0] == "base":
            c = self.cset.items[key[1]]
            thr = c.threshold if c.threshold is not None else math.inf
            if self.save == "all" or classify(result, thr) != "within_margin":
                with self.rf.guard(trajectory_bytes(traj)):
                    g = self.rf.h5.require_group("trajectories")
                    if c.name in g:
                        del g[c.name]
                    write_trajectory(g.create_group(c.name), traj, compression="gzip", summary=result)
        save_work(self.rf, key, result)


def write_screen(rf: ResultFile, res) -> None:
    """The final tables of a screening run (``res``: a ScreenResult)."""
    with rf.guard(200 * len(res.contingencies) + sum(24 * len(sc["durations"]) for sc in res.scans.values())):
        g = rf.h5.require_group("contingencies")
        write_table(g, [c.as_dict() for c in res.contingencies])
        g.attrs["p_sys"] = res.p_sys
        g.attrs["S"] = json.dumps(res.stable_set)
        g.attrs["U"] = json.dumps(res.unstable_set)
        g.attrs["thresholds_calibrated"] = res.calibrated
        rf.h5.attrs["p_sys"] = res.p_sys
        write_ranking(rf.h5, res)
        if res.scans:
            sg = rf.h5.require_group("scans")
            for name, sc in res.scans.items():
                if name in sg:
                    del sg[name]
                s = sg.create_group(name)
                s.create_dataset("durations", data=sc["durations"]).attrs["unit"] = "s"
                s.create_dataset("penalty", data=sc["penalty"])
                s.create_dataset("metric", data=sc["metric"])
                s.create_dataset("status", data=np.array(sc["status"], dtype=h5py.string_dtype()))
                c = next(c for c in res.contingencies if c.name == name)
                s.attrs["cct"] = c.cct
                s.attrs["threshold"] = c.threshold
    rf.flush()


RANKING_CRITERIA = ("stability", "voltage", "frequency", "damping")


def write_ranking(h5: h5py.File, res) -> None:
    """``/ranking``: the contingencies most severe first, one dataset per column (rank,
    name, severity_class, severity, status, stability_rule, message, and per criterion
    ``<criterion>_status``, ``_value``, ``_limit``, ``_stress``, ``_worst``, ``_t``), plus
    ``criteria_json`` (each row's whole criteria record). Rewritten whole."""
    if "ranking" in h5:
        del h5["ranking"]
    g = h5.create_group("ranking")
    rows = res.ranking
    strs = h5py.string_dtype()
    g.create_dataset("rank", data=np.array([c.rank for c in rows], np.int64))
    g.create_dataset("name", data=np.array([c.name for c in rows], dtype=strs))
    g.create_dataset("severity_class", data=np.array([c.severity_class for c in rows], np.int64))
    g.create_dataset("severity", data=np.array([c.severity for c in rows], float))
    for k in ("status", "stability_rule", "message", "events"):
        g.create_dataset(k, data=np.array([str(getattr(c, k)) for c in rows], dtype=strs))
    for name in RANKING_CRITERIA:
        recs = [c.criteria.get(name, {}) for c in rows]
        g.create_dataset(f"{name}_status", data=np.array([r.get("status", "not_assessed") for r in recs], dtype=strs))
        for k in ("value", "limit", "stress", "t"):
            g.create_dataset(f"{name}_{k}", data=np.array([math.nan if r.get(k) is None else float(r[k])
                                                           for r in recs], float))
        g.create_dataset(f"{name}_worst", data=np.array([str(r.get("worst") or "") for r in recs], dtype=strs))
    g.create_dataset("criteria_json", data=np.array([json.dumps(c.criteria, default=_json_default) for c in rows],
                                                    dtype=strs))
    g.attrs["order"] = "severity class (3 unstable, 2 no verdict, 1 a criterion violated, 0 all met), then index"


# ---------------------------------------------------------------------------------
# optimize

def optimize_file(output, case, cset, options: dict, *, overwrite: bool = False,
                  init_notes: list | None = None) -> ResultFile:
    return ResultFile(output, "optimize", overwrite=overwrite, options=options, case=case,
                      extra_inputs={"faults_file": str(cset.file), "faults_text": cset.text},
                      digest=inputs_digest(case_inputs(case, init_notes), case.scale, cset.text, case.gains(),
                                           options), init_notes=init_notes)


class OptimizeRecorder:
    """``on_iteration`` and ``on_event`` writers for an optimization's result file."""

    def __init__(self, rf: ResultFile, cset):
        self.rf, self.cset = rf, cset

    def iteration(self, rec: dict) -> None:
        with self.rf.guard():
            g = self.rf.h5.require_group("iterations")
            for k in ("iteration", "lam", "p_sys", "surrogate", "simulations", "wall_s"):
                append(g, k, rec[k])
            append(g, "active", json.dumps([self.cset.items[i].name for i in rec["active"]]), "str")
            append(g, "durations", json.dumps(rec["durations"]), "str")
            append(g, "penalties", json.dumps(list(map(float, rec["penalties"]))), "str")
            append(g, "status", json.dumps(rec["status"]), "str")
        self.rf.flush()

    def event(self, ev: dict) -> None:
        with self.rf.guard():
            append(self.rf.h5.require_group("events"), "event", json.dumps(ev, default=_json_default), "str")
        self.rf.flush()


def write_optimize(rf: ResultFile, res, cset, names, lam0) -> None:
    """The final gains, screen and summary of an optimization (``res``: OptimizeResult)."""
    final = np.array([res.gains[n] for n in names])
    P, st = res.final_screen
    rows = []
    for i, c in enumerate(cset):
        s = {"status": st[i], "penalty": float(P[i])}
        rows.append({"name": c.name, "bus": c.bus, "duration": c.duration, "threshold": c.threshold,
                     "metric": math.nan, "metric_frequency": math.nan, "metric_voltage": math.nan,
                     "penalty": float(P[i]), "margin": float(P[i] - c.threshold), "status": classify(s, c.threshold),
                     "message": "", "max_angle_spread_deg": math.nan, "cct": math.nan})
    with rf.guard():
        write_gains_group(rf.h5, names, lam0, final)
        write_table(rf.h5.require_group("final_screen"), rows)
        rf.h5.attrs["summary"] = json.dumps(res.summary(), default=_json_default)
        rf.h5.attrs["p_sys"] = res.p_sys
        rf.h5.attrs["converged"] = res.converged


# ---------------------------------------------------------------------------------
# sweep

def sweep_digest(case, cset, options: dict, init_notes: list | None = None) -> str:
    return inputs_digest(case_inputs(case, init_notes), cset.text, case.gains(), options)


def check_sweep_work(h5: h5py.File, names, n_contingencies: int, scales, m_bar: float) -> dict | None:
    """The per-scale records of an interrupted sweep, checked, as ``done`` for
    :func:`pfscreen.studies.sweep.sweep` (None if there are none)."""
    if "work" not in h5:
        return None
    items = []
    for k, v in h5["work"].attrs.items():
        parts = k.split("/")
        if len(parts) != 2 or parts[0] != "scale" or not parts[1].isdigit():
            raise _bad(f"unexpected work record {k!r}")
        try:
            items.append((int(parts[1]), json.loads(v)))
        except (ValueError, TypeError) as exc:
            raise _bad(f"work record {k!r} cannot be read ({exc})") from None
    items.sort(key=lambda kv: kv[0])
    if not items:
        return None
    if [i for i, _ in items] != list(range(len(items))) or len(items) > len(scales):
        raise _bad("the per-scale records are not numbered 0, 1, 2, ...")
    fields = {"scale", "active_set", "penalties", "statuses", "optimized", "converged", "p_sys", "p_sys_fixed",
              "message", "simulations"}
    for i, it in items:
        if not isinstance(it, dict) or not isinstance(it.get("record"), dict) or \
                not isinstance(it.get("gain_sets"), list) or set(it["record"]) - {"init_notes"} != fields:
            raise _bad(f"work record scale/{i} is not a sweep record")
        r, sets = it["record"], it["gain_sets"]
        if not math.isclose(_num(r["scale"], nan_ok=False, what="scale"), float(scales[i]), rel_tol=1e-9):
            raise _bad(f"record scale/{i} is for scale {r['scale']}, not {float(scales[i]):g}")
        if not sets or not isinstance(r["active_set"], int) or not 0 <= r["active_set"] < len(sets):
            raise _bad(f"record scale/{i} names gain set {r['active_set']!r} of {len(sets)}")
        if not isinstance(r["penalties"], list) or len(r["penalties"]) > len(sets):
            raise _bad(f"record scale/{i} holds penalties of unknown gain sets")
        for row in r["penalties"]:
            if not isinstance(row, list) or len(row) != n_contingencies:
                raise _bad(f"record scale/{i} holds a penalty row of the wrong length")
            for x in row:
                _num(x, 0.0, m_bar * (1 + 1e-12), nan_ok=False, what=f"scale/{i}: penalty")
        for k in ("p_sys", "p_sys_fixed"):
            _num(r[k], 0.0, None, what=f"scale/{i}: {k}")
        for gs in sets:
            g = gs.get("gains") if isinstance(gs, dict) else None
            if not isinstance(g, dict) or list(g) != list(names):
                raise _bad(f"record scale/{i} holds a gain set for other gains")
            for n, x in g.items():
                _num(x, nan_ok=False, what=f"gain {n}")
    return {"scales": [it["record"] for _, it in items], "gain_sets": items[-1][1]["gain_sets"]}


def sweep_file(output, case, cset, options: dict, scales, *, m_bar: float, overwrite: bool = False,
               resume: bool = False, init_notes: list | None = None) -> ResultFile:
    names = case.gain_names()
    n = len(cset)
    return ResultFile(output, "sweep", overwrite=overwrite, resume=resume, options=options, case=case,
                      extra_inputs={"faults_file": str(cset.file), "faults_text": cset.text},
                      digest=sweep_digest(case, cset, options, init_notes), init_notes=init_notes,
                      check=lambda h5: check_sweep_work(h5, names, n, scales, m_bar))


class SweepRecorder:
    """``on_scale`` for :func:`pfscreen.studies.sweep.sweep`: saves each scale's record
    and the gain sets so far, for --resume."""

    def __init__(self, rf: ResultFile | None, progress=None):
        self.rf, self.progress = rf, progress

    def __call__(self, rec, sets):
        if self.progress is not None:
            self.progress(rec)
        if self.rf is None:
            return
        with self.rf.guard():
            g = self.rf.h5.require_group("work")
            g.attrs[f"scale/{len(g.attrs)}"] = json.dumps({"record": rec.as_dict(), "gain_sets": sets},
                                                          default=_json_default)
        self.rf.flush()


def write_sweep(rf: ResultFile, res, names) -> None:
    """The final datasets of a load sweep (``res``: SweepResult)."""
    with rf.guard():
        h5 = rf.h5
        ns, nk, nc = len(res.scales), len(res.gain_sets), len(res.contingencies)
        P = np.full((ns, nk, nc), np.nan)
        for i, r in enumerate(res.scales):
            for k, row in enumerate(r.penalties):
                P[i, k] = row
        for name in ("scales", "penalties", "active_set", "p_sys", "p_sys_fixed", "optimized", "held"):
            if name in h5:
                del h5[name]
        h5.create_dataset("scales", data=[r.scale for r in res.scales])
        d = h5.create_dataset("penalties", data=P)
        d.attrs["axes"] = "scale × gain set × contingency (NaN: set not yet found at that scale)"
        d.attrs["contingencies"] = np.array(res.contingencies, dtype=h5py.string_dtype())
        h5.create_dataset("active_set", data=[r.active_set for r in res.scales])
        h5.create_dataset("p_sys", data=[r.p_sys for r in res.scales])
        h5.create_dataset("p_sys_fixed", data=[r.p_sys_fixed for r in res.scales])
        h5.create_dataset("optimized", data=[r.optimized for r in res.scales])
        h5.create_dataset("held", data=[bool(r.converged and r.p_sys == 0.0) for r in res.scales])
        sets = np.array([[gs["gains"][n] for n in names] for gs in res.gain_sets])
        write_gains_group(h5, names, sets[0], sets[-1])
        g = h5["gains"]
        if "sets" in g:
            del g["sets"]
        g.create_dataset("sets", data=sets)
        g.attrs["found_at"] = np.array([np.nan if gs["found_at"] is None else gs["found_at"] for gs in res.gain_sets])
        h5.attrs["summary"] = json.dumps({k: v for k, v in res.summary().items() if k != "scales"},
                                         default=_json_default)
        h5.attrs["max_scale_fixed"] = np.nan if res.max_scale_fixed is None else res.max_scale_fixed
        h5.attrs["max_scale_adaptive"] = np.nan if res.max_scale_adaptive is None else res.max_scale_adaptive
