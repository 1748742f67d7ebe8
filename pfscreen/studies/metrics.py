"""The paper's stability metric M (Eq. 5) and penalty P (Eq. 6).

    M = 1/T ∫_{tf}^{tf+T} [ α Σ_g ((ω_g - ω̄)/ω0)² + Σ_i ((V_i - V_i(0))/V_i(0))² ] a(t) dt
    a(t) = 1 - exp(-(t - tf)/τ),     P = min(M, M̄)

ω in pu of synchronous speed (so ω0 = 1), ω̄ the plain mean over generators, V in pu,
the sum over all buses; tf is the clearing time, T and τ in s. The integral uses the
trapezoidal rule on the simulation's own time points, like the integrator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pfscreen.case import MetricOptions


@dataclass(frozen=True)
class MetricValue:
    metric: float              # M
    metric_frequency: float    # the α-weighted frequency part of M
    metric_voltage: float      # the voltage part of M
    penalty: float             # P = min(M, M̄)
    window_complete: bool      # False when the run ended before tf + T


def compute_metric(t, omega, v, v0, t_clear: float, opts: MetricOptions,
                   stable: bool = True) -> MetricValue:
    """M, its parts and P from sampled speeds ``omega`` (time × gen) and bus voltage
    magnitudes ``v`` (time × bus). At t = tf the last sample (post-clearing) is used.

    An unstable run has P = M̄ whatever M is (M beyond the critical clearing time is
    not a measure of proximity to instability; the paper caps it).
    """
    t = np.asarray(t)
    t_end = t_clear + opts.T
    start = int(np.searchsorted(t, t_clear, side="right")) - 1
    start = max(start, 0)
    stop = int(np.searchsorted(t, t_end, side="left"))
    tt = t[start:stop + 1].astype(float)
    w = omega[start:stop + 1]
    vv = v[start:stop + 1]
    if len(tt) > 1 and tt[0] < t_clear:     # no sample at tf: start the window there
        s = (t_clear - tt[0]) / (tt[1] - tt[0])
        w = np.concatenate([(w[0] + s * (w[1] - w[0]))[None], w[1:]])
        vv = np.concatenate([(vv[0] + s * (vv[1] - vv[0]))[None], vv[1:]])
        tt = np.concatenate([[t_clear], tt[1:]])
    complete = t[-1] >= t_end - 1e-9
    if len(tt) and tt[-1] > t_end:      # cut the last interval at tf + T
        k = len(tt) - 1
        s = (t_end - tt[k - 1]) / (tt[k] - tt[k - 1])
        w = np.concatenate([w[:k], (w[k - 1] + s * (w[k] - w[k - 1]))[None]])
        vv = np.concatenate([vv[:k], (vv[k - 1] + s * (vv[k] - vv[k - 1]))[None]])
        tt = np.concatenate([tt[:k], [t_end]])
    a = 1.0 - np.exp(-(tt - t_clear) / opts.tau)
    fw = opts.alpha * np.sum((w - w.mean(axis=1, keepdims=True)) ** 2, axis=1) * a
    fv = np.sum(((vv - v0) / v0) ** 2, axis=1) * a
    mf = float(np.trapezoid(fw, tt) / opts.T) if len(tt) > 1 else 0.0
    mv = float(np.trapezoid(fv, tt) / opts.T) if len(tt) > 1 else 0.0
    m = mf + mv
    pen = min(m, opts.m_bar) if stable else opts.m_bar
    return MetricValue(m, mf, mv, pen, bool(complete))


# ---------------------------------------------------------------------------------
# statuses and the system penalty (one definition, used by every study and the CLI)

RUN_STATUSES = ("ok", "unstable", "incomplete", "failed")
CONTINGENCY_STATUSES = ("within_margin", "margin_violated", "unstable", "incomplete", "failed")


def run_status(summary: dict) -> tuple[str, str]:
    """The status of one simulation summary and its message: ``ok`` (stable, the whole
    metric window simulated), ``unstable`` (loss of synchronism: P = M̄), ``incomplete``
    (a fault is never cleared, or the run ended before the fault was cleared or before
    the end of the metric window: M and P do not measure the fault), ``failed`` (no
    solution, with the reason).
    The engine's ``newton_failed`` and any unknown status count as failed."""
    st = summary.get("status")
    msg = summary.get("message", "") or ""
    if st == "ok" and summary.get("fault_cleared") is False:
        return "incomplete", msg or "a fault is never cleared"
    if st == "ok" and summary.get("metric_window_complete") is False:
        return "incomplete", msg or "the run ended before the end of the metric window"
    if st in ("ok", "unstable", "incomplete", "failed"):
        return st, msg
    return "failed", msg or f"simulation status {st!r}"


def normalize_summary(summary: dict, t_clear: float | None = None, t_end: float | None = None,
                      window_end: float | None = None) -> dict:
    """A simulation summary with its status classified by :func:`run_status`; an
    incomplete run gets a message that says what was not simulated, and M and P of NaN
    (never a clean-looking penalty)."""
    st, msg = run_status(summary)
    if st == "incomplete" and summary.get("status") == "ok":
        if summary.get("fault_cleared") is False:
            msg = (f"{msg}: the run is a sustained fault, so M and P (which start at the clearing) are not "
                   "computed; it is never judged stable")
        elif t_end is not None and t_clear is not None and t_end < t_clear:
            msg = (f"the run ended at t = {t_end:g} s, before the fault was cleared at {t_clear:g} s; "
                   "the metric window was not simulated")
        elif t_end is not None and window_end is not None:
            msg = (f"the run ended at t = {t_end:g} s, before the end of the metric window at {window_end:g} s; "
                   "M and P are not computed")
        summary = dict(summary, metric=float("nan"), metric_frequency=float("nan"),
                       metric_voltage=float("nan"), penalty=float("nan"), stable=False)
    return dict(summary, status=st, message=msg)


def penalty_of(summary: dict, m_bar: float) -> float:
    """P of one simulation summary: its penalty when it ran to the end stably, else the
    cap M̄ (unstable, incomplete or failed)."""
    if run_status(summary)[0] == "ok":
        return float(summary["penalty"])
    return m_bar


def classify(summary: dict, threshold: float) -> str:
    """The contingency status of one simulation summary against its threshold P̄."""
    st = run_status(summary)[0]
    if st == "ok":
        return "within_margin" if summary["penalty"] <= threshold else "margin_violated"
    return st


def p_sys(penalties, thresholds) -> float:
    """Eq. 7: P_sys = Σ max(0, P_i − P̄_i)."""
    P = np.asarray(penalties, dtype=float)
    thr = np.asarray(thresholds, dtype=float)
    return float(np.sum(np.maximum(0.0, P - thr)))
