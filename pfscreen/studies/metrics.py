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


def window_nodes(t, t_clear: float, T: float):
    """The quadrature nodes of the metric window [tf, tf + T] on the sample instants t:
    (node instants, i0, i1, s) with each node's value = x[i0] + s (x[i1] - x[i0]) — the
    sample itself (s = 0) except where the window starts or ends between two samples."""
    t = np.asarray(t, dtype=float)
    t_end = t_clear + T
    start = max(int(np.searchsorted(t, t_clear, side="right")) - 1, 0)
    stop = int(np.searchsorted(t, t_end, side="left"))
    idx = np.arange(start, min(stop + 1, len(t)))
    tt = t[idx].copy()
    i0, i1, s = idx.copy(), idx.copy(), np.zeros(len(idx))
    if len(tt) > 1 and tt[0] < t_clear:     # no sample at tf: start the window there
        s[0] = (t_clear - tt[0]) / (tt[1] - tt[0])
        i1[0] = idx[1]
        tt[0] = t_clear
    if len(tt) and tt[-1] > t_end:      # cut the last interval at tf + T
        k = len(tt) - 1
        i0[k], i1[k] = idx[k - 1], idx[k]
        s[k] = (t_end - t[idx[k - 1]]) / (t[idx[k]] - t[idx[k - 1]])
        tt[k] = t_end
    return tt, i0, i1, s


def metric_gradient(t, omega, v, v0, t_clear: float, opts: MetricOptions) -> tuple[np.ndarray, np.ndarray]:
    """∂M/∂ω (samples × units) and ∂M/∂|V| (samples × buses) of :func:`compute_metric`'s
    M on the same samples (the trapezoidal rule and the window's interpolation included)."""
    tt, i0, i1, s = window_nodes(t, t_clear, opts.T)
    dw = np.zeros(np.shape(omega))
    dv = np.zeros(np.shape(v))
    if len(tt) < 2:
        return dw, dv
    w = omega[i0] + s[:, None] * (omega[i1] - omega[i0])
    vv = v[i0] + s[:, None] * (v[i1] - v[i0])
    a = 1.0 - np.exp(-(tt - t_clear) / opts.tau)
    d = np.diff(tt)
    q = np.zeros(len(tt))           # trapezoid weights: Σ q_j f_j = np.trapezoid(f, tt)
    q[:-1] += 0.5 * d
    q[1:] += 0.5 * d
    c = (q * a / opts.T)[:, None]
    gw = c * 2.0 * opts.alpha * (w - w.mean(axis=1, keepdims=True))
    gv = c * 2.0 * (vv - v0) / v0 ** 2
    for g, out in ((gw, dw), (gv, dv)):
        np.add.at(out, i0, (1.0 - s)[:, None] * g)
        np.add.at(out, i1, s[:, None] * g)
    return dw, dv


def metric_time_gradient(t, omega, v, v0, t_clear: float, opts: MetricOptions) -> np.ndarray:
    """∂M/∂t_j (1/s, one per sample) of :func:`compute_metric`'s M with the sampled values
    held: through the trapezoid weights and the weighting 1 - exp(-(t - tf)/τ) at the nodes
    on samples, and through the interpolation weight of a node between two samples (the
    window's ends). The adjoint needs it where the sample instants move with λ (after a
    located crossing)."""
    t = np.asarray(t, dtype=float)
    tt, i0, i1, s = window_nodes(t, t_clear, opts.T)
    out = np.zeros(len(t))
    if len(tt) < 2:
        return out
    w = omega[i0] + s[:, None] * (omega[i1] - omega[i0])
    vv = v[i0] + s[:, None] * (v[i1] - v[i0])
    e = np.exp(-(tt - t_clear) / opts.tau)
    a = 1.0 - e
    dev = w - w.mean(axis=1, keepdims=True)
    Fn = opts.alpha * np.sum(dev ** 2, axis=1) + np.sum(((vv - v0) / v0) ** 2, axis=1)
    g = a * Fn
    d = np.diff(tt)
    q = np.zeros(len(tt))
    q[:-1] += 0.5 * d
    q[1:] += 0.5 * d
    # node instants: ∂/∂tt_n Σ ½ d_j (g_j + g_{j+1}) = ½ (g_{n-1} + g_n) - ½ (g_n + g_{n+1}), plus the weighting
    dtt = q * (e / opts.tau) * Fn
    dtt[1:] += 0.5 * (g[:-1] + g[1:])
    dtt[:-1] -= 0.5 * (g[:-1] + g[1:])
    on_sample = (i0 == i1) & (s == 0.0)
    np.add.at(out, i0[on_sample], dtt[on_sample] / opts.T)
    # interpolated nodes (fixed instants): s = (τ - t_i0)/(t_i1 - t_i0) moves with both samples
    for n in np.flatnonzero(~on_sample):
        j0, j1 = i0[n], i1[n]
        D = t[j1] - t[j0]
        dFds = (np.sum(2.0 * opts.alpha * dev[n] * (omega[j1] - omega[j0]))
                + np.sum(2.0 * (vv[n] - v0) / v0 ** 2 * (v[j1] - v[j0])))
        dMds = q[n] * a[n] * dFds / opts.T
        out[j0] += dMds * (s[n] - 1.0) / D
        out[j1] += dMds * (-s[n] / D)
    return out


def compute_metric(t, omega, v, v0, t_clear: float, opts: MetricOptions,
                   stable: bool = True) -> MetricValue:
    """M, its parts and P from sampled speeds ``omega`` (time × gen) and bus voltage
    magnitudes ``v`` (time × bus). At t = tf the last sample (post-clearing) is used.

    An unstable run has P = M̄ whatever M is (M beyond the critical clearing time is
    not a measure of proximity to instability; the paper caps it).
    """
    t = np.asarray(t)
    t_end = t_clear + opts.T
    tt, i0, i1, s = window_nodes(t, t_clear, opts.T)
    w = omega[i0] + s[:, None] * (omega[i1] - omega[i0])
    vv = v[i0] + s[:, None] * (v[i1] - v[i0])
    complete = t[-1] >= t_end - 1e-9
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
