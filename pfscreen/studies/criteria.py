"""Transient security criteria of one run, its stability verdict and a severity index.

Beside the paper's penalty, a planner judges a contingency against the utility's
transient criteria. Four are evaluated here, each configurable (contingency file
``criteria:``, docs/contingency-format.md); the defaults and their sources:

- **stability** (rotor angles). ``rule: spread`` (the default, the paper's study, PSAT
  and ANDES): unstable once the rotor-angle spread within an island passes
  ``max_angle_deg`` = 180°, decided at the first swing (the run stops there).
  ``rule: coi``: a machine loses synchronism when its angle to the centre of inertia
  of its island (inertia-weighted mean angle, weights 2H·MBASE; an infinite bus is
  the centre) passes 180° and keeps going - it reaches 360° (a pole slipped) or is
  still beyond 180° when the window ends; a swing past 180° that comes back is stable.
  Decided over the whole window.
- **voltage** (transient voltage response at buses serving load, after the fault is
  cleared), after WECC's criterion TPL-001-WECC-CRT-3 (the WECC-0100 drafting team's
  transient voltage response, 2015): the voltage recovers to ``recover_pu`` = 0.8 of
  its pre-contingency value within ``recover_within_s`` = 10 s (WECC counts from the
  initiating event; here from the clearing, the difference being the fault duration);
  after that first recovery it does not dip below ``dip_pu`` = 0.7 for more than
  ``dip_max_s`` = 0.5 s (30 cycles at 60 Hz) nor stay below 0.8 for more than
  ``low_max_s`` = 2 s. ``relative: false`` reads the levels in pu instead.
- **frequency**: no load-bus frequency below ``floor_hz`` = 59.6 Hz for more than
  ``max_s`` = 0.1 s (6 cycles) after the clearing: WECC's Disturbance-Performance Table
  W-1, single contingency (WSCC Reliability Criteria, 1994 supporting document). On a
  50-Hz case the default floor is scaled (49.67 Hz). Bus frequencies come from the
  derivative of the bus voltage angles (as a PSS/E bus-frequency channel); the buses
  are those of the voltage criterion.
- **damping** of the post-fault swings: the least damping ratio of the significant
  electromechanical modes (0.1-3 Hz) estimated from the units' speeds relative to
  their island's centre of inertia, from ``start_after_s`` = 1 s after the last event
  to the end of the run, at least ``window_s`` = 10 s of it (one cycle at 0.1 Hz: a
  run judged without a given end time is extended to it, a shorter record leaves
  damping undetermined; on wecc240 a 4-s record missed 171 of the 613 fails a 28-s
  one finds, 10 s missed 63), by the matrix pencil method (Hua & Sarkar, IEEE Trans.
  ASSP 1990) on all channels at once: it separates several modes in one record (a local
  and an inter-area mode beating defeat a log decrement, which assumes one mode), needs
  no initial guess and is less sensitive to noise and nonlinearity than Prony's linear
  prediction thanks to its SVD truncation. It must be at least ``min_ratio`` = 3 %: a
  common utility planning threshold (WECC's Table W-1 asks only for positive damping);
  set your own. A mode needs ``min_cycles`` = 1 period inside the window to be
  assessed; runs whose swings have died out (below ``min_amplitude``) pass.

Each criterion gets a status (``pass``, ``fail``, ``undetermined``: the window ends
before the criterion can be decided, ``not_assessed``: disabled, or the run did not
give a trajectory to judge), its value and limit, the worst bus or unit and the time,
and a *stress* s ≥ 0 normalized so that s = 1 is a limit reached and s > 1 a violation
(angle: the largest angle / 180°; voltage: the largest of the recovery time / its
deadline, each time spent low / its allowance and the depth of the lowest dip towards
0.7; frequency: the longest time below the floor / its allowance, or the depth towards
the floor; damping: the required ratio / the estimated one), capped at 10.

**Severity index** SI = Σ_k s_k over the assessed criteria (0 ... 40). Contingencies are
ranked by severity class, then SI: class 3 loss of synchronism, 2 no verdict (the
simulation failed, a fault was never cleared or the window was cut short: to be looked
at), 1 a criterion violated, 0 every criterion met.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

RULES = ("spread", "coi")
STATUSES = ("pass", "fail", "undetermined", "not_assessed")
STRESS_CAP = 10.0
COI_STOP = 4 * math.pi      # under the coi rule the integrator stops at this spread (a pole surely slipped)


@dataclass(frozen=True)
class Stability:
    rule: str = "spread"
    max_angle_deg: float = 180.0


@dataclass(frozen=True)
class Voltage:
    enabled: bool = True
    recover_pu: float = 0.8
    recover_within_s: float = 10.0
    dip_pu: float = 0.7
    dip_max_s: float = 0.5
    low_max_s: float = 2.0
    relative: bool = True
    buses: str = "load"          # load (buses serving load) or all


@dataclass(frozen=True)
class Frequency:
    enabled: bool = True
    floor_hz: float | None = None    # None: 59.6 Hz scaled to the case's frequency
    max_s: float = 0.1


@dataclass(frozen=True)
class Damping:
    enabled: bool = True
    min_ratio: float = 0.03
    start_after_s: float = 1.0
    window_s: float = 10.0           # record needed from the start: one cycle at 0.1 Hz; the run extends to it
    min_cycles: float = 1.0
    min_amplitude: float = 1e-5      # pu speed: smaller swings count as died out
    min_share: float = 0.1           # modes below this share of the largest are ignored
    f_min_hz: float = 0.1
    f_max_hz: float = 3.0

    def run_until(self, t_last: float) -> float:
        """The time (s) a run whose last event is at ``t_last`` must reach for this
        criterion to be decided (-inf when it is disabled)."""
        return t_last + self.start_after_s + self.window_s if self.enabled else -math.inf


@dataclass(frozen=True)
class Criteria:
    stability: Stability = field(default_factory=Stability)
    voltage: Voltage = field(default_factory=Voltage)
    frequency: Frequency = field(default_factory=Frequency)
    damping: Damping = field(default_factory=Damping)

    def as_dict(self) -> dict:
        return asdict(self)

    def with_rule(self, rule: str | None) -> "Criteria":
        if rule is None:
            return self
        return replace(self, stability=replace(self.stability, rule=rule))

    def merged(self, overrides: dict | None) -> "Criteria":
        """A copy with ``{section: {key: value}}`` applied (checked by the file reader)."""
        if not overrides:
            return self
        parts = {}
        for sec, vals in overrides.items():
            parts[sec] = replace(getattr(self, sec), **vals)
        return replace(self, **parts)


SECTIONS = {f.name: f.default_factory for f in fields(Criteria)}


def spec(section: str) -> dict:
    """Field name -> (type, default) of one section, for the file reader."""
    cls = SECTIONS[section]
    return {f.name: (f.type, f.default) for f in fields(cls)}


# ---------------------------------------------------------------------------------
# the stability verdict

def inertia_weights(system) -> np.ndarray:
    """2H·MBASE per unit (inf for an infinite bus: H = inf, or a GENCLS with H = 0)."""
    units, H = system.params("machine", "H")
    w = np.ones(system.ng)
    if len(units):
        h = np.where(H == 0, np.inf, H)
        w[units] = 2 * h * system.mbase[units]
    return w


def coi_deviation(delta, island, weights) -> np.ndarray:
    """Each unit's angle to the centre of inertia of its island (time × unit, rad; NaN
    where the unit is not in an energized island)."""
    dev = np.full(delta.shape, np.nan)
    if delta.size == 0:
        return dev
    inf = np.isinf(weights)
    wf = np.where(inf, 0.0, weights)
    for i in np.unique(island[island >= 0]):
        m = island == i
        Mi = np.where(inf[None, :] & m, 1.0, 0.0)
        Mf = m * wf[None, :]
        si, sf = Mi.sum(axis=1), Mf.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            coi = np.where(si > 0, (Mi * delta).sum(axis=1) / np.where(si > 0, si, 1.0),
                           (Mf * delta).sum(axis=1) / np.where(sf > 0, sf, 1.0))
        dev[m] = (delta - coi[:, None])[m]
    return dev


def _runs(cond):
    """Contiguous runs where ``cond`` (time × column) holds: (column, start index, end
    index exclusive) arrays, by column then time."""
    c = np.asarray(cond, bool)
    pad = np.zeros((1, c.shape[1]), bool)
    d = np.diff(np.concatenate([pad, c, pad]).astype(np.int8), axis=0).T      # column × time
    cols, starts = np.nonzero(d == 1)
    _, ends = np.nonzero(d == -1)
    return cols, starts, ends


def coi_verdict(t, dev, max_angle=math.pi):
    """Loss of synchronism by the centre-of-inertia rule: (unstable, t of the slip or
    None, unit or None). A unit slips when its |angle to the COI| passes ``max_angle``
    and, in that same excursion, reaches 2·max_angle or is still beyond at the end."""
    a = np.abs(np.nan_to_num(dev, nan=0.0))
    cols, starts, ends = _runs(a > max_angle)
    best = None
    for c, s, e in zip(cols, starts, ends):
        if e >= len(t) or a[s:e, c].max() >= 2 * max_angle:
            if best is None or t[s] < best[0]:
                best = (float(t[s]), int(c))
    if best is None:
        return False, None, None
    return True, best[0], best[1]


def max_island_spread(dev) -> float:
    """The largest rotor-angle spread within an island over the run (rad)."""
    if dev.size == 0 or np.all(np.isnan(dev)):
        return 0.0
    return float(np.nanmax(np.nanmax(dev, axis=1) - np.nanmin(dev, axis=1)))


def stability(t, dev, status: str, t_unstable, cfg: Stability, unit_names, t_start: float = 0.0) -> dict:
    """The angle criterion's result from the run's verdict (``status``, ``t_unstable``
    as decided under ``cfg.rule``), from ``t_start`` (the first event) on: the largest
    spread within an island (spread rule) or angle to the centre of inertia (coi rule),
    when it happens and the unit farthest from the centre of inertia then."""
    lim = math.radians(cfg.max_angle_deg)
    k0 = max(int(np.searchsorted(t, t_start, side="right")) - 1, 0)
    d = dev[k0:]
    valid = d.size and not np.all(np.isnan(d))
    if cfg.rule == "coi":
        what = "largest angle to the centre of inertia"
        series = np.nanmax(np.abs(d), axis=1) if valid else np.zeros(len(d))
    else:
        what = "largest rotor-angle spread within an island"
        series = (np.nanmax(d, axis=1) - np.nanmin(d, axis=1)) if valid else np.zeros(len(d))
    series = np.nan_to_num(series)
    k = int(np.argmax(series)) if len(series) else 0
    value = float(series[k]) if len(series) else 0.0
    unstable = status == "unstable"
    if unstable and t_unstable is not None:
        k = min(max(int(np.searchsorted(t, t_unstable)) - k0, 0), len(d) - 1)
    worst = unit_names[int(np.nanargmax(np.abs(d[k])))] if valid and not np.all(np.isnan(d[k])) else None
    t_w = float(t_unstable) if unstable and t_unstable is not None else (float(t[k0 + k]) if len(d) else None)
    st = "fail" if unstable else ("pass" if status == "ok" else "not_assessed")
    stress = max(value / lim, 1.0) if unstable else value / lim
    msg = f"{what} {math.degrees(value):.1f}° (limit {cfg.max_angle_deg:g}°, rule {cfg.rule})"
    return _result(st, math.degrees(value), cfg.max_angle_deg, stress, worst, t_w, msg)


def _result(status, value, limit, stress, worst, t, message, kind="unit") -> dict:
    s = float(min(stress, STRESS_CAP)) if stress == stress else math.nan
    return {"status": status, "value": None if value is None or value != value else float(value),
            "limit": limit, "stress": s, "worst": worst, "worst_kind": kind if worst is not None else None, "t": t,
            "message": message}


def island_spread(delta, island) -> float:
    """The largest rotor-angle spread within an island over the run (rad): per island,
    max − min of its live units' angles (``island`` -1: not counted)."""
    best = 0.0
    for i in np.unique(island[island >= 0]):
        d = np.where(island == i, delta, np.nan)
        ok = ~np.all(np.isnan(d), axis=1)
        if ok.any():
            best = max(best, float(np.max(np.nanmax(d[ok], axis=1) - np.nanmin(d[ok], axis=1))))
    return best


def _na(message) -> dict:
    return _result("not_assessed", None, None, math.nan, None, None, message)


# ---------------------------------------------------------------------------------
# voltage

def _crossings(t, y, thr, cols, starts, ends):
    """Start and end times of the runs (y < thr), each end interpolated to the crossing;
    a run reaching the record's end ends at its last time."""
    n = len(t)
    ts = np.empty(len(cols))
    te = np.empty(len(cols))
    for q, (c, s, e) in enumerate(zip(cols, starts, ends)):
        ts[q] = t[s] if s == 0 else _interp(t[s - 1], t[s], y[s - 1, c] - thr, y[s, c] - thr)
        te[q] = t[-1] if e >= n else _interp(t[e - 1], t[e], y[e - 1, c] - thr, y[e, c] - thr)
    return ts, te


def _interp(t0, t1, a, b):
    if t1 <= t0 or a == b:
        return t1
    return t0 + (t1 - t0) * a / (a - b)


def voltage(t, v, v0, buses, t_clear, cfg: Voltage, bus_names) -> dict:
    """The transient voltage response at ``buses`` (indices) after the clearing."""
    if not cfg.enabled:
        return _na("disabled")
    if t_clear is None:
        return _na("the fault is never cleared")
    if len(buses) == 0:
        return _na("no bus to assess")
    k0 = max(int(np.searchsorted(t, t_clear, side="right")) - 1, 0)
    tt = t[k0:]
    r = v[k0:, buses] / (v0[buses] if cfg.relative else 1.0)
    n, nbus = r.shape
    window = tt[-1] - t_clear
    # first recovery
    ok = r >= cfg.recover_pu
    has = ok.any(axis=0)
    first = np.where(has, ok.argmax(axis=0), n)
    t_rec = np.where(has, tt[np.minimum(first, n - 1)] - t_clear, np.inf)
    # after it: the longest spell below each level, and the lowest voltage
    after = np.arange(n)[:, None] >= first[None, :]
    spells = {}
    for name, lev in (("dip", cfg.dip_pu), ("low", cfg.recover_pu)):
        cols, s, e = _runs((r < lev) & after)
        ts, te = _crossings(tt, r, lev, cols, s, e)
        longest = np.zeros(nbus)
        start = np.full(nbus, np.nan)
        ongoing = np.zeros(nbus, bool)
        for c, a, b, ee in zip(cols, ts, te, e):
            if b - a > longest[c]:
                longest[c], start[c] = b - a, a
                ongoing[c] = ee >= n
        spells[name] = (longest, start, ongoing)
    rmin = np.where(after, r, np.inf).min(axis=0)
    depth = np.clip((cfg.recover_pu - rmin) / (cfg.recover_pu - cfg.dip_pu), 0.0, 1.0)
    dip, low = spells["dip"], spells["low"]
    s_rec = np.where(np.isfinite(t_rec), t_rec / cfg.recover_within_s, STRESS_CAP)
    stress = np.maximum.reduce([depth, s_rec, dip[0] / cfg.dip_max_s, low[0] / cfg.low_max_s])
    # status per bus
    fail = (t_rec > cfg.recover_within_s) & (np.isfinite(t_rec) | (window >= cfg.recover_within_s))
    fail |= dip[0] > cfg.dip_max_s
    fail |= low[0] > cfg.low_max_s
    undetermined = ~np.isfinite(t_rec) & (window < cfg.recover_within_s)
    undetermined |= (dip[2] | low[2]) & ~fail
    w = int(np.argmax(np.where(fail, stress + 1e3, stress)))
    name = bus_names[buses[w]]
    level = "of the pre-contingency voltage" if cfg.relative else "pu"
    if fail.any():
        st = "fail"
        if t_rec[w] > cfg.recover_within_s:
            when = t_clear + cfg.recover_within_s
            msg = (f"bus {name} not back to {cfg.recover_pu:g} {level} within {cfg.recover_within_s:g} s of the "
                   "clearing" + ("" if np.isfinite(t_rec[w]) else " (never)"))
        elif dip[0][w] > cfg.dip_max_s:
            when = float(dip[1][w])
            msg = f"bus {name} below {cfg.dip_pu:g} {level} for {dip[0][w]:.3f} s (at most {cfg.dip_max_s:g} s)"
        else:
            when = float(low[1][w])
            msg = (f"bus {name} below {cfg.recover_pu:g} {level} for {low[0][w]:.3f} s after recovering "
                   f"(at most {cfg.low_max_s:g} s)")
        n_fail = int(fail.sum())
        if n_fail > 1:
            msg += f"; {n_fail} buses violate"
    elif undetermined.any():
        st = "undetermined"
        w = int(np.argmax(np.where(undetermined, stress + 1e3, stress)))
        name = bus_names[buses[w]]
        when = None
        msg = (f"bus {name} is still low when the run ends ({window:.2f} s after the clearing, the deadline is "
               f"{cfg.recover_within_s:g} s): simulate longer to decide")
    else:
        st = "pass"
        when = float(t_clear + t_rec[w]) if np.isfinite(t_rec[w]) else None
        msg = (f"lowest after recovery {rmin[w]:.3f} {level} at bus {name}; slowest recovery "
               f"{np.max(t_rec):.3f} s")
    return _result(st, float(rmin[w]) if np.isfinite(rmin[w]) else None, cfg.dip_pu, float(stress[w]), name, when,
                   msg, "bus")


# ---------------------------------------------------------------------------------
# frequency

def bus_frequency(t, V, f_nom: float) -> np.ndarray:
    """Bus frequencies (time × bus, Hz) from the derivative of the voltage angles, as a
    PSS/E bus-frequency channel measures them: a backward difference between recorded
    points (an event instant, recorded twice, repeats the previous value); NaN where the
    voltage is below 0.1 pu (no angle to measure)."""
    # the angle advanced between two points, in (-π, π]: np.unwrap's differences, without
    # unwrapping whole columns (a tenth of an ACTIVSg2000 screening run's time)
    dth = np.angle(V[1:] * np.conj(V[:-1]))
    dt = np.diff(t)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = dth / np.where(dt > 0, dt, np.nan)[:, None]
    d = np.vstack([np.zeros((1, V.shape[1])), d])
    for k in np.flatnonzero(np.concatenate([[False], dt <= 0])):
        d[k] = d[k - 1]
    f = f_nom * (1.0 + d / (2 * np.pi * f_nom))
    f[np.abs(V) < 0.1] = np.nan
    return f


def frequency(t, f, t_start, f_nom, cfg: Frequency, bus_names) -> dict:
    """No bus frequency (``f``: time × assessed bus, Hz) below the floor longer than
    allowed, from ``t_start`` (the clearing) on."""
    if not cfg.enabled:
        return _na("disabled")
    if t_start is None:
        return _na("the fault is never cleared")
    floor = cfg.floor_hz if cfg.floor_hz is not None else 59.6 * f_nom / 60.0
    k0 = int(np.searchsorted(t, t_start, side="right"))
    tt = t[k0:]
    f = f[k0:]
    if f.size == 0 or np.all(np.isnan(f)):
        return _na("no bus to assess")
    fl = np.where(np.isnan(f), np.inf, f)
    cols, s, e = _runs(fl < floor)
    ts, te = _crossings(tt, fl, floor, cols, s, e)
    nu = f.shape[1]
    longest = np.zeros(nu)
    start = np.full(nu, np.nan)
    ongoing = np.zeros(nu, bool)
    for c, a, b, ee in zip(cols, ts, te, e):
        if b - a > longest[c]:
            longest[c], start[c], ongoing[c] = b - a, a, ee >= len(tt)
    with np.errstate(invalid="ignore"):
        fmin = np.where(np.all(np.isnan(f), axis=0), f_nom, np.nanmin(np.where(np.isnan(f), np.inf, f), axis=0))
    depth = np.clip((f_nom - fmin) / (f_nom - floor), 0.0, 1.0)
    stress = np.maximum(depth, longest / cfg.max_s)
    fail = longest > cfg.max_s
    w = int(np.argmax(np.where(fail, stress + 1e3, stress)))
    name = bus_names[w]
    if fail.any():
        st = "fail"
        msg = f"bus {name} below {floor:g} Hz for {longest[w]:.3f} s (at most {cfg.max_s:g} s)"
        if fail.sum() > 1:
            msg += f"; {int(fail.sum())} buses violate"
        when = float(start[w])
    elif (ongoing & (longest > 0)).any():
        st = "undetermined"
        w = int(np.argmax(np.where(ongoing, stress + 1e3, stress)))
        name = bus_names[w]
        msg = f"bus {name} is below {floor:g} Hz when the run ends: simulate longer to decide"
        when = float(start[w])
    else:
        st = "pass"
        when = float(tt[int(np.nanargmin(fl[:, w]))]) if np.isfinite(fl[:, w]).any() else None
        msg = f"lowest {fmin[w]:.3f} Hz at bus {name} (floor {floor:g} Hz for at most {cfg.max_s:g} s)"
    return _result(st, float(fmin[w]), floor, float(stress[w]), name, when, msg, "bus")


# ---------------------------------------------------------------------------------
# damping

def matrix_pencil(y: np.ndarray, dt: float, max_modes: int = 20, rel_sv: float = 1e-4):
    """Modes of the uniformly sampled signals ``y`` (sample × channel) by the matrix
    pencil method: (s, residues) with s the continuous-time eigenvalues (1/s) and
    residues (mode × channel) such that y[k, c] ≈ Σ_i residues[i, c] exp(s_i k dt)."""
    n, nc = y.shape
    L = max(2, n // 3)
    H = np.vstack([np.lib.stride_tricks.sliding_window_view(y[:, c], L + 1) for c in range(nc)])
    _, sv, Vh = np.linalg.svd(H, full_matrices=False)
    if sv.size == 0 or sv[0] == 0:
        return np.zeros(0, complex), np.zeros((0, nc), complex)
    M = int(min(max_modes, np.sum(sv > rel_sv * sv[0])))
    V = Vh[:M].conj().T                  # (L+1) × M
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    s = np.log(z.astype(complex)) / dt
    Z = z[None, :] ** np.arange(n)[:, None]
    R, *_ = np.linalg.lstsq(Z, y.astype(complex), rcond=None)
    return s, R


def damping(t, omega, alive, island, weights, t_last, cfg: Damping, unit_names) -> dict:
    """The least damping ratio of the significant post-event swing modes."""
    if not cfg.enabled:
        return _na("disabled")
    t0 = t_last + cfg.start_after_s
    k0 = int(np.searchsorted(t, t0, side="left"))
    if k0 >= len(t) - 1:
        return _result("undetermined", None, cfg.min_ratio, math.nan, None, None,
                       f"the run ends before {cfg.start_after_s:g} s after the last event: nothing to assess")
    tt = t[k0:]
    live = alive[k0:].all(axis=0)
    isl = island[k0]
    dev = coi_deviation(omega[k0:], np.where(live[None, :], island[k0:], -1), weights)
    span = tt[-1] - tt[0]
    cols = np.flatnonzero(live & (isl >= 0) & ~np.isinf(weights))
    if span <= 0 or len(cols) == 0:
        return _result("undetermined", None, cfg.min_ratio, math.nan, None, None, "no unit to assess")
    dt = 0.04
    grid = tt[0] + dt * np.arange(int(span / dt) + 1)
    tu, iu = np.unique(tt, return_index=True)
    Y = np.column_stack([np.interp(grid, tu, dev[iu, c]) for c in cols])
    amp = np.abs(Y - Y.mean(axis=0)).max(axis=0)
    if amp.max() < cfg.min_amplitude:
        return _result("pass", None, cfg.min_ratio, 0.0, None, None,
                       f"the swings have died out (below {cfg.min_amplitude:g} pu speed) by t = {tt[0]:.2f} s")
    if tt[-1] - t0 < cfg.window_s - 1e-6:
        return _result("undetermined", None, cfg.min_ratio, math.nan, None, None,
                       f"the run ends {tt[-1] - t0:.2f} s into the damping window, which needs {cfg.window_s:g} s "
                       f"(from t = {t0:.2f} s): simulate to t >= {t0 + cfg.window_s:g} s")
    top = np.argsort(amp)[::-1][:8]
    Y, cols = Y[:, top], cols[top]
    s, R = matrix_pencil(Y, dt)
    f = np.abs(s.imag) / (2 * np.pi)
    zeta = -s.real / np.abs(s)
    a = np.abs(R).max(axis=1)
    f_lo = max(cfg.f_min_hz, cfg.min_cycles / span)
    osc = (f >= f_lo) & (f <= cfg.f_max_hz) & (s.imag > 0)
    if not osc.any() or a[osc].max() < cfg.min_amplitude:
        return _result("pass", None, cfg.min_ratio, 0.0, None, None,
                       f"no oscillation between {f_lo:.2f} and {cfg.f_max_hz:g} Hz above {cfg.min_amplitude:g} pu")
    sig = osc & (a >= cfg.min_share * a[osc].max()) & (a >= cfg.min_amplitude)
    i = int(np.flatnonzero(sig)[np.argmin(zeta[sig])])
    z, fi = float(zeta[i]), float(f[i])
    worst = unit_names[int(cols[int(np.argmax(np.abs(R[i])))])]
    stress = cfg.min_ratio / z if z > 0 else STRESS_CAP
    st = "fail" if z < cfg.min_ratio else "pass"
    n_modes = int(sig.sum())
    msg = (f"least-damped mode {fi:.2f} Hz, damping ratio {100 * z:.1f} % (at least {100 * cfg.min_ratio:g} %), "
           f"largest in unit {worst}; {n_modes} significant mode(s) from t = {tt[0]:.2f} s")
    return _result(st, z, cfg.min_ratio, stress, worst, float(tt[0]), msg)


# ---------------------------------------------------------------------------------

def severity(results: dict, run_status: str) -> tuple[int, float]:
    """(class, SI) of one contingency: see the module docstring."""
    si = float(sum(r["stress"] for r in results.values() if r["stress"] == r["stress"]))
    if run_status == "unstable":
        cls = 3
    elif run_status in ("failed", "incomplete", "newton_failed"):
        cls = 2
    elif any(r["status"] == "fail" for r in results.values()):
        cls = 1
    else:
        cls = 0
    return cls, si


def rank(items: list[tuple[str, int, float]]) -> list[int]:
    """Order of (name, class, SI) items, most severe first (ties by name)."""
    return sorted(range(len(items)), key=lambda i: (-items[i][1], -(items[i][2] if items[i][2] == items[i][2]
                                                                      else math.inf), items[i][0]))
